//! Rust spellings of LCM names: raw identifiers for keywords, names Rust cannot take at all,
//! and relative paths between the generated package modules.

use crate::error::SchemaError;
use crate::ir::Loc;

/// Keywords (strict and reserved, 2015-2024 editions) that need `r#`.
const KEYWORDS: &[&str] = &[
    "abstract", "as", "async", "await", "become", "box", "break", "const", "continue", "do", "dyn",
    "else", "enum", "extern", "false", "final", "fn", "for", "gen", "if", "impl", "in", "let",
    "loop", "macro", "match", "mod", "move", "mut", "override", "priv", "pub", "ref", "return",
    "static", "struct", "trait", "true", "try", "type", "typeof", "unsafe", "unsized", "use",
    "virtual", "where", "while", "yield",
];

/// Names that cannot be identifiers even as raw identifiers.
const IMPOSSIBLE: &[&str] = &["self", "Self", "super", "crate", "_"];

/// Type names that would shadow a primitive the generated code names unqualified.
const PRIMITIVE_TYPES: &[&str] = &[
    "bool", "char", "str", "i8", "i16", "i32", "i64", "i128", "isize", "u8", "u16", "u32", "u64",
    "u128", "usize", "f32", "f64",
];

/// The generated helper module's name, reserved at the top level.
pub const HELPER_MODULE: &str = "__lcm_serde_array";

/// `name`, or `r#name` for a keyword.
pub fn ident(name: &str) -> String {
    if KEYWORDS.contains(&name) {
        format!("r#{name}")
    } else {
        name.to_owned()
    }
}

/// Rejects a member, const or package name Rust cannot spell.
pub fn check_ident(file: &str, loc: Loc, what: &str, name: &str) -> Result<(), SchemaError> {
    if IMPOSSIBLE.contains(&name) {
        return Err(SchemaError::new(
            file,
            loc,
            format!(
                "{what} '{name}' cannot be a Rust identifier (not even as r#{name}); rename it"
            ),
        ));
    }
    Ok(())
}

/// Rejects a struct name Rust cannot spell or that would shadow a primitive type.
pub fn check_type_name(file: &str, loc: Loc, name: &str) -> Result<(), SchemaError> {
    check_ident(file, loc, "struct name", name)?;
    if PRIMITIVE_TYPES.contains(&name) {
        return Err(SchemaError::new(
            file,
            loc,
            format!("struct name '{name}' would shadow the Rust primitive type {name}; rename it"),
        ));
    }
    Ok(())
}

/// Path from the module of package `from` (components) to type `name` in package `to`.
pub fn type_path(from: &[&str], to: &[&str], name: &str) -> String {
    if from == to {
        return ident(name);
    }
    let mut out = "super::".repeat(from.len());
    for c in to {
        out.push_str(&ident(c));
        out.push_str("::");
    }
    out.push_str(&ident(name));
    out
}

/// Splits a dotted package into components (`""` has none).
pub fn components(package: &str) -> Vec<&str> {
    if package.is_empty() {
        Vec::new()
    } else {
        package.split('.').collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keywords_become_raw() {
        assert_eq!(ident("type"), "r#type");
        assert_eq!(ident("gen"), "r#gen");
        assert_eq!(ident("utime"), "utime");
    }

    #[test]
    fn paths_are_relative() {
        assert_eq!(type_path(&["demo"], &["demo"], "point_t"), "point_t");
        assert_eq!(
            type_path(&["other"], &["demo"], "point_t"),
            "super::demo::point_t"
        );
        assert_eq!(type_path(&[], &["a", "b"], "t"), "a::b::t");
        assert_eq!(
            type_path(&["a", "b"], &[], "plain_t"),
            "super::super::plain_t"
        );
    }
}
