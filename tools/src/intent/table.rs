//! CSV time tables (recorded paths, K_H/B_H over time): two named columns of a CSV file with a
//! header row, read into strictly increasing `(t_s, value)` pairs. Errors read
//! `file:line: column: message` (line 1 is the header).

use std::path::Path;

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
) -> Result<Vec<(f64, f64)>, String> {
    let text = std::fs::read_to_string(path).map_err(|e| format!("{shown}: {e}"))?;
    parse_pairs(&text, shown, time_column, value_column)
}

/// [`read_pairs`] on text already read.
pub fn parse_pairs(
    text: &str,
    shown: &str,
    time_column: &str,
    value_column: &str,
) -> Result<Vec<(f64, f64)>, String> {
    let mut rdr = csv::ReaderBuilder::new()
        .has_headers(true)
        .comment(Some(b'#'))
        .trim(csv::Trim::All)
        .from_reader(text.as_bytes());
    let headers = rdr
        .headers()
        .map_err(|e| format!("{shown}:1: header: {e}"))?
        .clone();
    let index = |name: &str| {
        headers.iter().position(|h| h == name).ok_or_else(|| {
            let have: Vec<&str> = headers.iter().collect();
            format!(
                "{shown}:1: {name}: no such column (columns: {})",
                have.join(", ")
            )
        })
    };
    let (ti, vi) = (index(time_column)?, index(value_column)?);
    let mut out: Vec<(f64, f64)> = Vec::new();
    for rec in rdr.records() {
        let rec = rec.map_err(|e| {
            let line = e.position().map_or(0, |p| p.line());
            format!("{shown}:{line}: row: {e}")
        })?;
        let line = rec.position().map_or(0, |p| p.line());
        let cell = |i: usize, name: &str| -> Result<f64, String> {
            let raw = rec
                .get(i)
                .ok_or_else(|| format!("{shown}:{line}: {name}: missing cell"))?;
            let v: f64 = raw
                .parse()
                .map_err(|_| format!("{shown}:{line}: {name}: `{raw}` is not a number"))?;
            if v.is_finite() {
                Ok(v)
            } else {
                Err(format!("{shown}:{line}: {name}: must be finite, got {raw}"))
            }
        };
        let (t, v) = (cell(ti, time_column)?, cell(vi, value_column)?);
        if let Some(&(prev, _)) = out.last()
            && t <= prev
        {
            return Err(format!(
                "{shown}:{line}: {time_column}: times must increase strictly ({t} after {prev})"
            ));
        }
        if out.len() >= MAX_ROWS {
            return Err(format!(
                "{shown}:{line}: row: more than {MAX_ROWS} rows (split the recording)"
            ));
        }
        out.push((t, v));
    }
    if out.is_empty() {
        return Err(format!(
            "{shown}:1: {value_column}: the table has no data rows"
        ));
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
