//! The workspace's one located error for its TOML files (hscd's config, trial protocols, and
//! any reader that names a file, a position and a key): ripgrep globset's `Error { glob, kind }`
//! shape, here `file:line:col: key: message`, with the position taken from the TOML span.

use std::fmt;
use std::ops::Range;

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
}
