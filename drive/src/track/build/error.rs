//! Located build errors: every error names the file, and where it can the line, the column and
//! the key path or column name, then says what is wrong.

use std::fmt;

use crate::track::TrackError;

/// Where in its source an error lies.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Location {
    /// The display name of the text (a file name as the caller shows it).
    pub file: String,
    /// 1-based line.
    pub line: Option<usize>,
    /// 1-based column: a character column in TOML, a field number in CSV and JOAN.
    pub column: Option<usize>,
    /// The TOML key path (`track.segment[2].arc.radius_m`) or the CSV column name.
    pub key: Option<String>,
}

impl Location {
    pub(crate) fn file(file: &str) -> Self {
        Self {
            file: file.to_owned(),
            ..Self::default()
        }
    }

    pub(crate) fn at(file: &str, line: usize, column: Option<usize>, key: Option<String>) -> Self {
        Self {
            file: file.to_owned(),
            line: Some(line),
            column,
            key,
        }
    }

    pub(crate) fn with_key(mut self, key: impl Into<String>) -> Self {
        self.key = Some(key.into());
        self
    }
}

impl fmt::Display for Location {
    /// `file:line:column (key)`, leaving out what is unknown.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.file)?;
        if let Some(line) = self.line {
            write!(f, ":{line}")?;
            if let Some(column) = self.column {
                write!(f, ":{column}")?;
            }
        }
        if let Some(key) = &self.key {
            write!(f, " ({key})")?;
        }
        Ok(())
    }
}

/// A track that could not be built, and where the cause lies.
#[derive(Debug, thiserror::Error)]
#[error("{at}: {kind}")]
pub struct BuildError {
    /// Where.
    pub at: Location,
    /// What.
    #[source]
    pub kind: ErrorKind,
}

impl BuildError {
    pub(crate) fn new(at: Location, kind: ErrorKind) -> Self {
        Self { at, kind }
    }
}

/// What is wrong.
#[derive(Debug, thiserror::Error)]
pub enum ErrorKind {
    /// The TOML parser's or the schema's complaint (unknown key, wrong type, syntax).
    #[error("{message}")]
    Toml {
        /// The complaint, without the location.
        message: String,
    },
    /// The spec's parts do not fit together (both segments and a file, neither, ...).
    #[error("{reason}")]
    Spec {
        /// What does not fit.
        reason: String,
    },
    /// A `[[track.segment]]` with no kind or with more than one.
    #[error(
        "a segment needs exactly one of straight, arc, clothoid, lane_change; found {}",
        if found.is_empty() { "none".to_owned() } else { found.join(" and ") }
    )]
    SegmentKinds {
        /// The kinds it has (empty: none).
        found: Vec<&'static str>,
    },
    /// A number outside the range its key allows.
    #[error("must be {expected}, got {value}")]
    OutOfRange {
        /// The value given.
        value: f64,
        /// The range, as text (`> 0`, `in [0, 1]`).
        expected: &'static str,
    },
    /// A track declared closed whose end misses its start in position or heading.
    #[error(
        "a closed track must end where it starts: the end is {gap_m:.4} m from the start \
         (tolerance {tolerance_m:.4} m) and its heading {heading_gap_rad:.2e} rad off \
         (tolerance {tolerance_rad:.0e} rad)"
    )]
    NotClosed {
        /// Distance from the end to the start, m.
        gap_m: f64,
        /// The distance allowed, m.
        tolerance_m: f64,
        /// Heading difference between end and start, rad.
        heading_gap_rad: f64,
        /// The heading difference allowed, rad.
        tolerance_rad: f64,
    },
    /// The file could not be read.
    #[error("cannot read it: {source}")]
    Read {
        /// The OS error.
        #[source]
        source: std::io::Error,
    },
    /// Header columns the format does not know (refused, so a typo is not silently ignored).
    #[error("unknown column{} {}", if names.len() == 1 { "" } else { "s" }, names.join(", "))]
    UnknownColumns {
        /// The unknown names.
        names: Vec<String>,
    },
    /// A required column is missing from the header.
    #[error("the header has no column {name}")]
    MissingColumn {
        /// The column.
        name: &'static str,
    },
    /// A column named twice in the header.
    #[error("column {name} appears twice in the header")]
    DuplicateColumn {
        /// The column.
        name: String,
    },
    /// A row with the wrong number of fields.
    #[error("expected {expected} fields, got {got}")]
    FieldCount {
        /// The count (or counts) the format allows, as text.
        expected: String,
        /// The row's count.
        got: usize,
    },
    /// A field that does not parse as a number.
    #[error("not a number: {text:?}")]
    BadNumber {
        /// The field as written.
        text: String,
    },
    /// A number that is NaN or infinite.
    #[error("not a finite number: {text:?}")]
    NotFinite {
        /// The field as written.
        text: String,
    },
    /// A header and no rows.
    #[error("no data rows")]
    Empty,
    /// Fewer distinct points than a track needs.
    #[error("a track needs at least {min} distinct points, got {got}")]
    TooFewPoints {
        /// The minimum.
        min: usize,
        /// Distinct points in the file.
        got: usize,
    },
    /// A point at the same position as the one before it (no direction between them).
    #[error("the same position as line {previous_line} (consecutive points must differ)")]
    DuplicatePoint {
        /// The earlier point's line.
        previous_line: usize,
    },
    /// An imported trajectory that cannot become a track (why, as text).
    #[error("{reason}")]
    Trajectory {
        /// What is wrong.
        reason: String,
    },
    /// A JOAN trajectory's heading column fits neither degrees nor radians clearly.
    #[error(
        "cannot tell the heading unit: {reason} (RMS off the path direction: read as degrees \
         {rms_deg_rad:.3} rad, as radians {rms_rad_rad:.3} rad); set heading_unit = \"deg\" or \"rad\""
    )]
    HeadingUnitAmbiguous {
        /// Why neither reading wins.
        reason: &'static str,
        /// RMS of heading minus path direction, the column read as degrees, rad.
        rms_deg_rad: f64,
        /// The same, the column read as radians, rad.
        rms_rad_rad: f64,
    },
    /// The built geometry failed the track's own checks.
    #[error(transparent)]
    Track(#[from] TrackError),
}

/// Line and column (1-based, columns in characters) of byte offset `offset` in `text`.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    // Step back to a character boundary: a span may end inside a multi-byte character.
    let mut offset = offset;
    while !text.is_char_boundary(offset) {
        offset -= 1;
    }
    let before = &text[..offset];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let column = before[line_start..].chars().count() + 1;
    (line, column)
}

/// The TOML key path at byte offset `offset`: the innermost table header above it
/// (`[track]`, `[[track.segment]]` with its index) and the key on that line, plus the word the
/// offset points at when it is a different key (an inline table's). A best effort for error
/// messages, not a parser: it reads only header lines and `key =` prefixes.
pub fn toml_key_path(text: &str, offset: usize) -> Option<String> {
    let offset = offset.min(text.len());
    let mut header: Option<String> = None;
    let mut array_counts: Vec<(String, usize)> = Vec::new();
    let mut line_start = 0;
    let mut current_line = "";
    for line in text.split_inclusive('\n') {
        let end = line_start + line.len();
        let trimmed = line.trim();
        if trimmed.starts_with("[[") {
            if let Some(name) = trimmed
                .strip_prefix("[[")
                .and_then(|t| t.split("]]").next())
            {
                let name = name.trim().to_owned();
                let idx = match array_counts.iter_mut().find(|(n, _)| *n == name) {
                    Some((_, c)) => {
                        *c += 1;
                        *c - 1
                    }
                    None => {
                        array_counts.push((name.clone(), 1));
                        0
                    }
                };
                header = Some(format!("{name}[{idx}]"));
            }
        } else if trimmed.starts_with('[') {
            if let Some(name) = trimmed.strip_prefix('[').and_then(|t| t.split(']').next()) {
                header = Some(name.trim().to_owned());
            }
        }
        if offset < end || end == text.len() {
            current_line = line;
            break;
        }
        line_start = end;
    }
    let mut path: Vec<String> = header.into_iter().collect();
    let trimmed = current_line.trim_start();
    if !trimmed.starts_with('[') {
        if let Some((key, _)) = trimmed.split_once('=') {
            let key = key.trim();
            if !key.is_empty() {
                path.push(key.to_owned());
            }
        }
    }
    // The word under the offset, when it is a bare key inside an inline table.
    let rest = &text[offset..];
    let word: String = rest
        .chars()
        .take_while(|c| c.is_ascii_alphanumeric() || *c == '_' || *c == '-')
        .collect();
    let is_key = rest[word.len()..].trim_start().starts_with('=');
    if !word.is_empty() && is_key && path.last().is_none_or(|k| *k != word) {
        path.push(word);
    }
    (!path.is_empty()).then(|| path.join("."))
}

/// A located error from a TOML parse error: `file`'s line and column from the error's span,
/// the key path there, and the parser's message. For scenario parsers that embed
/// [`TrackSpec`](super::TrackSpec) and parse the document themselves.
pub fn toml_error(file: &str, text: &str, err: &toml::de::Error) -> BuildError {
    let mut at = Location::file(file);
    if let Some(span) = err.span() {
        let (line, column) = line_col(text, span.start);
        at.line = Some(line);
        at.column = Some(column);
        at.key = toml_key_path(text, span.start);
    }
    BuildError::new(
        at,
        ErrorKind::Toml {
            message: err.message().trim().to_owned(),
        },
    )
}
