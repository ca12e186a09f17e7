//! Where things are in a TOML text: byte offset ↔ line and column, and the dotted key at an
//! offset (to name the field in errors that only carry a span).

/// Byte offset → 1-based line and column (in characters): the workspace's one implementation.
pub use hsc_control::scenario::line_col;

/// The dotted key at `offset` as far as the text shows it, for naming the field in TOML
/// errors: the last `[table]` header above, the key that opens the line, and the bare key
/// that starts at `offset` (for a key inside an inline table on that line).
pub fn key_path_at(text: &str, offset: usize) -> String {
    let offset = offset.min(text.len());
    let before = text.get(..offset).unwrap_or(text);
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let line = text
        .get(line_start..)
        .and_then(|l| l.lines().next())
        .unwrap_or("");
    let ident = |s: &str| -> String {
        s.chars()
            .take_while(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
            .collect()
    };
    let header_of = |l: &str| {
        let l = l.trim();
        l.starts_with('[').then(|| {
            l.trim_start_matches('[')
                .split(']')
                .next()
                .unwrap_or("")
                .trim()
                .to_string()
        })
    };
    if let Some(h) = header_of(line) {
        return h;
    }
    let mut parts: Vec<String> = Vec::new();
    if let Some(h) = text
        .get(..line_start)
        .unwrap_or("")
        .lines()
        .rev()
        .find_map(header_of)
    {
        parts.push(h);
    }
    let line_key = ident(line.trim_start());
    let here = ident(text.get(offset..).unwrap_or(""));
    if !line_key.is_empty() {
        parts.push(line_key.clone());
    }
    // A value (`-1.0`, `5`) is not a key: only a bare key starting like an identifier counts.
    let here_is_key = here
        .chars()
        .next()
        .is_some_and(|c| c.is_ascii_alphabetic() || c == '_');
    if here_is_key && here != line_key {
        parts.push(here);
    }
    if parts.is_empty() {
        "(top level)".to_string()
    } else {
        parts.join(".")
    }
}

/// Byte offset of a 1-based line and column (in characters).
pub fn offset_of(text: &str, line: usize, col: usize) -> usize {
    let start: usize = text
        .split_inclusive('\n')
        .take(line.saturating_sub(1))
        .map(str::len)
        .sum();
    let rest = text.get(start..).unwrap_or("");
    start
        + rest
            .char_indices()
            .nth(col.saturating_sub(1))
            .map_or(rest.len(), |(i, _)| i)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_paths_name_tables_lines_and_inline_keys() {
        let t = "ts_s = 1\n[human]\npath = { kind = \"sine\", colour = 3 }\n[[x.y]]\n";
        assert_eq!(key_path_at(t, 0), "ts_s");
        let colour = t.find("colour").unwrap_or(0);
        assert_eq!(key_path_at(t, colour), "human.path.colour");
        assert_eq!(key_path_at(t, t.find("path").unwrap_or(0)), "human.path");
        assert_eq!(key_path_at(t, t.find("human").unwrap_or(0)), "human");
        assert_eq!(key_path_at(t, t.find("x.y").unwrap_or(0)), "x.y");
        assert_eq!(offset_of(t, 3, 1), t.find("path").unwrap_or(0));
        assert_eq!(line_col(t, colour), (3, 25));
        assert_eq!(offset_of(t, 3, 25), colour);
    }
}
