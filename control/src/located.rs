//! The workspace's one located error for its TOML files (hscd's config, trial protocols, and
//! any reader that names a file, a position and a key): ripgrep globset's `Error { glob, kind }`
//! shape, here `file:line:col: key: message`, with the position taken from the TOML span and,
//! where the reader knows only a span, the key found from it by [`Locator`] (the parsed
//! document's own key and value spans, not a guess from the text).

use std::fmt;
use std::ops::Range;

use toml::de::{DeArray, DeTable, DeValue};

use crate::scenario::line_col;

/// One problem in one file, tied to a position and a dotted key where they are known.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub struct Located {
    /// The file as shown to the user (a path, or a label such as `<builtin>`).
    pub file: String,
    /// 1-based line and column (in characters) of the offending key or value, when known.
    pub position: Option<(usize, usize)>,
    /// Full dotted key, e.g. `limits.torque_max_nm` (empty when the problem has no key).
    pub key: String,
    /// What is wrong.
    pub message: String,
}

impl Located {
    /// A problem at byte `span.start` of `text` (the file's contents), under `key`.
    pub fn at(
        file: &str,
        text: &str,
        span: Range<usize>,
        key: impl Into<String>,
        message: impl Into<String>,
    ) -> Located {
        Located {
            file: file.to_owned(),
            position: Some(line_col(text, span.start)),
            key: key.into(),
            message: message.into(),
        }
    }

    /// A problem of the file as a whole (no position, no key).
    pub fn in_file(file: &str, message: impl Into<String>) -> Located {
        Located {
            file: file.to_owned(),
            position: None,
            key: String::new(),
            message: message.into(),
        }
    }

    /// serde/toml's own error (syntax, unknown key, wrong type), positioned by its span.
    pub fn from_toml(file: &str, text: &str, e: &toml::de::Error) -> Located {
        Located {
            file: file.to_owned(),
            position: e.span().map(|s| line_col(text, s.start)),
            key: String::new(),
            message: e.message().to_owned(),
        }
    }
}

/// A TOML text parsed once to answer "which key is at byte N" from the document's spans.
/// Keys are dotted, array elements indexed: `human.k_h[1].value`.
#[derive(Debug)]
pub struct Locator<'a> {
    file: &'a str,
    text: &'a str,
    // None when the text is not TOML at all (then errors carry no key).
    doc: Option<DeTable<'a>>,
}

impl<'a> Locator<'a> {
    /// `file` is how errors name the file; `text` its contents.
    pub fn new(file: &'a str, text: &'a str) -> Self {
        Locator {
            file,
            text,
            doc: DeTable::parse(text).ok().map(|t| t.into_inner()),
        }
    }

    /// The deepest key whose key or value span holds `offset` (None outside every key).
    pub fn key_at(&self, offset: usize) -> Option<String> {
        let mut path = String::new();
        table_key_at(self.doc.as_ref()?, offset, &mut path).then_some(path)
    }

    /// 1-based (line, column) of a dotted key (no array indices): of its value when the key
    /// names a value, of the key itself when it names a table (inline or not); a key that runs
    /// on past a value stops at that value. None when a part is not in the document (a default).
    /// Validation reports problems by key, after parsing; this places them in the file.
    pub fn position_of(&self, dotted_key: &str) -> Option<(usize, usize)> {
        let mut table = self.doc.as_ref()?;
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

    /// A problem at `span`, under `key`.
    pub fn at(&self, span: Range<usize>, key: &str, message: impl Into<String>) -> Located {
        Located::at(self.file, self.text, span, key, message)
    }

    /// A problem at `span`, under whatever key the span lies in.
    pub fn spanned(&self, span: Range<usize>, message: impl Into<String>) -> Located {
        let key = self.key_at(span.start).unwrap_or_default();
        Located::at(self.file, self.text, span, key, message)
    }

    /// toml's own error (syntax, unknown key, wrong type), positioned by its span and keyed by
    /// the key that span lies in.
    pub fn from_toml(&self, e: &toml::de::Error) -> Located {
        let mut l = Located::from_toml(self.file, self.text, e);
        l.message = l.message.trim_end().to_owned();
        if let Some(key) = e.span().and_then(|s| self.key_at(s.start)) {
            l.key = key;
        }
        l
    }
}

fn push_key(path: &mut String, key: &str) {
    if !path.is_empty() {
        path.push('.');
    }
    path.push_str(key);
}

/// Appends the key at `offset` below `table` to `path`; false (path unchanged) if none.
fn table_key_at(table: &DeTable<'_>, offset: usize, path: &mut String) -> bool {
    for (k, v) in table.iter() {
        let depth = path.len();
        push_key(path, k.get_ref());
        // A `[section]` table's span may not cover its body: look inside regardless.
        if value_key_at(v.get_ref(), offset, path) {
            return true;
        }
        if k.span().contains(&offset) || v.span().contains(&offset) {
            return true;
        }
        path.truncate(depth);
    }
    false
}

fn value_key_at(value: &DeValue<'_>, offset: usize, path: &mut String) -> bool {
    match value {
        DeValue::Table(t) => table_key_at(t, offset, path),
        DeValue::Array(a) => array_key_at(a, offset, path),
        _ => false,
    }
}

fn array_key_at(array: &DeArray<'_>, offset: usize, path: &mut String) -> bool {
    for (i, v) in array.iter().enumerate() {
        let depth = path.len();
        path.push_str(&format!("[{i}]"));
        if value_key_at(v.get_ref(), offset, path) || v.span().contains(&offset) {
            return true;
        }
        path.truncate(depth);
    }
    false
}

impl fmt::Display for Located {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "{}", self.file)?;
        if let Some((line, col)) = self.position {
            write!(f, ":{line}:{col}")?;
        }
        if self.key.is_empty() {
            write!(f, ": {}", self.message)
        } else {
            write!(f, ": {}: {}", self.key, self.message)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shows_file_line_col_key_and_message() {
        let text = "[a]\nb = 1\n";
        let e = Located::at("p.toml", text, 8..9, "a.b", "too small");
        assert_eq!(e.position, Some((2, 5)));
        assert_eq!(e.to_string(), "p.toml:2:5: a.b: too small");
        assert_eq!(
            Located::in_file("p.toml", "empty").to_string(),
            "p.toml: empty"
        );
        let bad = toml::from_str::<toml::Table>("x = \n").err();
        let e = bad.map(|t| Located::from_toml("q.toml", "x = \n", &t));
        assert!(e.is_some_and(|e| e.to_string().starts_with("q.toml:1:")));
    }

    const DOC: &str = "ts_s = 1\n[human]\npath = { kind = \"sine\", colour = 3 }\n\
                       k_h = [ { from_s = 0.0, value = 1.0 }, { from_s = 2.0, value = -1.0 } ]\n\
                       [[runs]]\nname = \"a\"\n[[runs]]\nname = \"b\"\n";

    fn key_of(needle: &str, nth: usize) -> Option<String> {
        let at = DOC.match_indices(needle).nth(nth).map(|(i, _)| i)?;
        Locator::new("d.toml", DOC).key_at(at)
    }

    #[test]
    fn locator_names_nested_keys_and_array_elements() {
        assert_eq!(key_of("ts_s", 0).as_deref(), Some("ts_s"));
        assert_eq!(key_of("1\n", 0).as_deref(), Some("ts_s"));
        assert_eq!(key_of("colour", 0).as_deref(), Some("human.path.colour"));
        assert_eq!(key_of("path", 0).as_deref(), Some("human.path"));
        assert_eq!(key_of("value", 1).as_deref(), Some("human.k_h[1].value"));
        assert_eq!(key_of("{ from_s = 2", 0).as_deref(), Some("human.k_h[1]"));
        assert_eq!(key_of("\"b\"", 0).as_deref(), Some("runs[1].name"));
        assert_eq!(Locator::new("x", "not = = toml").key_at(0), None);
    }

    #[test]
    fn locator_places_dotted_keys() {
        let l = Locator::new("d.toml", DOC);
        assert_eq!(l.position_of("ts_s"), Some((1, 8)));
        // A table (inline too): its key; a value: the value; past a value: that value.
        assert_eq!(l.position_of("human"), Some((2, 2)));
        assert_eq!(l.position_of("human.path"), Some((3, 1)));
        assert_eq!(l.position_of("human.path.kind"), Some((3, 17)));
        assert_eq!(l.position_of("ts_s.deeper"), Some((1, 8)));
        assert_eq!(l.position_of("human.nope"), None);
        assert_eq!(Locator::new("x", "not = = toml").position_of("not"), None);
    }

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)] // read only by serde: the errors are the point
    struct Raw {
        human: Human,
    }

    #[derive(Debug, serde::Deserialize)]
    #[serde(deny_unknown_fields)]
    #[allow(dead_code)]
    struct Human {
        k_h: f64,
        b_h: f64,
    }

    fn toml_error(text: &str) -> Located {
        match toml::from_str::<Raw>(text) {
            Ok(r) => panic!("accepted {r:?}"),
            Err(e) => Locator::new("h.toml", text).from_toml(&e),
        }
    }

    #[test]
    fn locator_places_toml_errors_at_value_and_table() {
        // A type error is reported at the value, under its key.
        let e = toml_error("[human]\nk_h = \"x\"\nb_h = 1.0\n");
        assert_eq!((e.position, e.key.as_str()), (Some((2, 7)), "human.k_h"));
        assert!(e.message.contains("expected f64"), "{e}");
        // A missing key is reported at the table that lacks it.
        let e = toml_error("[human]\nk_h = 1.0\n");
        assert_eq!((e.position, e.key.as_str()), (Some((1, 1)), "human"));
        assert!(e.message.contains("missing field `b_h`"), "{e}");
        // An unknown key, at the key.
        let e = toml_error("[human]\nk_h = 1.0\nb_h = 1.0\nk_hh = 2\n");
        assert_eq!((e.position, e.key.as_str()), (Some((4, 1)), "human.k_hh"));
        assert_eq!(
            Locator::new("h.toml", "a = 1\n")
                .spanned(4..5, "bad")
                .to_string(),
            "h.toml:1:5: a: bad"
        );
    }
}
