//! The decoded fields of a channel's newest message as display rows, and a short history per
//! numeric field for its sparkline.

use std::collections::{HashMap, VecDeque};

use crate::schema::Value;

/// Samples kept per numeric field (one sparkline cell each at most).
pub const HISTORY_LEN: usize = 120;
/// Elements of an array shown (and tracked) at most; `m[0..8]` of a long preview is enough to see
/// it move.
pub const MAX_ARRAY_ELEMS: usize = 8;
/// Fields tracked per channel at most.
pub const MAX_FIELDS: usize = 256;

/// One leaf of a decoded message: `origin.x`, `preview_angle_rad[3]`.
#[derive(Debug, Clone, PartialEq)]
pub struct FieldRow {
    /// The field's path from the message's root, with `.` and `[i]`.
    pub path: String,
    /// The value as text (integers exact, floats shortest round-trip).
    pub text: String,
    /// The value as a number, for plotting; `None` for strings.
    pub number: Option<f64>,
}

/// Flattens `value` into rows, struct members in schema order, arrays cut at
/// [`MAX_ARRAY_ELEMS`] (with a `…` row saying how many were left out).
pub fn rows(value: &Value) -> Vec<FieldRow> {
    let mut out = Vec::new();
    walk(value, String::new(), &mut out);
    out
}

fn walk(value: &Value, path: String, out: &mut Vec<FieldRow>) {
    if out.len() >= MAX_FIELDS {
        return;
    }
    match value {
        Value::Struct(s) => {
            for (name, v) in &s.fields {
                let p = if path.is_empty() {
                    name.to_string()
                } else {
                    format!("{path}.{name}")
                };
                walk(v, p, out);
            }
        }
        Value::Array(items) => {
            for (i, v) in items.iter().take(MAX_ARRAY_ELEMS).enumerate() {
                walk(v, format!("{path}[{i}]"), out);
            }
            if items.len() > MAX_ARRAY_ELEMS {
                out.push(FieldRow {
                    path: format!("{path}[…]"),
                    text: format!("{} more", items.len() - MAX_ARRAY_ELEMS),
                    number: None,
                });
            }
        }
        scalar => {
            let mut text = String::new();
            scalar.write_scalar(&mut text);
            let number = match scalar {
                Value::Str(_) => None,
                v => v.as_f64(),
            };
            out.push(FieldRow { path, text, number });
        }
    }
}

/// Recent values per numeric field path.
#[derive(Debug, Clone, Default)]
pub struct FieldHistory {
    series: HashMap<String, VecDeque<f64>>,
}

impl FieldHistory {
    /// Appends every numeric row's value to its series.
    pub fn push(&mut self, rows: &[FieldRow]) {
        for r in rows {
            let Some(v) = r.number else { continue };
            if !self.series.contains_key(&r.path) && self.series.len() >= MAX_FIELDS {
                continue;
            }
            let s = self.series.entry(r.path.clone()).or_default();
            if s.len() == HISTORY_LEN {
                s.pop_front();
            }
            s.push_back(v);
        }
    }

    /// The series of `path`, oldest first.
    pub fn series(&self, path: &str) -> Option<&VecDeque<f64>> {
        self.series.get(path)
    }
}

/// Sparkline heights 0..=max for `series`: scaled between its own min and max (a flat series is
/// all mid-height, so a constant field still shows a line). Non-finite values become 0.
pub fn sparkline_levels(series: &VecDeque<f64>, max_level: u64) -> Vec<u64> {
    let finite = series.iter().copied().filter(|v| v.is_finite());
    let (lo, hi) = finite.fold((f64::INFINITY, f64::NEG_INFINITY), |(lo, hi), v| {
        (lo.min(v), hi.max(v))
    });
    series
        .iter()
        .map(|&v| {
            if !v.is_finite() {
                0
            } else if hi > lo {
                // 1..=max so the minimum is still visible.
                1 + ((v - lo) / (hi - lo) * (max_level - 1) as f64).round() as u64
            } else {
                max_level.div_ceil(2)
            }
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schema::StructValue;
    use std::sync::Arc;

    fn msg() -> Value {
        Value::Struct(Box::new(StructValue {
            type_name: Arc::from("t.a"),
            fields: vec![
                (Arc::from("tick"), Value::I64(7)),
                (Arc::from("name"), Value::Str("sim".into())),
                (
                    Arc::from("p"),
                    Value::Array((0..10).map(|i| Value::F64(f64::from(i) / 2.0)).collect()),
                ),
                (
                    Arc::from("o"),
                    Value::Struct(Box::new(StructValue {
                        type_name: Arc::from("t.b"),
                        fields: vec![(Arc::from("ok"), Value::Bool(true))],
                    })),
                ),
            ],
        }))
    }

    #[test]
    fn rows_flatten_in_schema_order_with_arrays_cut() {
        let r = rows(&msg());
        let paths: Vec<&str> = r.iter().map(|r| r.path.as_str()).collect();
        assert_eq!(paths[..3], ["tick", "name", "p[0]"]);
        assert_eq!(paths[9], "p[7]");
        assert_eq!(paths[10], "p[…]");
        assert_eq!(r[10].text, "2 more");
        assert_eq!(paths[11], "o.ok");
        assert_eq!(r[0].number, Some(7.0));
        assert_eq!(r[1].number, None);
        assert_eq!(r[3].text, "0.5");
        assert_eq!(r[11].number, Some(1.0));
    }

    #[test]
    fn history_keeps_the_newest_values() {
        let mut h = FieldHistory::default();
        for i in 0..(HISTORY_LEN + 5) {
            h.push(&[FieldRow {
                path: "x".into(),
                text: String::new(),
                number: Some(i as f64),
            }]);
        }
        let s = h.series("x").map(|s| s.iter().copied().collect::<Vec<_>>());
        let s = s.unwrap_or_default();
        assert_eq!(s.len(), HISTORY_LEN);
        assert_eq!(s[0], 5.0);
        assert_eq!(s[HISTORY_LEN - 1], (HISTORY_LEN + 4) as f64);
        assert!(h.series("y").is_none());
    }

    #[test]
    fn sparkline_scales_between_min_and_max() {
        let s: VecDeque<f64> = [0.0, 5.0, 10.0, f64::NAN].into_iter().collect();
        assert_eq!(sparkline_levels(&s, 8), [1, 5, 8, 0]);
        let flat: VecDeque<f64> = [3.0, 3.0].into_iter().collect();
        assert_eq!(sparkline_levels(&flat, 8), [4, 4]);
    }
}
