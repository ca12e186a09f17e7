//! Schema errors: exact position and wording, semantic checks, and that no input panics.
#![allow(clippy::unwrap_used)]

use lcm_gen::{parse, resolve};
use proptest::prelude::*;

/// The first error for `src` (parse, then resolve, then Rust generation), as displayed.
fn error(src: &str) -> String {
    let schema = match parse("m.lcm", src) {
        Ok(s) => s,
        Err(e) => return e.to_string(),
    };
    let set = match resolve(&[schema]) {
        Ok(s) => s,
        Err(e) => return e.to_string(),
    };
    match lcm_gen::generate_rust(&set) {
        Ok(_) => panic!("no error for {src:?}"),
        Err(e) => e.to_string(),
    }
}

#[track_caller]
fn assert_err(src: &str, want: &str) {
    assert_eq!(error(src), want, "for {src:?}");
}

#[test]
fn positions_and_expected_tokens() {
    assert_err(
        "struct a {\n    double m[3] x;\n}",
        "m.lcm:2:17: expected ';' after array dimension, found 'x'",
    );
    assert_err(
        "struct a {\n  int32_t n\n}",
        "m.lcm:3:1: expected ';' after member name, found '}'",
    );
    assert_err(
        "package demo\nstruct",
        "m.lcm:2:1: expected ';' after package name, found 'struct'",
    );
    assert_err(
        "struct a { int32_t x[3; }",
        "m.lcm:1:23: expected ']' after array size, found ';'",
    );
    assert_err(
        "struct a { int32_t ; }",
        "m.lcm:1:20: expected a member name after type 'int32_t', found ';'",
    );
    assert_err(
        "struct { }",
        "m.lcm:1:8: expected a struct name after 'struct', found '{'",
    );
    assert_err(
        "struct a\n{\n  int32_t x;\n",
        "m.lcm:4:1: expected '}' to close struct 'a' (opened at line 1), found end of file",
    );
    assert_err(
        "int32_t x;",
        "m.lcm:1:1: expected 'struct' or 'package', found 'int32_t'",
    );
    assert_err(
        "struct a { int32_t x; };",
        "m.lcm:1:24: expected 'struct' or 'package', found ';'",
    );
    assert_err(
        "struct a { int32_t x @; }",
        "m.lcm:1:22: expected ';' after member name, found '@'",
    );
    assert_err(
        "struct a { int32_t x[]; }",
        "m.lcm:1:22: expected an array size (integer, member name or const name), found ']'",
    );
    assert_err(
        "/* never closed",
        "m.lcm:1:1: unterminated comment: expected '*/' before end of file",
    );
    assert_err(
        "struct a.b { }",
        "m.lcm:1:8: expected a struct name after 'struct', found 'a.b' (names cannot contain '.')",
    );
    // Tabs count as one column; columns are characters, not bytes.
    assert_err(
        "// ü\nstruct a {\n\tü x;\n}",
        "m.lcm:3:2: expected a member type, 'const' or '}', found 'ü'",
    );
}

#[test]
fn enums_are_rejected_clearly() {
    let e = error("enum e { A, B }");
    assert!(e.starts_with("m.lcm:1:1: enums are not supported"), "{e}");
    let e = error("struct a {\n enum e { A }\n}");
    assert!(e.starts_with("m.lcm:2:2: enums are not supported"), "{e}");
    let e = error("struct a { struct b { } }");
    assert!(
        e.starts_with("m.lcm:1:12: nested struct declarations are not supported"),
        "{e}"
    );
}

#[test]
fn dimension_rules() {
    assert_err(
        "struct a { int32_t x[n]; int32_t n; }",
        "m.lcm:1:22: unknown array size 'n': it must be an integer member or const declared before this array",
    );
    assert_err(
        "struct a { double n; int32_t x[n]; }",
        "m.lcm:1:32: array dimension 'n' must be an integer type (int8_t, int16_t, int32_t or int64_t)",
    );
    assert_err(
        "struct a { byte n; int32_t x[n]; }",
        "m.lcm:1:30: array dimension 'n' must be an integer type (int8_t, int16_t, int32_t or int64_t)",
    );
    assert_err(
        "struct a { int32_t n[2]; int32_t x[n]; }",
        "m.lcm:1:36: array dimension 'n' must not be an array",
    );
    assert_err(
        "struct a { const double N = 2.0; int32_t x[N]; }",
        "m.lcm:1:44: array dimension 'N' must be an integer const, not double",
    );
    assert_err(
        "struct a { const int32_t N = 0; int32_t x[N]; }",
        "m.lcm:1:43: const array size 'N' = 0 must be in 1..=2147483647",
    );
    assert_err(
        "struct a { int32_t x[0]; }",
        "m.lcm:1:22: array size must be > 0, found '0'",
    );
    assert_err(
        "struct a { int32_t x[-2]; }",
        "m.lcm:1:22: array size must be > 0, found '-2'",
    );
    assert_err(
        "struct a { int32_t x[0x80000000]; }",
        "m.lcm:1:22: array size '0x80000000' is too large (at most 2147483647)",
    );
    assert_err(
        "struct a { int32_t x[1.5]; }",
        "m.lcm:1:22: expected an integer array size, found '1.5'",
    );
    let e = error("struct a { int32_t x[010]; }");
    assert!(
        e.starts_with("m.lcm:1:22: array size '010' has a leading zero"),
        "{e}"
    );
    let many = format!("struct a {{ int8_t x{}; }}", "[1]".repeat(33));
    assert_err(
        &many,
        "m.lcm:1:116: member 'x' has too many array dimensions (at most 32)",
    );
    let most = format!("struct a {{ int8_t x{}; }}", "[1]".repeat(32));
    assert!(resolve(&[parse("m.lcm", &most).unwrap()]).is_ok());
    // Every integer width may size an array.
    for t in ["int8_t", "int16_t", "int32_t", "int64_t"] {
        let src = format!("struct a {{ {t} n; double x[n]; }}");
        assert!(resolve(&[parse("m.lcm", &src).unwrap()]).is_ok(), "{t}");
    }
}

#[test]
fn duplicate_names() {
    assert_err(
        "struct a {\n int32_t x;\n double x;\n}",
        "m.lcm:3:9: duplicate member name 'x' in struct 'a' (first declared at line 2, column 10)",
    );
    assert_err(
        "struct a { const int32_t N = 1, N = 2; }",
        "m.lcm:1:33: duplicate member name 'N' in struct 'a' (first declared at line 1, column 26)",
    );
    assert_err(
        "struct a { const int32_t x = 1; int8_t x; }",
        "m.lcm:1:40: duplicate member name 'x' in struct 'a' (first declared at line 1, column 26)",
    );
    assert_err(
        "struct a { int32_t p, p; }",
        "m.lcm:1:23: duplicate member name 'p' in struct 'a' (first declared at line 1, column 20)",
    );
    let schemas = [
        parse("one.lcm", "package p; struct a { }").unwrap(),
        parse("two.lcm", "package p;\nstruct a { }").unwrap(),
    ];
    assert_eq!(
        resolve(&schemas).unwrap_err().to_string(),
        "two.lcm:2:1: duplicate type 'p.a' (first declared at one.lcm:1:12)"
    );
}

#[test]
fn const_types_and_ranges() {
    assert_err(
        "struct a { const int8_t X = 128; }",
        "m.lcm:1:29: value '128' of const 'X' is out of range for int8_t (-128..=127)",
    );
    assert_err(
        "struct a { const int8_t X = -129; }",
        "m.lcm:1:29: value '-129' of const 'X' is out of range for int8_t (-128..=127)",
    );
    assert_err(
        "struct a { const int16_t X = 0x8000; }",
        "m.lcm:1:30: value '0x8000' of const 'X' is out of range for int16_t (-32768..=32767)",
    );
    assert_err(
        "struct a { const int32_t X = 2147483648; }",
        "m.lcm:1:30: value '2147483648' of const 'X' is out of range for int32_t (-2147483648..=2147483647)",
    );
    assert_err(
        "struct a { const int64_t X = 0x8000000000000000; }",
        "m.lcm:1:30: value '0x8000000000000000' of const 'X' is out of range for int64_t (-9223372036854775808..=9223372036854775807)",
    );
    assert_err(
        "struct a { const int32_t X = 1.5; }",
        "m.lcm:1:30: expected an integer value for int32_t const 'X', found '1.5'",
    );
    assert_err(
        "struct a { const float X = 1e39; }",
        "m.lcm:1:28: value '1e39' of const 'X' is out of range for float",
    );
    assert_err(
        "struct a { const double X = 1e400; }",
        "m.lcm:1:29: value '1e400' of const 'X' is out of range for double",
    );
    assert_err(
        "struct a { const double X = 0x10; }",
        "m.lcm:1:29: expected a floating-point value for double const 'X', found '0x10'",
    );
    assert_err(
        "struct a { const double X = abc; }",
        "m.lcm:1:29: expected a numeric value for const 'X', found 'abc'",
    );
    assert_err(
        "struct a { const byte X = 1; }",
        "m.lcm:1:18: invalid const type 'byte': consts must be int8_t, int16_t, int32_t, int64_t, float or double",
    );
    assert_err(
        "struct a { const string X = 1; }",
        "m.lcm:1:18: invalid const type 'string': consts must be int8_t, int16_t, int32_t, int64_t, float or double",
    );
    assert_err(
        "struct a { const int32_t X 1; }",
        "m.lcm:1:28: expected '=' after const name, found '1'",
    );
    // Every accepted spelling.
    let s = parse(
        "m.lcm",
        "struct a { const int8_t A = -128, B = 0x7f; const int64_t C = -0x8000000000000000;
                    const float F = -1.5e-3; const double D = 6.02e23, E = .5, G = 5., H = 1E+2; }",
    )
    .unwrap();
    let values: Vec<&str> = s.structs[0]
        .consts
        .iter()
        .map(|c| c.value_text.as_str())
        .collect();
    assert_eq!(
        values,
        [
            "-128",
            "0x7f",
            "-0x8000000000000000",
            "-1.5e-3",
            "6.02e23",
            ".5",
            "5.",
            "1E+2"
        ]
    );
}

#[test]
fn cross_file_and_size_rules() {
    let e = error("package p; struct a { point_t x; }");
    assert_eq!(
        e,
        "m.lcm:1:23: unknown type 'p.point_t' for member 'x' (not declared in any of the given schema files)"
    );
    let e = error("struct a { int x; }");
    assert!(e.ends_with("(LCM integer types are int8_t, int16_t, int32_t and int64_t; there are no unsigned types)"), "{e}");
    assert_err(
        "struct a { int32_t n; a x[2]; }",
        "m.lcm:1:25: member 'x' makes 'a' contain itself (a -> a): that is infinitely large; a struct can only contain itself through a variable-length array",
    );
    assert_err(
        "struct a { b x; }\nstruct b { int8_t k; a y; }",
        "m.lcm:2:24: member 'y' makes 'b' contain itself (a -> b -> a): that is infinitely large; a struct can only contain itself through a variable-length array",
    );
    assert_err(
        "struct a { double x[0x7fffffff][0x7fffffff]; }",
        "m.lcm:1:19: member 'x' makes 'a' larger than 2147483647 bytes, more than any LCM message can hold",
    );
    // Through a Vec it is fine, also as a fixed array inside the Vec.
    assert!(resolve(&[parse("m.lcm", "struct a { int8_t n; a x[n][3]; }").unwrap()]).is_ok());
}

#[test]
fn names_rust_cannot_spell() {
    assert_err(
        "struct a { int32_t self; }",
        "m.lcm:1:20: member name 'self' cannot be a Rust identifier (not even as r#self); rename it",
    );
    assert_err(
        "struct a { int32_t _; }",
        "m.lcm:1:20: member name '_' cannot be a Rust identifier (not even as r#_); rename it",
    );
    assert_err(
        "package crate; struct a { }",
        "m.lcm:1:16: package component 'crate' cannot be a Rust identifier (not even as r#crate); rename it",
    );
    assert_err(
        "struct i32 { }",
        "m.lcm:1:1: struct name 'i32' would shadow the Rust primitive type i32; rename it",
    );
    assert_err(
        "struct __lcm_serde_array { }",
        "m.lcm:1:1: '__lcm_serde_array' is reserved for the generated code; rename it",
    );
    let schemas = [
        parse("a.lcm", "package p; struct q { }").unwrap(),
        parse("b.lcm", "package p.q; struct r { }").unwrap(),
    ];
    let set = resolve(&schemas).unwrap();
    assert_eq!(
        lcm_gen::generate_rust(&set).unwrap_err().to_string(),
        "a.lcm:1:12: type 'p.q' has the same name as package 'p.q': Rust cannot have a struct and a module of one name side by side"
    );
}

#[test]
fn comments_become_docs() {
    let s = parse(
        "m.lcm",
        "// file header\n\npackage p;\n/** The type.\n * Second line. */\nstruct a {\n  // lead\n  int32_t x; // and trailing\n  int32_t y, z; // trailing\n  const int8_t K = 1; // k doc\n}",
    )
    .unwrap();
    let a = &s.structs[0];
    assert_eq!(a.doc.as_deref(), Some("The type.\nSecond line."));
    assert_eq!(a.members[0].doc.as_deref(), Some("lead\n\nand trailing"));
    assert_eq!(a.members[1].doc.as_deref(), Some("trailing"));
    assert_eq!(a.members[2].doc.as_deref(), Some("trailing"));
    assert_eq!(a.consts[0].doc.as_deref(), Some("k doc"));
}

/// Parse, resolve and generate without panicking; errors are fine.
fn no_panic(src: &str) {
    let Ok(schema) = parse("f.lcm", src) else {
        return;
    };
    if let Ok(set) = resolve(&[schema]) {
        let _ = lcm_gen::generate_rust(&set);
    }
}

fn fixture_texts() -> Vec<String> {
    crate::common::SPEC_FIXTURES
        .iter()
        .chain(crate::common::EDGE_FIXTURES)
        .map(|rel| crate::common::read(rel))
        .collect()
}

proptest! {
    #![proptest_config(crate::common::persist_beside_module(ProptestConfig::default()))]

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        no_panic(&String::from_utf8_lossy(&bytes));
    }

    #[test]
    fn random_token_soup_never_panics(words in prop::collection::vec(
        prop::sample::select(vec![
            "struct", "package", "const", "enum", "{", "}", "[", "]", ";", ",", "=", "a", "b.c",
            "n", "int32_t", "double", "string", "byte", "0", "3", "-1", "0x10", "1.5e3", "//x\n",
            "/*", "*/", "\n", "a", "a", "struct a {", "int8_t n;", "a x[n];",
        ]),
        0..60,
    )) {
        no_panic(&words.join(" "));
    }

    #[test]
    fn mutated_fixtures_never_panic(
        which in 0usize..11,
        edits in prop::collection::vec((any::<prop::sample::Index>(), any::<u8>(), 0u8..3), 1..8),
    ) {
        let texts = fixture_texts();
        let mut bytes = texts[which % texts.len()].clone().into_bytes();
        for (at, byte, op) in edits {
            if bytes.is_empty() { break; }
            let i = at.index(bytes.len());
            match op {
                0 => bytes[i] = byte,
                1 => { bytes.remove(i); }
                _ => bytes.insert(i, byte),
            }
        }
        no_panic(&String::from_utf8_lossy(&bytes));
    }
}
