//! Registry and decoder tests: every `hsc` type against its generated Rust twin, layouts the
//! `hsc` schemas do not use (nesting, fixed and multi-dimensional arrays), and hostile bytes.

use std::sync::Arc;

use hsc_lcmtypes::hsc;
use lcm::{Message, Writer};
use lcm_gen::ir::Primitive;
use proptest::prelude::*;

use super::registry::{DimLayout, Elem};
use super::*;

/// splitmix64: tiny, seeded, good enough to spread test values.
struct Rng(u64);

impl Rng {
    fn next(&mut self) -> u64 {
        self.0 = self.0.wrapping_add(0x9e37_79b9_7f4a_7c15);
        let mut z = self.0;
        z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
        z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
        z ^ (z >> 31)
    }
    fn below(&mut self, n: u64) -> u64 {
        self.next() % n
    }
    fn finite_f64(&mut self) -> f64 {
        loop {
            let v = match self.below(4) {
                0 => f64::from_bits(self.next()),
                1 => (self.next() as i64 as f64) / 1e12,
                2 => [0.0, -0.0, f64::MIN_POSITIVE, f64::MAX, 1e-300][self.below(5) as usize],
                _ => self.below(2000) as f64 / 7.0 - 100.0,
            };
            if v.is_finite() {
                return v;
            }
        }
    }
    fn string(&mut self) -> String {
        let pool = [
            "",
            "a",
            "P07",
            "hsc-trial",
            "ü€",
            "x\"y,z",
            "line\nbreak",
            "\u{1F600}",
        ];
        let n = self.below(4);
        (0..n)
            .map(|_| pool[self.below(pool.len() as u64) as usize])
            .collect()
    }
}

/// A random, well-formed value of type `idx`: members that size arrays get small counts.
fn random_struct(reg: &Registry, idx: usize, rng: &mut Rng) -> Value {
    let t = &reg.types[idx];
    let sizing: Vec<usize> = t
        .members
        .iter()
        .flat_map(|m| m.dims.iter())
        .filter_map(|d| match d {
            DimLayout::Member(j) => Some(*j),
            DimLayout::Fixed(_) => None,
        })
        .collect();
    let mut fields: Vec<(Arc<str>, Value)> = Vec::new();
    for (i, m) in t.members.iter().enumerate() {
        let counts: Vec<usize> = m
            .dims
            .iter()
            .map(|d| match *d {
                DimLayout::Fixed(n) => n,
                DimLayout::Member(j) => fields[j].1.as_i64().unwrap_or(0) as usize,
            })
            .collect();
        let v = if sizing.contains(&i) {
            let n = rng.below(6) as i64;
            match m.elem {
                Elem::Prim(Primitive::Int8) => Value::I8(n as i8),
                Elem::Prim(Primitive::Int16) => Value::I16(n as i16),
                Elem::Prim(Primitive::Int32) => Value::I32(n as i32),
                _ => Value::I64(n),
            }
        } else {
            random_array(reg, m.elem, &counts, rng)
        };
        fields.push((m.name.clone(), v));
    }
    Value::Struct(Box::new(StructValue {
        type_name: t.name.clone(),
        fields,
    }))
}

fn random_array(reg: &Registry, elem: Elem, counts: &[usize], rng: &mut Rng) -> Value {
    if let Some((&n, inner)) = counts.split_first() {
        return Value::Array(
            (0..n)
                .map(|_| random_array(reg, elem, inner, rng))
                .collect(),
        );
    }
    match elem {
        Elem::Struct(j) => random_struct(reg, j, rng),
        Elem::Prim(p) => match p {
            Primitive::Int8 => Value::I8(rng.next() as i8),
            Primitive::Int16 => Value::I16(rng.next() as i16),
            Primitive::Int32 => Value::I32(rng.next() as i32),
            Primitive::Int64 => Value::I64(rng.next() as i64),
            Primitive::Byte => Value::Byte(rng.next() as u8),
            Primitive::Boolean => Value::Bool(rng.below(2) == 1),
            Primitive::Float => Value::F32(rng.finite_f64() as f32),
            Primitive::Double => Value::F64(rng.finite_f64()),
            Primitive::String => Value::Str(rng.string()),
        },
    }
}

/// Test-only encoder: the value tree already holds kinds and order, so it is a plain walk.
fn encode_value(v: &Value, w: &mut Writer<'_>) {
    match v {
        Value::I8(x) => w.put_i8(*x),
        Value::I16(x) => w.put_i16(*x),
        Value::I32(x) => w.put_i32(*x),
        Value::I64(x) => w.put_i64(*x),
        Value::Byte(x) => w.put_u8(*x),
        Value::Bool(x) => w.put_bool(*x),
        Value::F32(x) => w.put_f32(*x),
        Value::F64(x) => w.put_f64(*x),
        Value::Str(s) => w.put_string(s).unwrap(),
        Value::Array(items) => items.iter().for_each(|i| encode_value(i, w)),
        Value::Struct(s) => s.fields.iter().for_each(|(_, f)| encode_value(f, w)),
    }
}

fn encode_message(reg: &Registry, v: &Value) -> Vec<u8> {
    let name = &v.as_struct().unwrap().type_name;
    let mut buf = Vec::new();
    let mut w = Writer::new(&mut buf);
    w.put_u64(reg.by_name(name).unwrap().fingerprint);
    encode_value(v, &mut w);
    buf
}

/// Random values, encoded by the generated type, decode through the registry to the same
/// fields (compared as a tree and through serde), and the registry's fingerprint is the
/// generated one.
fn roundtrip<T: Message + serde::Serialize>(reg: &Registry) {
    let info = reg.by_name(T::TYPE_NAME).expect(T::TYPE_NAME);
    assert_eq!(info.fingerprint, T::FINGERPRINT, "{}", T::TYPE_NAME);
    assert_eq!(info.min_body_size, T::MIN_BODY_SIZE, "{}", T::TYPE_NAME);
    let idx = reg.index_of_name(T::TYPE_NAME).unwrap();
    for seed in 0..200 {
        let mut rng = Rng(seed);
        let v = random_struct(reg, idx, &mut rng);
        let ours = encode_message(reg, &v);
        let typed =
            T::decode(&ours).unwrap_or_else(|e| panic!("{} seed {seed}: {e}", T::TYPE_NAME));
        let bytes = typed.encode().unwrap();
        assert_eq!(
            bytes,
            ours,
            "{} seed {seed}: generated encoding differs",
            T::TYPE_NAME
        );
        let (name, decoded) = reg.decode(&bytes).unwrap();
        assert_eq!(name, T::TYPE_NAME);
        assert_eq!(decoded, v, "{} seed {seed}", T::TYPE_NAME);
        assert_eq!(
            decoded.to_json(),
            serde_json::to_value(&typed).unwrap(),
            "{} seed {seed}",
            T::TYPE_NAME
        );
    }
}

#[test]
fn every_hsc_type_decodes_like_the_generated_code() {
    let reg = Registry::hsc().unwrap();
    roundtrip::<hsc::authority_t>(&reg);
    roundtrip::<hsc::automation_intent_t>(&reg);
    roundtrip::<hsc::estop_t>(&reg);
    roundtrip::<hsc::event_t>(&reg);
    roundtrip::<hsc::human_intent_t>(&reg);
    roundtrip::<hsc::status_t>(&reg);
    roundtrip::<hsc::trial_cmd_t>(&reg);
    roundtrip::<hsc::wheel_state_t>(&reg);
    assert_eq!(reg.types().count(), super::embedded::HSC_SCHEMAS.len());
    assert!(reg.collisions().is_empty());
}

#[test]
fn embedded_list_matches_the_schema_directory() {
    let dir = concat!(env!("CARGO_MANIFEST_DIR"), "/../lcmtypes/hsc");
    let mut on_disk: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|n| n.ends_with(".lcm"))
        .map(|n| format!("hsc/{n}"))
        .collect();
    on_disk.sort();
    let embedded: Vec<String> = super::embedded::HSC_SCHEMAS
        .iter()
        .map(|(n, _)| n.to_string())
        .collect();
    assert_eq!(embedded, on_disk, "update tools/src/schema/embedded.rs");
}

const DEMO: &str = r#"
package demo;
struct point_t { double x; double y; string label; }
struct grid_t {
    const int32_t ROWS = 2;
    int64_t utime;
    point_t origin;
    float m[ROWS][3];
    int16_t n;
    point_t pts[n];
    int8_t k;
    byte raw[k][2];
    boolean ok;
}
struct empty_t { }
struct bomb_t { int32_t a; int32_t b; empty_t e[a][b]; }
"#;

fn demo() -> Registry {
    let s = lcm_gen::parse("demo.lcm", DEMO).unwrap();
    Registry::from_sources(&[s], std::iter::empty()).unwrap()
}

#[test]
fn user_layouts_roundtrip_and_flatten_with_paths() {
    let reg = demo();
    let idx = reg.index_of_name("demo.grid_t").unwrap();
    let mut shape = Shape::Empty;
    let mut values = Vec::new();
    for seed in 0..50 {
        let v = random_struct(&reg, idx, &mut Rng(seed));
        let bytes = encode_message(&reg, &v);
        let (name, decoded) = reg.decode(&bytes).unwrap();
        assert_eq!(name, "demo.grid_t");
        assert_eq!(decoded, v);
        shape.merge(&decoded);
        values.push(decoded);
    }
    let cols = shape.columns("");
    let max_n = values
        .iter()
        .map(|v| v.as_struct().unwrap().get("n").unwrap().as_i64().unwrap())
        .max()
        .unwrap() as usize;
    assert_eq!(
        &cols[..5],
        ["utime", "origin.x", "origin.y", "origin.label", "m[0][0]"]
    );
    assert!(cols.contains(&"m[1][2]".to_string()));
    assert!(cols.contains(&format!("pts[{}].label", max_n - 1)));
    assert!(!cols.contains(&format!("pts[{max_n}].x")));
    assert!(cols.contains(&"raw[0][1]".to_string()));
    assert_eq!(cols.last().unwrap(), "ok");
    assert_eq!(cols.len(), shape.width());
    for v in &values {
        let mut row = Vec::new();
        shape.row(v, &mut row);
        assert_eq!(row.len(), cols.len());
        let s = v.as_struct().unwrap();
        let at = |c: &str| &row[cols.iter().position(|x| x == c).unwrap()];
        assert_eq!(
            at("utime"),
            &s.get("utime").unwrap().as_i64().unwrap().to_string()
        );
        let Value::Array(m) = s.get("m").unwrap() else {
            panic!()
        };
        let Value::Array(m1) = &m[1] else { panic!() };
        assert_eq!(
            at("m[1][2]").parse::<f64>().unwrap(),
            m1[2].as_f64().unwrap()
        );
        let n = s.get("n").unwrap().as_i64().unwrap() as usize;
        if n < max_n {
            assert_eq!(at(&format!("pts[{n}].x")), "");
        }
    }
}

#[test]
fn scalars_print_exactly() {
    let cell = |v: Value| {
        let mut s = String::new();
        v.write_scalar(&mut s);
        s
    };
    assert_eq!(cell(Value::I64(i64::MIN)), "-9223372036854775808");
    assert_eq!(cell(Value::F64(0.1)), "0.1");
    assert_eq!(cell(Value::F64(1e300)), "1e300");
    assert_eq!(cell(Value::F32(0.1)), "0.10000000149011612");
    assert_eq!(cell(Value::F64(f64::NAN)), "NaN");
    assert_eq!(cell(Value::F64(f64::NEG_INFINITY)), "-inf");
    assert_eq!(cell(Value::Bool(true)), "true");
    assert_eq!(
        Value::F64(f64::INFINITY).to_json(),
        serde_json::json!("inf")
    );
}

#[test]
fn errors_name_the_problem() {
    let reg = Registry::hsc().unwrap();
    assert_eq!(
        reg.decode(&[1, 2, 3]),
        Err(DecodeError::NoFingerprint { len: 3 })
    );
    assert!(matches!(
        reg.decode(&[0; 8]),
        Err(DecodeError::UnknownFingerprint { fingerprint: 0 })
    ));
    let good = hsc::estop_t {
        source: "x".into(),
        ..Default::default()
    }
    .encode()
    .unwrap();
    for cut in 8..good.len() {
        assert!(matches!(
            reg.decode(&good[..cut]),
            Err(DecodeError::Body { .. })
        ));
    }
    assert!(reg.decode_as("hsc.status_t", &good).is_err());
    assert!(reg.decode_as("hsc.estop_t", &good).is_ok());
}

#[test]
fn zero_sized_elements_cannot_multiply_allocations() {
    let reg = demo();
    let fp = reg.by_name("demo.bomb_t").unwrap().fingerprint;
    let mut buf = fp.to_be_bytes().to_vec();
    buf.extend_from_slice(&100_000i32.to_be_bytes());
    buf.extend_from_slice(&100_000i32.to_be_bytes());
    buf.resize(buf.len() + 100_000, 0);
    assert!(matches!(
        reg.decode(&buf),
        Err(DecodeError::TooManyValues { .. })
    ));
    // A modest one decodes.
    let mut ok = fp.to_be_bytes().to_vec();
    ok.extend_from_slice(&3i32.to_be_bytes());
    ok.extend_from_slice(&2i32.to_be_bytes());
    ok.resize(ok.len() + 3, 0);
    assert!(reg.decode(&ok).is_ok());
}

#[test]
fn user_types_shadow_embedded_ones_of_the_same_name() {
    let mine =
        lcm_gen::parse("mine.lcm", "package hsc; struct estop_t { int64_t utime; }").unwrap();
    let reg =
        Registry::from_sources(&[mine], super::embedded::HSC_SCHEMAS.iter().copied()).unwrap();
    assert_eq!(reg.by_name("hsc.estop_t").unwrap().file, "mine.lcm");
    assert_eq!(reg.types().count(), super::embedded::HSC_SCHEMAS.len());
}

proptest! {
    #[test]
    fn hostile_bytes_never_panic(body in proptest::collection::vec(any::<u8>(), 0..512), which in 0usize..12) {
        let reg = demo();
        let hsc_reg = Registry::hsc().unwrap();
        let all: Vec<u64> = reg.types().chain(hsc_reg.types()).map(|t| t.fingerprint).collect();
        let mut msg = all[which % all.len()].to_be_bytes().to_vec();
        msg.extend_from_slice(&body);
        let _ = reg.decode(&msg);
        let _ = hsc_reg.decode(&msg);
    }
}
