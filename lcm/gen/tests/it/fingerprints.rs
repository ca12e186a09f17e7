//! Official fingerprints: the spec 4.3 table for the six fixtures, and hashing details checked
//! against official lcm-gen 1.5.3 `-d` output (values recorded from the binary).
#![allow(clippy::unwrap_used)]

use lcm_gen::{TypeSet, parse, resolve};

/// (type, base hash, fingerprint) from spec section 4.3.
const SPEC_TABLE: &[(&str, u64, u64)] = &[
    ("demo.point_t", 0x7482c61a611425a9, 0xe9058c34c2284b52),
    ("demo.sample_t", 0x293b5806a01ce62d, 0x2481c876c48a62fe),
    ("demo.matrix_t", 0x8b00824490673934, 0x310fade02e33cf09),
    ("other.tree_t", 0xa3ac16a34f09d0d9, 0x47582d469e13a1b3),
    ("other.wrap_t", 0xf3c3f888dfbf386c, 0x02969a68cce3cd78),
    ("plain_t", 0x38a47be30f995087, 0x7148f7c61f32a10e),
];

#[test]
fn spec_table_fixtures() {
    let set = crate::common::load(crate::common::SPEC_FIXTURES);
    for &(name, base, fp) in SPEC_TABLE {
        assert_eq!(set.base_hash(name), Some(base), "base hash of {name}");
        assert_eq!(set.fingerprint(name), Some(fp), "fingerprint of {name}");
    }
    assert_eq!(
        set.fingerprint("demo.point_t").map(|f| f as i64),
        Some(-1655763129765180590)
    );
    assert_eq!(set.structs().len(), 6);
}

/// File order does not matter, and a package never leaks into the next file (official
/// lcm-gen would call plain_t "other.plain_t" after tree_t.lcm).
#[test]
fn file_order_and_no_package_leak() {
    let mut rels = crate::common::SPEC_FIXTURES.to_vec();
    rels.reverse();
    let set = crate::common::load(&rels);
    for &(name, _, fp) in SPEC_TABLE {
        assert_eq!(set.fingerprint(name), Some(fp), "{name}");
    }
    let set = crate::common::load(&[
        "tests/fixtures/lcm/extra/tree_t.lcm",
        "tests/fixtures/lcm/extra/plain_t.lcm",
    ]);
    assert!(set.get("plain_t").is_some());
    assert!(set.get("other.plain_t").is_none());
}

fn one(src: &str) -> TypeSet {
    resolve(&[parse("t.lcm", src).unwrap()]).unwrap()
}

fn base(src: &str) -> u64 {
    let set = one(src);
    let name = set.structs()[0].full_name();
    set.base_hash(&name).unwrap()
}

#[test]
fn dimension_text_is_hashed_verbatim() {
    // `lcm-gen -d`: x[3] -> 0x1fdd9d9bf02c2679, x[0x3] -> 0x62640fd3d78948ee.
    assert_eq!(base("struct a { int32_t x[3]; }"), 0x1fdd9d9bf02c2679);
    assert_eq!(base("struct a { int32_t x[0x3]; }"), 0x62640fd3d78948ee);
}

#[test]
fn const_dimensions_hash_the_value_text() {
    // `lcm-gen -d`: N = 0x3 used as x[N] hashes "0x3", the same as writing x[0x3].
    assert_eq!(
        base("struct a { const int32_t N = 0x3; int32_t x[N]; }"),
        0x62640fd3d78948ee
    );
    assert_eq!(
        base("struct a { const int32_t N = 0x2; int32_t x[N]; }"),
        0x62640fd3d78948ed
    );
    let set = one("struct a { const int32_t N = 0x2; int32_t x[N]; }");
    let dim = &set.structs()[0].members[0].dims[0];
    assert_eq!(dim.size_text, "0x2");
    assert_eq!(dim.const_name.as_deref(), Some("N"));
}

#[test]
fn more_official_base_hashes() {
    // Each value printed by official lcm-gen 1.5.3 `-d` for the same text.
    assert_eq!(
        base("struct a { int8_t type, fn; double q[2][3]; }"),
        0x606f404038715bb7
    );
    assert_eq!(
        base(&format!("struct a {{ int32_t {}; }}", "n".repeat(100))),
        0x184a0e440254f734
    );
    assert_eq!(
        base("struct a { int32_t x; string s; byte b; boolean c; float f; int16_t g; int64_t h; }"),
        0x5eef66461d0d8223
    );
    assert_eq!(base("struct a { }"), 0x12345678);
}

#[test]
fn edge_fixture_fingerprints() {
    // Official: lcm-gen -d for the base hashes, generated Python for the fingerprints.
    let set = crate::common::load(crate::common::EDGE_FIXTURES);
    for (name, base, fp) in [
        ("edge.big_t", 0xfdb034ae801bdca1u64, 0x827897b5ccddbcb6u64),
        ("edge.tree2_t", 0xc2d89b5abf44ff8a, 0x85b136b57e89ff15),
        ("edge.deep.leaf_t", 0x21c60b96332980dd, 0x438c172c665301ba),
        ("empty_t", 0x12345678, 0x2468acf0),
    ] {
        assert_eq!(set.base_hash(name), Some(base), "{name}");
        assert_eq!(set.fingerprint(name), Some(fp), "{name}");
    }
    assert_eq!(set.fingerprint("edge.combos_t"), Some(0x9f9c0961b6f730d8));
}

/// A chain of types each holding two of the previous one: 2^60 recursive calls without
/// memoisation. Must finish instantly and still match the definition.
#[test]
fn deep_diamonds_are_fast() {
    let mut src = String::from("struct t0 { int32_t x; }\n");
    for i in 1..=60 {
        // Through Vecs, so the size stays finite (2^60 points by value would be rejected).
        src.push_str(&format!(
            "struct t{i} {{ int8_t n; t{} a[n], b[n]; }}\n",
            i - 1
        ));
    }
    let set = one(&src);
    // fp(t_i) = rotl(base_i + 2 fp(t_{i-1})) recomputed directly.
    let mut fp = set.fingerprint("t0").unwrap();
    for i in 1..=60 {
        let name = format!("t{i}");
        fp = set
            .base_hash(&name)
            .unwrap()
            .wrapping_add(fp.wrapping_mul(2))
            .rotate_left(1);
        assert_eq!(set.fingerprint(&name), Some(fp), "{name}");
    }
}

/// Mutual recursion through Vecs: the cycle rule applies along the path only.
#[test]
fn mutual_recursion_follows_the_path_rule() {
    let set = one("struct a { int32_t n; b bs[n]; }
         struct b { int32_t n; a as_[n]; }");
    let (ba, bb) = (set.base_hash("a").unwrap(), set.base_hash("b").unwrap());
    // fp(a) = rotl(ba + fp(b, [a])), fp(b, [a]) = rotl(bb + 0).
    let want_a = ba.wrapping_add(bb.rotate_left(1)).rotate_left(1);
    assert_eq!(set.fingerprint("a"), Some(want_a));
    let want_b = bb.wrapping_add(ba.rotate_left(1)).rotate_left(1);
    assert_eq!(set.fingerprint("b"), Some(want_b));
}
