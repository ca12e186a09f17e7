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

/// Official lcm-proj/lcm `test/types/lcmtest/comments_t.lcm` and `exampleconst_t.lcm` have
/// comments with no text (`//` alone, `/**/`, `/* */`) and `const double PI=3.1415926;`. The
/// emitter once turned the first into a bare `///` doc (`clippy::empty_docs`) and left the
/// second to `clippy::approx_constant`, which is deny by default: generated code failed
/// `cargo clippy -D warnings` on the official test schemas.
#[test]
fn empty_comments_and_pi_like_consts_give_clippy_clean_text() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c_t.lcm");
    std::fs::write(
        &path,
        "package p;\n//\nstruct c_t\n{\n    //\n    int8_t a; //\n    /**/\n    int16_t b;\n    \
         float // x\n /* */ e /* */ ;\n    // \n    //\n    // kept\n    //\n    int32_t c;\n    \
         /**/ const double PI=3.1415926;\n}\n",
    )
    .unwrap();
    let code = lcm_gen::generate_rust(&lcm_gen::load(&[path]).unwrap()).unwrap();
    let mut block: Vec<&str> = Vec::new();
    for line in code.lines().map(str::trim).chain([""]) {
        if let Some(text) = line.strip_prefix("///") {
            block.push(text);
            continue;
        }
        if !block.is_empty() {
            assert!(
                block.first().is_some_and(|t| !t.trim().is_empty())
                    && block.last().is_some_and(|t| !t.trim().is_empty()),
                "doc block with blank first or last line {block:?} in:\n{code}"
            );
            block.clear();
        }
    }
    assert!(code.contains("/// kept\n"), "{code}");
    assert!(
        code.contains("#[allow(non_upper_case_globals, clippy::approx_constant)]"),
        "{code}"
    );
}

/// Every public item of the generated text has a doc comment, so a crate that includes it can
/// run `missing_docs` (hsc-lcmtypes and lcm-lcmtest do): the schema's comment where there is
/// one, else a generated line; also for members whose comment has no text. The private serde
/// helper module at the end is not public API and is skipped.
#[test]
fn every_public_item_has_a_doc_comment() {
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("c_t.lcm");
    std::fs::write(
        &path,
        "package p.q;\nstruct c_t\n{\n    int8_t a; //\n    /**/\n    int16_t b, c[a];\n    \
         const int32_t K = 3, L = 4;\n}\n",
    )
    .unwrap();
    let texts = [
        lcm_gen::generate_rust(&crate::common::load(crate::common::SPEC_FIXTURES)).unwrap(),
        lcm_gen::generate_rust(&crate::common::load(crate::common::EDGE_FIXTURES)).unwrap(),
        lcm_gen::generate_rust(&lcm_gen::load(&[path]).unwrap()).unwrap(),
    ];
    for code in &texts {
        let lines: Vec<&str> = code
            .lines()
            .map(str::trim)
            .take_while(|l| !l.starts_with("mod __lcm_serde_array"))
            .collect();
        let mut public = 0;
        for (i, line) in lines.iter().enumerate() {
            if !line.starts_with("pub ") {
                continue;
            }
            public += 1;
            let before = lines[..i].iter().rev().find(|l| !l.starts_with("#["));
            assert!(
                before.is_some_and(|l| l.starts_with("/// ")),
                "`{line}` has no doc comment in:\n{code}"
            );
        }
        assert!(public > 0, "no public item found in:\n{code}");
    }
    assert!(
        texts[2].contains("/// Schema member `int8_t a`.\n"),
        "{}",
        texts[2]
    );
    assert!(
        texts[2].contains("/// Schema member `int16_t c[a]`.\n"),
        "{}",
        texts[2]
    );
    assert!(
        texts[2].contains("/// Schema const `const int32_t L = 4`.\n"),
        "{}",
        texts[2]
    );
    assert!(
        texts[2].contains("/// LCM package `p.q`.\n"),
        "{}",
        texts[2]
    );
}
