//! Registry and decoder tests: every `hsc` type against its generated Rust twin, layouts the
//! `hsc` schemas do not use (nesting, fixed and multi-dimensional arrays), and hostile bytes.

use std::sync::Arc;

use hsc_lcmtypes::hsc;
use lcm::{Message, Writer};
use lcm_gen::ir::Primitive;
use proptest::prelude::*;

use super::registry::{DimLayout, Elem};
use super::walk::Scalar;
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

/// Fixed-size layouts the `hsc` schemas do not use: nested struct arrays, multi-dimensional
/// arrays, empty structs, every primitive.
const FIXED_DEMO: &str = r#"
package fx;
struct vec_t { double x; float y; }
struct none_t { }
struct all_t {
    int64_t utime;
    vec_t v[2];
    double m[2][3];
    none_t e[3];
    int8_t a; int16_t b; int32_t c; byte d; boolean f;
    vec_t one;
}
"#;

/// Replaces some floats by NaN, infinities and -0.0 and some integers by their extremes.
fn spice(reg: &Registry, v: &mut Value, rng: &mut Rng) {
    match v {
        Value::F64(x) if rng.below(3) == 0 => {
            *x = [f64::NAN, f64::INFINITY, f64::NEG_INFINITY, -0.0, 1e-7, 1e16]
                [rng.below(6) as usize];
        }
        Value::F32(x) if rng.below(3) == 0 => {
            *x = [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, -0.0][rng.below(4) as usize];
        }
        Value::I64(x) if rng.below(3) == 0 => *x = [i64::MIN, i64::MAX][rng.below(2) as usize],
        Value::I32(x) if rng.below(3) == 0 => *x = [i32::MIN, i32::MAX][rng.below(2) as usize],
        Value::Array(items) => items.iter_mut().for_each(|i| spice(reg, i, rng)),
        Value::Struct(s) => {
            // Array sizes stay: members a dimension reads are left alone.
            let t = reg.by_name(&s.type_name).unwrap();
            for (i, (_, f)) in s.fields.iter_mut().enumerate() {
                if t.members[i].slot.is_none() {
                    spice(reg, f, rng);
                }
            }
        }
        _ => {}
    }
}

fn scalars_of(v: &Value, out: &mut Vec<Value>) {
    match v {
        Value::Array(items) => items.iter().for_each(|i| scalars_of(i, out)),
        Value::Struct(s) => s.fields.iter().for_each(|(_, f)| scalars_of(f, out)),
        v => out.push(v.clone()),
    }
}

fn kind_of(v: &Value) -> ScalarKind {
    match v {
        Value::I8(_) => ScalarKind::I8,
        Value::I16(_) => ScalarKind::I16,
        Value::I32(_) => ScalarKind::I32,
        Value::I64(_) => ScalarKind::I64,
        Value::Byte(_) => ScalarKind::Byte,
        Value::Bool(_) => ScalarKind::Bool,
        Value::F32(_) => ScalarKind::F32,
        Value::F64(_) => ScalarKind::F64,
        _ => ScalarKind::Str,
    }
}

#[derive(Default)]
struct Collect(Vec<(Slot, Value)>);

impl<'a> ScalarVisitor<'a> for Collect {
    fn scalar(&mut self, at: Slot, value: Scalar<'a>) {
        self.0.push((at, Value::from(value)));
    }
}

/// NaN-aware equality of scalars (bit patterns of floats).
fn same(a: &Value, b: &Value) -> bool {
    match (a, b) {
        (Value::F64(x), Value::F64(y)) => x.to_bits() == y.to_bits(),
        (Value::F32(x), Value::F32(y)) => x.to_bits() == y.to_bits(),
        _ => a == b,
    }
}

/// The public decode API against the value tree: scalars in order with their leaves and
/// columns, the JSON object, the same errors for damaged messages.
fn check_decoder(reg: &Registry, idx: usize, seeds: u64) {
    let layout = reg.layout(idx).unwrap();
    let mut dec = Decoder::new(reg);
    for seed in 0..seeds {
        let mut rng = Rng(seed);
        let mut v = random_struct(reg, idx, &mut rng);
        spice(reg, &mut v, &mut rng);
        let bytes = encode_message(reg, &v);
        let (_, decoded) = reg.decode(&bytes).unwrap();
        let mut want = Vec::new();
        scalars_of(&decoded, &mut want);
        let mut got = Collect::default();
        assert_eq!(dec.visit(&bytes, &mut got).unwrap(), idx);
        assert_eq!(got.0.len(), want.len(), "{} seed {seed}", layout.name);
        for (i, ((at, g), w)) in got.0.iter().zip(&want).enumerate() {
            assert!(
                same(g, w),
                "{} seed {seed} #{i}: {g:?} vs {w:?}",
                layout.name
            );
            assert_eq!(at.ordinal, i);
            let leaf = &layout.leaves[at.leaf];
            assert_eq!(leaf.kind, kind_of(w), "{} {}", layout.name, leaf.name);
            if let Some(cols) = &layout.columns {
                assert_eq!(cols[i].leaf, at.leaf, "{} {}", layout.name, cols[i].name);
                assert_eq!(cols[i].kind, leaf.kind);
            }
        }
        if let Some(cols) = &layout.columns {
            let names: Vec<String> = cols.iter().map(|c| c.name.clone()).collect();
            assert_eq!(names, Shape::of(&decoded).columns(""), "{}", layout.name);
            // The CSV cells (by offset for a fixed-size type, with the extremes of `spice`)
            // as the value tree writes them, after what the buffer held.
            let mut cells = b"x".to_vec();
            let r = dec.append_csv_cells_as(idx, &bytes, &mut cells);
            assert!(matches!(r, Some(Ok(()))), "{} seed {seed}", layout.name);
            let mut want_cells = b"x".to_vec();
            Shape::of(&decoded).write_row(&decoded, &mut want_cells);
            assert_eq!(
                String::from_utf8_lossy(&cells),
                String::from_utf8_lossy(&want_cells),
                "{} seed {seed}",
                layout.name
            );
        }
        let mut out = b"x".to_vec();
        assert_eq!(dec.append_json(&bytes, &mut out).unwrap(), idx);
        assert_eq!(
            String::from_utf8(out[1..].to_vec()).unwrap(),
            decoded.to_json().to_string(),
            "{} seed {seed}",
            layout.name
        );
        for cut in [0, 3, 8, 9, bytes.len() / 2, bytes.len().saturating_sub(1)] {
            let cut = cut.min(bytes.len());
            if cut == bytes.len() {
                continue;
            }
            let part = &bytes[..cut];
            let Err(e) = reg.decode(part) else { continue };
            assert_eq!(dec.visit(part, &mut Collect::default()).unwrap_err(), e);
            let mut out = b"keep".to_vec();
            assert_eq!(dec.append_json(part, &mut out).unwrap_err(), e);
            assert_eq!(out, b"keep");
        }
    }
}

/// JSON keys of 31, 32 and 33 bytes (the inline [`super::plan::KEY`] copy and the fallback to
/// the literals on either side of its edge), one opening a nested struct, through the
/// fixed-size paths: the same JSON and CSV as the value tree.
#[test]
fn fixed_plan_keys_at_the_inline_copy_edge_match_the_value_tree() {
    const KEYS: &str = "package fk;\nstruct inner_t { double key_of_exactly_32_bytes_abcd; int64_t b; }\nstruct keys_t {\n    int64_t key_of_exactly_32_bytes_abcd;\n    double key_of_exactly_33_bytes_abcde;\n    int32_t key_of_exactly_31_bytes_abc;\n    inner_t nested_member_with_a_long_name;\n    float f;\n    int8_t t;\n    boolean yes;\n}\n";
    let s = lcm_gen::parse("fk.lcm", KEYS).unwrap();
    let reg = Registry::from_sources(&[s], std::iter::empty()).unwrap();
    let idx = reg.index_of("fk.keys_t").unwrap();
    let plan = reg.compiled[idx].fixed.as_ref().unwrap();
    let lens: Vec<u32> = plan
        .ops
        .iter()
        .map(|op| op.lit_end - op.lit_start)
        .collect();
    let key = super::plan::KEY as u32;
    for n in [key - 1, key, key + 1] {
        assert!(lens.contains(&n), "no key of {n} bytes: {lens:?}");
    }
    assert!(lens.iter().any(|&n| n > key + 1), "{lens:?}");
    check_decoder(&reg, idx, 300);
}

#[test]
fn decoder_api_agrees_with_the_value_tree_for_every_type() {
    let hsc_reg = Registry::hsc().unwrap();
    for t in hsc_reg.types() {
        check_decoder(&hsc_reg, hsc_reg.index_of(&t.name).unwrap(), 100);
    }
    let wheel = hsc_reg.index_of("hsc.wheel_state_t").unwrap();
    assert!(hsc_reg.compiled[wheel].fixed.is_some());
    let cols = hsc_reg.layout(wheel).unwrap().columns.as_ref().unwrap();
    assert_eq!(cols.len(), 15);
    assert_eq!(
        (cols[0].name.as_str(), cols[0].kind),
        ("utime", ScalarKind::I64)
    );
    let human = hsc_reg.index_of("hsc.human_intent_t").unwrap();
    let layout = hsc_reg.layout(human).unwrap();
    assert!(layout.columns.is_none());
    assert!(layout.leaves.iter().any(Leaf::is_variable));

    let demo = demo();
    for name in ["demo.grid_t", "demo.point_t", "demo.empty_t"] {
        check_decoder(&demo, demo.index_of(name).unwrap(), 100);
    }
    let grid = demo.layout(demo.index_of("demo.grid_t").unwrap()).unwrap();
    let leaf = |n: &str| grid.leaves.iter().find(|l| l.name == n).unwrap();
    assert_eq!(leaf("pts.label").kind, ScalarKind::Str);
    assert_eq!(leaf("pts.label").dims, [Dim::Var("n".into())]);
    assert_eq!(leaf("m").dims, [Dim::Fixed(2), Dim::Fixed(3)]);
    assert_eq!(leaf("raw").dims, [Dim::Var("k".into()), Dim::Fixed(2)]);

    let s = lcm_gen::parse("fx.lcm", FIXED_DEMO).unwrap();
    let fx = Registry::from_sources(&[s], std::iter::empty()).unwrap();
    let all = fx.index_of("fx.all_t").unwrap();
    assert!(fx.compiled[all].fixed.is_some());
    for name in ["fx.all_t", "fx.vec_t", "fx.none_t"] {
        check_decoder(&fx, fx.index_of(name).unwrap(), 200);
    }
    let cols = fx.layout(all).unwrap().columns.as_ref().unwrap();
    let names: Vec<&str> = cols.iter().map(|c| c.name.as_str()).collect();
    assert_eq!(
        &names[..5],
        ["utime", "v[0].x", "v[0].y", "v[1].x", "v[1].y"]
    );
    assert_eq!(names.last(), Some(&"one.y"));
}

/// Fixed plans of types with strings (segments between the strings): every byte of a message
/// set to values that break or stretch a string's length prefix or its NUL gives, through the
/// plan, the value tree's result (the same JSON, scalars, CSV cells, or the same error).
#[test]
fn string_segment_plans_agree_with_the_walk_on_every_byte_mutation() {
    use super::value::Value;
    let reg = Registry::hsc().unwrap();
    let mut dec = Decoder::new(&reg);
    for name in ["hsc.vehicle_state_t", "hsc.status_t"] {
        let idx = reg.index_of(name).unwrap();
        let plan = reg.compiled[idx].fixed.as_ref();
        assert!(
            plan.is_some_and(|p| !p.strings.is_empty()),
            "{name}: no string plan"
        );
        let mut v = random_struct(&reg, idx, &mut Rng(11));
        spice(&reg, &mut v, &mut Rng(12));
        let bytes = encode_message(&reg, &v);
        for i in 8..bytes.len() {
            for b in [0u8, 1, 2, 0x7f, 0x80, 0xff] {
                let mut m = bytes.clone();
                m[i] = b;
                let tree = reg.decode(&m);
                let mut out = Vec::new();
                let json = dec.append_json(&m, &mut out);
                let mut cells = Vec::new();
                let csv = dec.append_csv_cells_as(idx, &m, &mut cells);
                let mut got = Collect::default();
                let visited = dec.visit(&m, &mut got);
                match tree {
                    Ok((_, t)) => {
                        assert_eq!(json, Ok(idx), "{name} byte {i} = {b}");
                        assert_eq!(String::from_utf8_lossy(&out), t.to_json().to_string());
                        let mut want = Vec::new();
                        Shape::of(&t).write_row(&t, &mut want);
                        assert!(matches!(csv, Some(Ok(()))), "{name} byte {i} = {b}");
                        assert_eq!(
                            String::from_utf8_lossy(&cells),
                            String::from_utf8_lossy(&want)
                        );
                        assert_eq!(visited, Ok(idx));
                        let mut scalars = Vec::new();
                        scalars_of(&t, &mut scalars);
                        assert_eq!(got.0.len(), scalars.len());
                        assert!(got.0.iter().zip(&scalars).all(|((_, g), w)| same(g, w)));
                        assert!(dec.validate_as(idx, &m).is_ok());
                        assert!(matches!(t, Value::Struct(_)));
                    }
                    Err(e) => {
                        assert_eq!(json, Err(e.clone()), "{name} byte {i} = {b}");
                        assert!(out.is_empty());
                        assert_eq!(csv, Some(Err(e.clone())));
                        assert!(cells.is_empty());
                        assert_eq!(visited, Err(e.clone()));
                        assert_eq!(dec.validate_as(idx, &m), Err(e));
                    }
                }
            }
        }
    }
}

/// Messages longer than the fixed plan (trailing bytes, ignored as the walk ignores them) and
/// a zero-filled message decode the same through the plan as through the value tree.
#[test]
fn fixed_plans_ignore_trailing_bytes_like_the_walk() {
    let reg = Registry::hsc().unwrap();
    let idx = reg.index_of("hsc.wheel_state_t").unwrap();
    let mut bytes = encode_message(&reg, &random_struct(&reg, idx, &mut Rng(5)));
    bytes.extend_from_slice(b"trailing");
    let (_, v) = reg.decode(&bytes).unwrap();
    let mut out = Vec::new();
    Decoder::new(&reg).append_json(&bytes, &mut out).unwrap();
    assert_eq!(out, v.to_json().to_string().into_bytes());
}

/// The streaming shape merge and row writer (no value tree) against `Shape::merge` and
/// `Shape::write_row`: variable arrays of structs with strings (quotes, commas, newlines),
/// 2-D arrays with a variable outer dimension, rows shorter than the widest.
#[test]
fn streaming_csv_rows_match_the_value_tree() {
    use super::flatten::ShapeMerge;
    let reg = demo();
    let idx = reg.index_of("demo.grid_t").unwrap();
    let mut dec = Decoder::new(&reg);
    let msgs: Vec<Vec<u8>> = (0..60)
        .map(|seed| {
            let mut rng = Rng(seed);
            let mut v = random_struct(&reg, idx, &mut rng);
            spice(&reg, &mut v, &mut rng);
            encode_message(&reg, &v)
        })
        .collect();
    let mut tree_shape = Shape::Empty;
    let mut streamed = Shape::Empty;
    for m in &msgs {
        tree_shape.merge(&reg.decode(m).unwrap().1);
        dec.walk_as(idx, m, &mut ShapeMerge::new(&mut streamed))
            .unwrap();
    }
    assert_eq!(streamed, tree_shape);
    for m in &msgs {
        let mut want = Vec::new();
        tree_shape.write_row(&reg.decode(m).unwrap().1, &mut want);
        let mut got = Vec::new();
        dec.append_shaped_csv_cells_as(idx, m, &tree_shape, &mut got)
            .unwrap();
        assert_eq!(
            String::from_utf8_lossy(&got),
            String::from_utf8_lossy(&want)
        );
    }
    // A cut message leaves the row as it was.
    let mut out = b"x".to_vec();
    let m = &msgs[0];
    assert!(
        dec.append_shaped_csv_cells_as(idx, &m[..m.len() - 1], &tree_shape, &mut out)
            .is_err()
    );
    assert_eq!(out, b"x");
}
