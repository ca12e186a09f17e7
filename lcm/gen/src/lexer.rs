//! Splits schema text into tokens with line/column positions.
//!
//! Unlike official lcm-gen's tokenizer, `{` and `}` are always tokens of their own, and a dotted
//! name (`demo.point_t`) is one identifier token. Comments are kept, marked with whether they
//! stand on their own line, so the parser can turn them into doc comments.

use std::fmt;

use crate::error::SchemaError;
use crate::ir::Loc;

/// The kinds of token a schema is made of.
#[derive(Debug, Clone, PartialEq)]
pub enum Tok {
    /// `name` or `a.b.name`.
    Ident(String),
    /// Anything starting like a number (`12`, `0x1F`, `-3`, `2.5e-3`), validated by the parser.
    Number(String),
    /// One of `{ } [ ] ; , =`.
    Punct(char),
    /// Comment text with the markers stripped. `own_line` is false for a comment that follows
    /// a token on the same line.
    Comment {
        /// The comment without `//`, `/*`, `*/` (one text per comment).
        text: String,
        /// Whether the comment stands on a line of its own.
        own_line: bool,
    },
    /// A character that starts no token.
    Unknown(char),
    /// The end of the input (always the last token).
    Eof,
}

impl fmt::Display for Tok {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            Tok::Ident(s) | Tok::Number(s) => write!(f, "'{s}'"),
            Tok::Punct(c) => write!(f, "'{c}'"),
            Tok::Comment { .. } => f.write_str("a comment"),
            Tok::Unknown(c) if c.is_control() || c.is_whitespace() => write!(f, "{c:?}"),
            Tok::Unknown(c) => write!(f, "'{c}'"),
            Tok::Eof => f.write_str("end of file"),
        }
    }
}

/// One token and where it starts.
#[derive(Debug, Clone, PartialEq)]
pub struct Token {
    /// What it is.
    pub tok: Tok,
    /// Its first character's position.
    pub loc: Loc,
}

struct Cursor<'a> {
    chars: std::iter::Peekable<std::str::Chars<'a>>,
    line: u32,
    col: u32,
}

impl Cursor<'_> {
    fn peek(&mut self) -> Option<char> {
        self.chars.peek().copied()
    }
    /// The character after the next one.
    fn peek2(&self) -> Option<char> {
        let mut it = self.chars.clone();
        it.next();
        it.next()
    }
    fn bump(&mut self) -> Option<char> {
        let c = self.chars.next()?;
        if c == '\n' {
            self.line = self.line.saturating_add(1);
            self.col = 1;
        } else {
            self.col = self.col.saturating_add(1);
        }
        Some(c)
    }
    fn loc(&self) -> Loc {
        Loc {
            line: self.line,
            col: self.col,
        }
    }
}

fn is_ident_start(c: char) -> bool {
    c.is_ascii_alphabetic() || c == '_'
}

fn is_ident_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// Tokenizes `src`; the last token is always [`Tok::Eof`].
pub fn tokenize(file: &str, src: &str) -> Result<Vec<Token>, SchemaError> {
    let mut cur = Cursor {
        chars: src.chars().peekable(),
        line: 1,
        col: 1,
    };
    let mut out = Vec::new();
    // Line of the last token (comments included), to tell own-line comments from trailing ones.
    let mut last_line = 0;
    while let Some(c) = cur.peek() {
        let loc = cur.loc();
        if c.is_whitespace() {
            cur.bump();
            continue;
        }
        let tok = if c == '/' && cur.peek2() == Some('/') {
            cur.bump();
            let mut text = String::new();
            while let Some(c) = cur.peek() {
                if c == '\n' {
                    break;
                }
                text.push(c);
                cur.bump();
            }
            Tok::Comment {
                text: text.trim_start_matches('/').trim().to_owned(),
                own_line: last_line != loc.line,
            }
        } else if c == '/' && cur.peek2() == Some('*') {
            cur.bump();
            cur.bump();
            let mut text = String::new();
            loop {
                match cur.bump() {
                    None => {
                        return Err(SchemaError::new(
                            file,
                            loc,
                            "unterminated comment: expected '*/' before end of file",
                        ));
                    }
                    Some('*') if cur.peek() == Some('/') => {
                        cur.bump();
                        break;
                    }
                    Some(c) => text.push(c),
                }
            }
            Tok::Comment {
                text: clean_block_comment(&text),
                own_line: last_line != loc.line,
            }
        } else if is_ident_start(c) {
            let mut text = String::new();
            loop {
                while let Some(c) = cur.peek().filter(|&c| is_ident_char(c)) {
                    text.push(c);
                    cur.bump();
                }
                if cur.peek() == Some('.') && cur.peek2().is_some_and(is_ident_start) {
                    text.push('.');
                    cur.bump();
                } else {
                    break;
                }
            }
            Tok::Ident(text)
        } else if c.is_ascii_digit()
            || (c == '-' || c == '.') && cur.peek2().is_some_and(|d| d.is_ascii_digit() || d == '.')
        {
            let mut text = String::new();
            text.push(c);
            cur.bump();
            while let Some(c) = cur.peek() {
                let hex = text.starts_with("0x") || text.starts_with("-0x");
                let after_exponent = !hex && text.ends_with(['e', 'E']);
                let sign = after_exponent && (c == '+' || c == '-');
                if !(c.is_ascii_alphanumeric() || c == '.' || c == '_' || sign) {
                    break;
                }
                text.push(c);
                cur.bump();
            }
            Tok::Number(text)
        } else if "{}[];,=".contains(c) {
            cur.bump();
            Tok::Punct(c)
        } else {
            cur.bump();
            Tok::Unknown(c)
        };
        last_line = cur.line;
        out.push(Token { tok, loc });
    }
    out.push(Token {
        tok: Tok::Eof,
        loc: cur.loc(),
    });
    Ok(out)
}

/// Strips the ` * ` gutter of a block comment and blank first/last lines.
fn clean_block_comment(raw: &str) -> String {
    let lines: Vec<&str> = raw
        .lines()
        .map(|l| {
            let t = l.trim();
            let t = t.trim_start_matches('*');
            t.strip_prefix(' ').unwrap_or(t).trim_end()
        })
        .collect();
    let start = lines
        .iter()
        .position(|l| !l.is_empty())
        .unwrap_or(lines.len());
    let end = lines
        .iter()
        .rposition(|l| !l.is_empty())
        .map_or(start, |e| e + 1);
    lines[start..end].join("\n")
}

#[cfg(test)]
mod tests {
    use super::*;

    fn toks(src: &str) -> Vec<Tok> {
        tokenize("t.lcm", src)
            .unwrap()
            .into_iter()
            .map(|t| t.tok)
            .collect()
    }

    #[test]
    fn splits_braces_names_and_numbers() {
        assert_eq!(
            toks("struct a{demo.p_t x[0x3];const double G=-2.5e-3;}"),
            vec![
                Tok::Ident("struct".into()),
                Tok::Ident("a".into()),
                Tok::Punct('{'),
                Tok::Ident("demo.p_t".into()),
                Tok::Ident("x".into()),
                Tok::Punct('['),
                Tok::Number("0x3".into()),
                Tok::Punct(']'),
                Tok::Punct(';'),
                Tok::Ident("const".into()),
                Tok::Ident("double".into()),
                Tok::Ident("G".into()),
                Tok::Punct('='),
                Tok::Number("-2.5e-3".into()),
                Tok::Punct(';'),
                Tok::Punct('}'),
                Tok::Eof,
            ]
        );
    }

    #[test]
    fn comments_know_if_they_trail() {
        let t = toks("// lead\nint32_t x; // trail\n/* a\n * b\n */");
        assert_eq!(
            t[0],
            Tok::Comment {
                text: "lead".into(),
                own_line: true
            }
        );
        assert_eq!(
            t[4],
            Tok::Comment {
                text: "trail".into(),
                own_line: false
            }
        );
        assert_eq!(
            t[5],
            Tok::Comment {
                text: "a\nb".into(),
                own_line: true
            }
        );
    }

    #[test]
    fn positions_are_one_based() {
        let t = tokenize("t.lcm", "a\n  b").unwrap();
        assert_eq!(t[0].loc, Loc { line: 1, col: 1 });
        assert_eq!(t[1].loc, Loc { line: 2, col: 3 });
    }

    #[test]
    fn unterminated_comment_is_an_error() {
        let e = tokenize("t.lcm", "\n  /* open").unwrap_err();
        assert_eq!(
            e.to_string(),
            "t.lcm:2:3: unterminated comment: expected '*/' before end of file"
        );
    }
}
