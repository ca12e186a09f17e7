//! The golden generated code compiled and exercised: encode/decode identity, sizes, length
//! checks, truncation, hostile input, the annotated example of spec section 3.
#![allow(clippy::unwrap_used)]

use lcm::{DecodeError, EncodeError, Message};
use proptest::prelude::*;

#[allow(dead_code)]
mod all {
    include!("../golden/all.rs");
}
#[allow(dead_code)]
mod edge {
    include!("../golden/edge.rs");
}

use all::demo::{matrix_t, point_t, sample_t};
use all::other::{tree_t, wrap_t};
use all::plain_t;

/// Everything a valid value must satisfy; floats are compared through their bits.
fn check_roundtrip<T: Message + std::fmt::Debug>(v: &T) -> Vec<u8> {
    let bytes = v.encode().unwrap();
    assert_eq!(bytes.len(), v.encoded_len(), "encoded_len of {v:?}");
    assert_eq!(bytes[..8], T::FINGERPRINT.to_be_bytes());
    assert!(bytes.len() >= 8 + T::MIN_BODY_SIZE);
    let back = T::decode(&bytes).unwrap();
    assert_eq!(back.encode().unwrap(), bytes, "re-encode of {v:?}");
    for cut in 0..bytes.len() {
        assert!(
            T::decode(&bytes[..cut]).is_err(),
            "prefix {cut} of {v:?} decoded"
        );
    }
    let mut longer = bytes.clone();
    longer.extend_from_slice(&[0xAA; 3]);
    assert_eq!(
        T::decode(&longer).unwrap().encode().unwrap(),
        bytes,
        "trailing bytes"
    );
    bytes
}

fn float64() -> impl Strategy<Value = f64> {
    prop_oneof![
        -1e300..1e300f64,
        Just(0.0),
        Just(-0.0),
        Just(f64::MAX),
        Just(f64::MIN_POSITIVE)
    ]
}

fn float32() -> impl Strategy<Value = f32> {
    prop_oneof![-1e30..1e30f32, Just(-0.0f32), Just(f32::MAX)]
}

fn text() -> impl Strategy<Value = String> {
    "[a-z0-9#ü€ -]{0,12}"
}

fn point() -> impl Strategy<Value = point_t> {
    (float64(), float64(), text()).prop_map(|(x, y, label)| point_t { x, y, label })
}

fn sample() -> impl Strategy<Value = sample_t> {
    (
        any::<i64>(),
        prop::array::uniform3(float64()),
        prop::collection::vec(float32(), 0..6),
        text(),
        any::<bool>(),
        any::<[u8; 4]>(),
        point(),
    )
        .prop_map(|(utime, x, v, name, ok, raw, origin)| sample_t {
            utime,
            x,
            n: v.len() as i32,
            v,
            name,
            ok,
            raw,
            origin,
        })
}

fn matrix() -> impl Strategy<Value = matrix_t> {
    (0usize..4, 0usize..4).prop_flat_map(|(rows, cols)| {
        (
            (any::<i8>(), any::<i16>()),
            prop::collection::vec(prop::collection::vec(float64(), cols), rows),
            any::<[[i16; 3]; 2]>(),
            [
                prop::collection::vec(point(), cols),
                prop::collection::vec(point(), cols),
            ],
            prop::collection::vec(text(), rows),
            any::<[bool; 2]>(),
            sample(),
        )
            .prop_map(
                move |((i8, i16), m, fixed2d, grid, tags, flags, inner)| matrix_t {
                    i8,
                    i16,
                    rows: rows as i32,
                    cols: cols as i32,
                    m,
                    fixed2d,
                    grid,
                    tags,
                    flags,
                    inner,
                },
            )
    })
}

fn tree() -> impl Strategy<Value = tree_t> {
    let leaf = text().prop_map(|label| tree_t {
        nkids: 0,
        kids: vec![],
        label,
    });
    leaf.prop_recursive(4, 24, 3, |inner| {
        (prop::collection::vec(inner, 0..3), text()).prop_map(|(kids, label)| tree_t {
            nkids: kids.len() as i32,
            kids,
            label,
        })
    })
}

fn wrap() -> impl Strategy<Value = wrap_t> {
    (
        any::<i64>(),
        [point(), point()],
        sample(),
        any::<[[u8; 3]; 2]>(),
    )
        .prop_map(|(t, pts, s, blob)| wrap_t { t, pts, s, blob })
}

fn plain() -> impl Strategy<Value = plain_t> {
    (any::<i32>(), any::<[i8; 3]>()).prop_map(|(a, b)| plain_t { a, b })
}

proptest! {
    #![proptest_config(crate::common::persist_beside_module(ProptestConfig::default()))]

    #[test]
    fn point_roundtrips(v in point()) { check_roundtrip(&v); prop_assert_eq!(point_t::decode(&v.encode().unwrap()).unwrap(), v); }
    #[test]
    fn sample_roundtrips(v in sample()) { check_roundtrip(&v); prop_assert_eq!(sample_t::decode(&v.encode().unwrap()).unwrap(), v); }
    #[test]
    fn matrix_roundtrips(v in matrix()) { check_roundtrip(&v); prop_assert_eq!(matrix_t::decode(&v.encode().unwrap()).unwrap(), v); }
    #[test]
    fn tree_roundtrips(v in tree()) { check_roundtrip(&v); prop_assert_eq!(tree_t::decode(&v.encode().unwrap()).unwrap(), v); }
    #[test]
    fn wrap_roundtrips(v in wrap()) { check_roundtrip(&v); prop_assert_eq!(wrap_t::decode(&v.encode().unwrap()).unwrap(), v); }
    #[test]
    fn plain_roundtrips(v in plain()) { check_roundtrip(&v); prop_assert_eq!(plain_t::decode(&v.encode().unwrap()).unwrap(), v); }

    /// Random bodies behind a valid fingerprint reach the body decoders and must never panic.
    #[test]
    fn random_bodies_never_panic(body in prop::collection::vec(any::<u8>(), 0..160)) {
        fn feed<T: Message>(body: &[u8]) {
            let mut bytes = T::FINGERPRINT.to_be_bytes().to_vec();
            bytes.extend_from_slice(body);
            if let Ok(v) = T::decode(&bytes) {
                // Whatever decodes must encode again, to at most the bytes it came from.
                let again = v.encode().unwrap();
                assert!(again.len() <= bytes.len());
            }
            let _ = T::decode(body);
        }
        feed::<point_t>(&body);
        feed::<sample_t>(&body);
        feed::<matrix_t>(&body);
        feed::<tree_t>(&body);
        feed::<wrap_t>(&body);
        feed::<plain_t>(&body);
        feed::<edge::edge::big_t>(&body);
        feed::<edge::edge::tree2_t>(&body);
        feed::<edge::edge::deep::leaf_t>(&body);
        feed::<edge::uses_t>(&body);
        feed::<edge::r#type::r#match::Result>(&body);
        feed::<edge::edge::combos_t>(&body);
    }
}

fn hex(s: &str) -> Vec<u8> {
    let s: String = s.chars().filter(|c| !c.is_whitespace()).collect();
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

#[test]
fn spec_section_3_example_decodes_and_reencodes() {
    let bytes = hex("e9058c34c2284b52 c0cbe5a492492492 c0c9b00000000000
         00000010 6c6162656c233835352dc3bce282ac 00");
    let p = point_t::decode(&bytes).unwrap();
    assert_eq!(p.x, -14283.285714285714);
    assert_eq!(p.y, -13152.0);
    assert_eq!(p.label, "label#855-ü€");
    assert_eq!(p.encode().unwrap(), bytes);
}

#[test]
fn constants_and_metadata() {
    assert_eq!(point_t::FINGERPRINT, 0xe9058c34c2284b52);
    assert_eq!(sample_t::FINGERPRINT, 0x2481c876c48a62fe);
    assert_eq!(matrix_t::FINGERPRINT, 0x310fade02e33cf09);
    assert_eq!(tree_t::FINGERPRINT, 0x47582d469e13a1b3);
    assert_eq!(wrap_t::FINGERPRINT, 0x02969a68cce3cd78);
    assert_eq!(plain_t::FINGERPRINT, 0x7148f7c61f32a10e);
    assert_eq!(point_t::TYPE_NAME, "demo.point_t");
    assert_eq!(plain_t::TYPE_NAME, "plain_t");
    assert_eq!(point_t::MIN_BODY_SIZE, 8 + 8 + 5);
    assert_eq!(sample_t::MIN_BODY_SIZE, 8 + 24 + 4 + 5 + 1 + 4 + 21);
    assert_eq!(sample_t::MAX_N, 16);
    assert_eq!(sample_t::GAIN, 2.5);
    assert_eq!(matrix_t::FLAG_B, 2i8);
    assert_eq!(matrix_t::BIG, i64::MAX);
    assert_eq!(matrix_t::SCALE, 0.5f32);
    assert_eq!(wrap_t::NPTS, 2i16);
    assert_eq!(edge::edge::big_t::NEG, i64::MIN);
    assert_eq!(edge::edge::big_t::MIN8, i8::MIN);
    assert_eq!(edge::edge::big_t::F, -1.5e-3f32);
    assert_eq!(edge::edge::big_t::D, 6.02214076e23);
    assert_eq!(edge::empty_t::FINGERPRINT, 0x2468acf0);
}

/// With every dimension 0 and every string empty a value is exactly MIN_BODY_SIZE long.
#[test]
fn defaults_are_min_body_size() {
    fn check<T: Message + Default + std::fmt::Debug>() {
        assert_eq!(
            T::default().body_len(),
            T::MIN_BODY_SIZE,
            "{}",
            T::TYPE_NAME
        );
        check_roundtrip(&T::default());
    }
    check::<point_t>();
    check::<sample_t>();
    check::<matrix_t>();
    check::<tree_t>();
    check::<wrap_t>();
    check::<plain_t>();
    check::<edge::edge::big_t>();
    check::<edge::edge::tree2_t>();
    check::<edge::edge::deep::leaf_t>();
    check::<edge::empty_t>();
    check::<edge::uses_t>();
}

#[test]
fn vec_lengths_must_match_their_dimension() {
    let mut s = sample_t {
        n: 2,
        v: vec![1.0],
        ..Default::default()
    };
    assert_eq!(
        s.encode(),
        Err(EncodeError::LengthMismatch {
            field: "v",
            expected: 2,
            actual: 1
        })
    );
    s.n = -1;
    assert_eq!(
        s.encode(),
        Err(EncodeError::NegativeDimension {
            field: "n",
            value: -1
        })
    );
    // An inner dimension is checked on every row.
    let m = matrix_t {
        rows: 2,
        cols: 1,
        m: vec![vec![0.0], vec![]],
        grid: [vec![point_t::default()], vec![point_t::default()]],
        tags: vec![String::new(), String::new()],
        ..Default::default()
    };
    assert_eq!(
        m.encode(),
        Err(EncodeError::LengthMismatch {
            field: "m",
            expected: 1,
            actual: 0
        })
    );
    let g = matrix_t {
        cols: 1,
        grid: [vec![point_t::default()], vec![]],
        m: vec![],
        ..Default::default()
    };
    assert_eq!(
        g.encode(),
        Err(EncodeError::LengthMismatch {
            field: "grid",
            expected: 1,
            actual: 0
        })
    );
    // A nested struct's own check fails the whole message, and encode_into leaves the buffer.
    let w = wrap_t {
        s: s.clone(),
        ..Default::default()
    };
    let mut buf = vec![1, 2, 3];
    assert!(w.encode_into(&mut buf).is_err());
    assert_eq!(buf, [1, 2, 3]);
}

#[test]
fn fingerprint_mismatch_is_rejected() {
    let mut bytes = point_t::default().encode().unwrap();
    bytes[7] ^= 1;
    assert!(matches!(
        point_t::decode(&bytes),
        Err(DecodeError::FingerprintMismatch { .. })
    ));
    // Same body, other type.
    let bytes = plain_t::default().encode().unwrap();
    assert!(point_t::decode(&bytes).is_err());
}

#[test]
fn lying_counts_fail_before_allocating() {
    let mut bytes = sample_t::default().encode().unwrap();
    // n sits after the fingerprint, utime and x[3].
    bytes[40..44].copy_from_slice(&i32::MAX.to_be_bytes());
    assert!(matches!(
        sample_t::decode(&bytes),
        Err(DecodeError::InvalidLength { .. })
    ));
    bytes[40..44].copy_from_slice(&(-1i32).to_be_bytes());
    assert!(matches!(
        sample_t::decode(&bytes),
        Err(DecodeError::InvalidLength { .. })
    ));
    // A 64-bit count in leaf_t's blob.
    let mut leaf = edge::edge::deep::leaf_t::default().encode().unwrap();
    // fingerprint 8, type 1, fn 1, n16 2, then n64.
    leaf[12..20].copy_from_slice(&i64::MAX.to_be_bytes());
    assert!(edge::edge::deep::leaf_t::decode(&leaf).is_err());
}

/// A chain of `depth` nested kids (each nkids = 1, then the kid, then an empty label).
fn tree_body(depth: usize, out: &mut Vec<u8>) {
    for _ in 0..depth {
        out.extend_from_slice(&1i32.to_be_bytes());
    }
    out.extend_from_slice(&0i32.to_be_bytes());
    for _ in 0..=depth {
        out.extend_from_slice(&[0, 0, 0, 1, 0]);
    }
}

#[test]
fn recursion_depth_is_bounded() {
    let mut ok = tree_t::FINGERPRINT.to_be_bytes().to_vec();
    tree_body(60, &mut ok);
    let t = tree_t::decode(&ok).unwrap();
    assert_eq!(t.encode().unwrap(), ok);
    let mut deep = tree_t::FINGERPRINT.to_be_bytes().to_vec();
    tree_body(100_000, &mut deep);
    assert_eq!(tree_t::decode(&deep), Err(DecodeError::TooDeep));
}

#[test]
fn float_bits_survive() {
    let p = point_t {
        x: f64::from_bits(0x7ff8_0000_0000_1234),
        y: f64::NEG_INFINITY,
        label: String::new(),
    };
    let bytes = check_roundtrip(&p);
    let back = point_t::decode(&bytes).unwrap();
    assert_eq!(back.x.to_bits(), 0x7ff8_0000_0000_1234);
}

#[test]
fn big_arrays_roundtrip_and_serialize() {
    use edge::edge::{big_t, deep::leaf_t};
    let mut b = big_t::default();
    b.raw[39] = 7;
    b.mat[1][39] = -3;
    b.n = 2;
    b.rows = vec![[1.5; 33], [2.5; 33]];
    b.leaves[33] = leaf_t {
        r#type: 4,
        r#fn: 5,
        n16: 1,
        n64: 2,
        a: vec![1.0],
        b: [1.0, 2.0, 3.0],
        blob: vec![9, 8],
        names: [vec!["x".into()], vec!["y".into()]],
    };
    b.flags[32] = true;
    let bytes = check_roundtrip(&b);
    assert_eq!(big_t::decode(&bytes).unwrap(), b);
    let json = serde_json::to_string(&b).unwrap();
    assert!(json.contains("\"type\":4"), "{json}");
    let back: big_t = serde_json::from_str(&json).unwrap();
    assert_eq!(back, b);
    // A wrong length is a serde error, not a panic.
    let mut v: serde_json::Value = serde_json::from_str(&json).unwrap();
    v["raw"].as_array_mut().unwrap().pop();
    assert!(serde_json::from_value::<big_t>(v).is_err());
}

#[test]
fn recursion_through_vec_of_arrays_and_packageless_types() {
    use edge::edge::tree2_t;
    let leaf = tree2_t {
        n: 0,
        kids: vec![],
        tag: 1,
    };
    let t = tree2_t {
        n: 1,
        kids: vec![[leaf.clone(), leaf]],
        tag: 2,
    };
    let u = edge::uses_t {
        k: 1,
        t: vec![t],
        ..Default::default()
    };
    let bytes = check_roundtrip(&u);
    assert_eq!(edge::uses_t::decode(&bytes).unwrap(), u);
}

#[test]
fn names_that_collide_with_generated_code_work() {
    use edge::r#type::r#match::{Result, String as LcmString, Vec as LcmVec};
    let v = LcmVec {
        s: LcmString {
            string: "x".into(),
            Ok: true,
        },
        Self_: 1,
        r#loop: 2,
    };
    let r = Result {
        r: 1,
        w: 1,
        e0: 3,
        n0: 4,
        a0: 5,
        d_r: 6,
        m_r: vec![0.5],
        v: vec![[v.clone(), v]],
        s: LcmString::default(),
    };
    let bytes = check_roundtrip(&r);
    assert_eq!(Result::decode(&bytes).unwrap(), r);
    let bad = Result { w: 2, ..r };
    assert_eq!(
        bad.encode(),
        Err(EncodeError::LengthMismatch {
            field: "v",
            expected: 2,
            actual: 1
        })
    );
}

/// Encodings produced by the official generated Python (lcm 1.5.3) for hand-picked values:
/// ours decode them to the same values and re-encode byte-identically.
#[test]
fn official_python_encodings() {
    let pt = |x: f64, y: f64, label: &str| point_t {
        x,
        y,
        label: label.into(),
    };
    let s = sample_t {
        utime: -5,
        x: [1.5, -2.0, 3.25],
        n: 2,
        v: vec![0.5, -1.0],
        name: "né".into(),
        ok: true,
        raw: [0x00, 0x01, 0xfe, 0xff],
        origin: pt(1.0, 2.0, "o"),
    };
    let m = matrix_t {
        i8: -7,
        i16: 300,
        rows: 2,
        cols: 1,
        m: vec![vec![1.0], vec![2.0]],
        fixed2d: [[1, 2, 3], [-4, -5, -6]],
        grid: [vec![pt(0.0, 1.0, "a")], vec![pt(2.0, 3.0, "")]],
        tags: vec!["x".into(), "yz".into()],
        flags: [true, false],
        inner: s.clone(),
    };
    let leaf = |label: &str| tree_t {
        nkids: 0,
        kids: vec![],
        label: label.into(),
    };
    let t = tree_t {
        nkids: 2,
        kids: vec![leaf("k1"), leaf("k2")],
        label: "root".into(),
    };
    let w = wrap_t {
        t: 99,
        pts: [pt(1.0, 1.0, "p"), pt(-1.0, -1.0, "q")],
        s,
        blob: [*b"abc", *b"def"],
    };
    let matrix = hex(
        "310fade02e33cf09f9012c00000002000000013ff00000000000004000000000000000000100020003ff\
         fcfffbfffa00000000000000003ff000000000000000000002610040000000000000004008000000000000\
         000000010000000002780000000003797a000100fffffffffffffffb3ff8000000000000c0000000000000\
         00400a000000000000000000023f000000bf800000000000046ec3a900010001feff3ff000000000000040\
         00000000000000000000026f00",
    );
    let tree = hex(
        "47582d469e13a1b30000000200000000000000036b310000000000000000036b320000000005726f6f7400",
    );
    let wrap = hex(
        "02969a68cce3cd7800000000000000633ff00000000000003ff0000000000000000000027000bff00000\
         00000000bff0000000000000000000027100fffffffffffffffb3ff8000000000000c00000000000000040\
         0a000000000000000000023f000000bf800000000000046ec3a900010001feff3ff0000000000000400000\
         0000000000000000026f00616263646566",
    );
    assert_eq!(matrix_t::decode(&matrix).unwrap(), m);
    assert_eq!(m.encode().unwrap(), matrix);
    assert_eq!(tree_t::decode(&tree).unwrap(), t);
    assert_eq!(t.encode().unwrap(), tree);
    assert_eq!(wrap_t::decode(&wrap).unwrap(), w);
    assert_eq!(w.encode().unwrap(), wrap);
}

#[test]
fn mixed_dimension_combinations() {
    use edge::edge::combos_t;
    let inner = combos_t {
        n: 1,
        k: 0,
        bb: vec![vec![]],
        fb: [vec![[1, 2, 3]], vec![[4, 5, 6]]],
        ss: [vec!["a".into()], vec!["".into()]],
        bs: vec![true],
        f: vec![],
        solo: [-1],
        self_: vec![[combos_t::default()]],
    };
    let c = combos_t {
        n: 2,
        k: 1,
        bb: vec![vec![7], vec![8]],
        fb: [vec![[1, 2, 3], [4, 5, 6]], vec![[7, 8, 9], [10, 11, 12]]],
        ss: [vec!["x".into(), "y".into()], vec!["z".into(), "".into()]],
        bs: vec![false, true],
        f: vec![[vec![0.5, 1.5], vec![2.5, 3.5]]],
        solo: [9],
        self_: vec![[inner.clone()], [combos_t::default()]],
    };
    let bytes = check_roundtrip(&c);
    assert_eq!(combos_t::decode(&bytes).unwrap(), c);
    let mut bad = c.clone();
    bad.f[0][1] = vec![1.0];
    assert_eq!(
        bad.encode(),
        Err(EncodeError::LengthMismatch {
            field: "f",
            expected: 2,
            actual: 1
        })
    );
    // From the official generated Python (fingerprint 0x9f9c0961b6f730d8 there too).
    let official = hex(
        "9f9c0961b6f730d80001000000000000000107010203040506000000027800000000027900013f0000003f\
         c00000090000000000000000000000",
    );
    let want = combos_t {
        n: 1,
        k: 1,
        bb: vec![vec![7]],
        fb: [vec![[1, 2, 3]], vec![[4, 5, 6]]],
        ss: [vec!["x".into()], vec!["y".into()]],
        bs: vec![true],
        f: vec![[vec![0.5], vec![1.5]]],
        solo: [9],
        self_: vec![[combos_t::default()]],
    };
    assert_eq!(combos_t::decode(&official).unwrap(), want);
    assert_eq!(want.encode().unwrap(), official);
    let mut bad = c;
    bad.bb[1].clear();
    assert!(matches!(
        bad.encode(),
        Err(EncodeError::LengthMismatch { field: "bb", .. })
    ));
}
