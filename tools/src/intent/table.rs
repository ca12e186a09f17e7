//! CSV time tables (recorded paths, K_H/B_H over time): two named columns of a CSV file with a
//! header row, read into strictly increasing `(t_s, value)` pairs. Errors read
//! `file:line: column: message` (line 1 is the header).

use std::path::Path;

/// One problem in a CSV table: `file:line: column: message` (line 0 when unknown).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{file}:{line}: {column}: {message}")]
pub struct TableError {
    /// The file as named in the script.
    pub file: String,
    /// 1-based line (1 is the header).
    pub line: u64,
    /// The column (or `header`, `row`) the problem is in.
    pub column: String,
    /// What is wrong there.
    pub message: String,
}

/// The file could not be read at all.
#[derive(Debug, thiserror::Error)]
#[error("{file}: {source}")]
pub struct ReadError {
    /// The file as named in the script.
    pub file: String,
    /// Why it could not be read.
    #[source]
    pub source: std::io::Error,
}

/// Why a table could not be used.
#[derive(Debug, thiserror::Error)]
pub enum PairsError {
    /// The file could not be read.
    #[error(transparent)]
    Read(#[from] ReadError),
    /// Its contents are wrong at a line and column.
    #[error(transparent)]
    Table(#[from] TableError),
}

/// Largest table accepted, rows (a 1 kHz recording of over 16 minutes).
pub const MAX_ROWS: usize = 1_000_000;

/// Reads columns `time_column` (seconds) and `value_column` of the CSV at `path`; `shown` is
/// how the file is named in messages. Blank lines and lines starting with `#` are skipped;
/// cells are trimmed.
pub fn read_pairs(
    path: &Path,
    shown: &str,
    time_column: &str,
    value_column: &str,
) -> Result<Vec<(f64, f64)>, PairsError> {
    let text = std::fs::read_to_string(path).map_err(|source| ReadError {
        file: shown.to_string(),
        source,
    })?;
    Ok(parse_pairs(&text, shown, time_column, value_column)?)
}

/// [`read_pairs`] on text already read.
pub fn parse_pairs(
    text: &str,
    shown: &str,
    time_column: &str,
    value_column: &str,
) -> Result<Vec<(f64, f64)>, TableError> {
    let err = |line: u64, column: &str, message: String| TableError {
        file: shown.to_string(),
        line,
        column: column.to_string(),
        message,
    };
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let headers = rdr
        .headers()
        .map_err(|e| err(1, "header", e.to_string()))?
        .clone();
    let index = |name: &str| {
        headers.iter().position(|h| h == name).ok_or_else(|| {
            let have: Vec<&str> = headers.iter().collect();
            err(
                1,
                name,
                format!("no such column (columns: {})", have.join(", ")),
            )
        })
    };
    let (ti, vi) = (index(time_column)?, index(value_column)?);
    let mut out: Vec<(f64, f64)> = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line());
            err(line, "row", e.to_string())
        })?;
        let line = rec.position().map_or(0, |p| p.line());
        let cell = |i: usize, name: &str| -> Result<f64, TableError> {
            let raw = rec
                .get(i)
                .ok_or_else(|| err(line, name, "missing cell".into()))?;
            let v: f64 = raw
                .parse()
                .map_err(|_| err(line, name, format!("`{raw}` is not a number")))?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(err(line, name, format!("must be finite, got {raw}")))
            }
        };
        let (t, v) = (cell(ti, time_column)?, cell(vi, value_column)?);
        if let Some(&(prev, _)) = out.last()
            && t <= prev
        {
            return Err(err(
                line,
                time_column,
                format!("times must increase strictly ({t} after {prev})"),
            ));
        }
        if out.len() >= MAX_ROWS {
            return Err(err(
                line,
                "row",
                format!("more than {MAX_ROWS} rows (split the recording)"),
            ));
        }
        out.push((t, v));
    }
    if out.is_empty() {
        return Err(err(1, value_column, "the table has no data rows".into()));
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn reads_named_columns_skipping_comments() {
        let t = "# recorded\nx, t_s, angle_rad\n1, 0.0, 0.1\n\n2, 0.5, -0.2\n";
        let p = parse_pairs(t, "p.csv", "t_s", "angle_rad").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(p, vec![(0.0, 0.1), (0.5, -0.2)]);
    }

    #[test]
    fn errors_name_file_line_and_column() {
        let e = |t: &str| {
            parse_pairs(t, "p.csv", "t_s", "angle_rad")
                .err()
                .map(|e| e.to_string())
                .unwrap_or_default()
        };
        assert_eq!(
            e("t_s,angle\n0,1\n"),
            "p.csv:1: angle_rad: no such column (columns: t_s, angle)"
        );
        assert_eq!(
            e("t_s,angle_rad\n0,1\n1,abc\n"),
            "p.csv:3: angle_rad: `abc` is not a number"
        );
        assert_eq!(
            e("t_s,angle_rad\n0,1\n0,2\n"),
            "p.csv:3: t_s: times must increase strictly (0 after 0)"
        );
        assert_eq!(
            e("t_s,angle_rad\n0,inf\n"),
            "p.csv:2: angle_rad: must be finite, got inf"
        );
        assert!(e("t_s,angle_rad\n").starts_with("p.csv:1: angle_rad: the table has no data"));
        assert!(e("t_s,angle_rad\n0,1,2\n").starts_with("p.csv:2: row:"));
    }
}
