//! Flattening decoded messages into CSV rows: one column per scalar, named by its path
//! (`tick`, `preview_angle_rad[0]`, `m[1][2]`, `origin.x`, `pts[3].label`).
//!
//! A [`Shape`] is the union of the values seen: it is grown with [`Shape::merge`] over every
//! message of a channel (first pass), then gives the header ([`Shape::columns`]) and lays each
//! message out in exactly that many cells ([`Shape::row`], second pass). Variable-length arrays
//! therefore get columns up to the longest seen; shorter ones leave the rest empty.

use std::sync::Arc;

use super::value::Value;

/// The column layout of a set of values of one type.
#[derive(Debug, Clone, PartialEq, Default)]
pub enum Shape {
    /// Nothing seen yet (or an array never seen with an element): no columns.
    #[default]
    Empty,
    Scalar,
    Struct(Vec<(Arc<str>, Shape)>),
    Array {
        /// Longest length seen.
        len: usize,
        /// Union of every element's shape.
        elem: Box<Shape>,
    },
}

impl Shape {
    /// The shape of one value.
    pub fn of(v: &Value) -> Shape {
        let mut s = Shape::Empty;
        s.merge(v);
        s
    }

    /// Widens the shape to cover `v` too. A value of another kind than the shape (which a
    /// channel carrying several types could produce) is ignored; callers keep one shape per type.
    pub fn merge(&mut self, v: &Value) {
        match (&mut *self, v) {
            (Shape::Empty, Value::Struct(s)) => {
                *self = Shape::Struct(
                    s.fields
                        .iter()
                        .map(|(n, fv)| (n.clone(), Shape::of(fv)))
                        .collect(),
                );
            }
            (Shape::Empty, Value::Array(items)) => {
                let mut elem = Shape::Empty;
                for it in items {
                    elem.merge(it);
                }
                *self = Shape::Array {
                    len: items.len(),
                    elem: Box::new(elem),
                };
            }
            (Shape::Empty, _) => *self = Shape::Scalar,
            (Shape::Struct(fields), Value::Struct(s)) => {
                for ((_, fs), (_, fv)) in fields.iter_mut().zip(&s.fields) {
                    fs.merge(fv);
                }
            }
            (Shape::Array { len, elem }, Value::Array(items)) => {
                *len = (*len).max(items.len());
                for it in items {
                    elem.merge(it);
                }
            }
            _ => {}
        }
    }

    /// Number of columns.
    pub fn width(&self) -> usize {
        match self {
            Shape::Empty => 0,
            Shape::Scalar => 1,
            Shape::Struct(fields) => fields.iter().map(|(_, s)| s.width()).sum(),
            Shape::Array { len, elem } => len * elem.width(),
        }
    }

    /// Column names, with `prefix` before the top level (`""` for a message's own fields).
    pub fn columns(&self, prefix: &str) -> Vec<String> {
        let mut out = Vec::with_capacity(self.width());
        self.push_columns(prefix, &mut out);
        out
    }

    fn push_columns(&self, prefix: &str, out: &mut Vec<String>) {
        match self {
            Shape::Empty => {}
            Shape::Scalar => out.push(prefix.to_owned()),
            Shape::Struct(fields) => {
                for (name, s) in fields {
                    let p = if prefix.is_empty() {
                        name.to_string()
                    } else {
                        format!("{prefix}.{name}")
                    };
                    s.push_columns(&p, out);
                }
            }
            Shape::Array { len, elem } => {
                for i in 0..*len {
                    elem.push_columns(&format!("{prefix}[{i}]"), out);
                }
            }
        }
    }

    /// Appends exactly [`Shape::width`] cells for `v`: its scalars where the shape has them,
    /// empty cells for array elements it lacks (or anything that does not fit the shape).
    pub fn row(&self, v: &Value, out: &mut Vec<String>) {
        match (self, v) {
            (Shape::Empty, _) => {}
            (Shape::Scalar, v) if v.is_scalar() => {
                let mut cell = String::new();
                v.write_scalar(&mut cell);
                out.push(cell);
            }
            (Shape::Struct(fields), Value::Struct(s)) if fields.len() == s.fields.len() => {
                for ((_, fs), (_, fv)) in fields.iter().zip(&s.fields) {
                    fs.row(fv, out);
                }
            }
            (Shape::Array { len, elem }, Value::Array(items)) => {
                for i in 0..*len {
                    match items.get(i) {
                        Some(it) => elem.row(it, out),
                        None => blank(elem.width(), out),
                    }
                }
            }
            (s, _) => blank(s.width(), out),
        }
    }
}

impl Shape {
    /// [`Shape::row`] as CSV text: appends `,` and each of the [`Shape::width`] cells, quoted
    /// as the `csv` crate quotes them.
    pub fn write_row(&self, v: &Value, out: &mut Vec<u8>) {
        match (self, v) {
            (Shape::Empty, _) => {}
            (Shape::Scalar, v) if v.is_scalar() => {
                out.push(b',');
                v.push_csv_cell(out);
            }
            (Shape::Struct(fields), Value::Struct(s)) if fields.len() == s.fields.len() => {
                for ((_, fs), (_, fv)) in fields.iter().zip(&s.fields) {
                    fs.write_row(fv, out);
                }
            }
            (Shape::Array { len, elem }, Value::Array(items)) => {
                for i in 0..*len {
                    match items.get(i) {
                        Some(it) => elem.write_row(it, out),
                        None => out.extend(std::iter::repeat_n(b',', elem.width())),
                    }
                }
            }
            (s, _) => out.extend(std::iter::repeat_n(b',', s.width())),
        }
    }

    /// Widens the shape to cover everything `other` covers (what [`Shape::merge`] of every value
    /// behind `other` would have done).
    pub fn absorb(&mut self, other: &Shape) {
        match (&mut *self, other) {
            (_, Shape::Empty) => {}
            (Shape::Empty, o) => *self = o.clone(),
            (Shape::Struct(fields), Shape::Struct(of)) => {
                for ((_, fs), (_, os)) in fields.iter_mut().zip(of) {
                    fs.absorb(os);
                }
            }
            (Shape::Array { len, elem }, Shape::Array { len: ol, elem: oe }) => {
                *len = (*len).max(*ol);
                elem.absorb(oe);
            }
            _ => {}
        }
    }
}

fn blank(n: usize, out: &mut Vec<String>) {
    out.extend(std::iter::repeat_n(String::new(), n));
}
