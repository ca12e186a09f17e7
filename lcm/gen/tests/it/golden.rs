//! The emitter's output for the fixtures is pinned in `tests/golden/*.rs` (which
//! [`crate::roundtrip`] compiles and exercises). `UPDATE_GOLDEN=1` rewrites them:
//! `UPDATE_GOLDEN=1 cargo test -p lcm-gen --test it golden::`.
#![allow(clippy::unwrap_used)]

fn check(name: &str, rels: &[&str]) {
    let code = lcm_gen::generate_rust(&crate::common::load(rels)).unwrap();
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("tests/golden")
        .join(name);
    if std::env::var_os("UPDATE_GOLDEN").is_some_and(|v| v == "1") {
        std::fs::write(&path, &code).unwrap();
        return;
    }
    let want = std::fs::read_to_string(&path).unwrap_or_default();
    if want != code {
        let line = want
            .lines()
            .zip(code.lines())
            .position(|(a, b)| a != b)
            .unwrap_or_else(|| want.lines().count().min(code.lines().count()));
        panic!(
            "{} differs from the emitter output at line {} (want {:?}, got {:?}); \
             rerun with UPDATE_GOLDEN=1 if the change is intended",
            path.display(),
            line + 1,
            want.lines().nth(line),
            code.lines().nth(line)
        );
    }
}

#[test]
fn spec_fixtures_match_golden() {
    check("all.rs", crate::common::SPEC_FIXTURES);
}

#[test]
fn edge_fixtures_match_golden() {
    check("edge.rs", crate::common::EDGE_FIXTURES);
}

#[test]
fn generation_is_deterministic() {
    let a = lcm_gen::generate_rust(&crate::common::load(crate::common::SPEC_FIXTURES)).unwrap();
    let b = lcm_gen::generate_rust(&crate::common::load(crate::common::SPEC_FIXTURES)).unwrap();
    assert_eq!(a, b);
}
