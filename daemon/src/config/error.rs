//! Config errors, and mapping them back to `file:line:col` and a dotted key.

use std::ops::Range;

use toml::Spanned;
use toml::de::{DeTable, DeValue};

/// Why a config could not be loaded.
#[derive(Debug, thiserror::Error)]
pub enum ConfigError {
    /// The file could not be read.
    #[error("{path}: {source}")]
    Io {
        /// The path as given.
        path: String,
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// Not TOML, an unknown key, or a value of the wrong type.
    #[error("{}", .0)]
    Parse(FieldError),
    /// Well-formed, but one or more values are out of range or inconsistent (all are listed).
    #[error("{}", join_lines(.0))]
    Invalid(Vec<FieldError>),
}

impl ConfigError {
    /// Every individual problem (one for `Io` and `Parse`).
    pub fn field_errors(&self) -> Vec<&FieldError> {
        match self {
            ConfigError::Io { .. } => Vec::new(),
            ConfigError::Parse(e) => vec![e],
            ConfigError::Invalid(v) => v.iter().collect(),
        }
    }
}

/// One problem, tied to a key where one is known: the workspace's one located error
/// ([`hsc_control::located::Located`], which trial protocols use too).
pub use hsc_control::located::Located as FieldError;

fn join_lines(errors: &[FieldError]) -> String {
    errors
        .iter()
        .map(ToString::to_string)
        .collect::<Vec<_>>()
        .join("\n")
}

/// 1-based (line, column) of a byte offset (the workspace's one implementation).
pub(crate) use hsc_control::scenario::line_col;

/// A parsed document kept only to answer "where is key X" and "which key is at offset N".
pub(crate) struct Locator<'a> {
    text: &'a str,
    doc: Option<Spanned<DeTable<'a>>>,
}

impl<'a> Locator<'a> {
    pub(crate) fn new(text: &'a str) -> Self {
        Locator {
            text,
            doc: DeTable::parse(text).ok(),
        }
    }

    /// Position of a dotted key's value (falling back to the deepest table that exists).
    pub(crate) fn position_of(&self, dotted_key: &str) -> Option<(usize, usize)> {
        let doc = self.doc.as_ref()?;
        let mut table = doc.get_ref();
        let mut found: Option<Range<usize>> = None;
        for part in dotted_key.split('.') {
            let (k, v) = table.iter().find(|(k, _)| k.get_ref().as_ref() == part)?;
            found = Some(k.span());
            match v.get_ref() {
                DeValue::Table(t) => table = t,
                _ => {
                    found = Some(v.span());
                    break;
                }
            }
        }
        found.map(|r| line_col(self.text, r.start))
    }

    /// The dotted key whose key or value span contains `offset` (deepest match).
    pub(crate) fn key_at(&self, offset: usize) -> Option<String> {
        let doc = self.doc.as_ref()?;
        let mut path = Vec::new();
        collect_key_at(doc.get_ref(), offset, &mut path);
        if path.is_empty() {
            None
        } else {
            Some(path.join("."))
        }
    }
}

fn collect_key_at(table: &DeTable<'_>, offset: usize, path: &mut Vec<String>) {
    for (k, v) in table.iter() {
        let in_key = k.span().contains(&offset);
        let in_value = v.span().contains(&offset);
        if let DeValue::Table(t) = v.get_ref() {
            // A `[section]` table's own span may not cover its body, so look inside regardless.
            let depth = path.len();
            path.push(k.get_ref().to_string());
            collect_key_at(t, offset, path);
            if path.len() > depth + 1 || in_key || in_value {
                return;
            }
            path.truncate(depth);
        } else if in_key || in_value {
            path.push(k.get_ref().to_string());
            return;
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn locator_finds_nested_keys_both_ways() {
        let t = "[loop]\nrate_hz = 5\n\n[drivers.sim]\nseed = 3\n";
        let l = Locator::new(t);
        assert_eq!(l.position_of("loop.rate_hz"), Some((2, 11)));
        assert_eq!(l.position_of("drivers.sim.seed"), Some((5, 8)));
        assert_eq!(l.position_of("drivers.sim.nope"), None);
        let seed_at = t.find("seed").unwrap_or(0);
        assert_eq!(l.key_at(seed_at).as_deref(), Some("drivers.sim.seed"));
        let rate_at = t.find('5').unwrap_or(0);
        assert_eq!(l.key_at(rate_at).as_deref(), Some("loop.rate_hz"));
    }
}
