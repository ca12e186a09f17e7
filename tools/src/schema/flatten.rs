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
    /// One primitive: one column.
    Scalar,
    /// A struct's members in schema order.
    Struct(Vec<(Arc<str>, Shape)>),
    /// An array: its elements' columns one after the other.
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

/// [`Shape::write_row`] while walking, without the value tree: `,cell` per column of `shape`
/// for the message being walked (empty cells where it has fewer array elements).
pub(crate) struct ShapeRow<'s, 'o> {
    root: &'s Shape,
    out: &'o mut Vec<u8>,
    stack: &'o mut Vec<RowFrame<'s>>,
}

/// One open struct or array of a [`ShapeRow`] walk.
#[derive(Debug)]
pub(crate) enum RowFrame<'s> {
    Struct {
        fields: &'s [(Arc<str>, Shape)],
        cur: Option<&'s Shape>,
    },
    Array {
        len: usize,
        elem: &'s Shape,
        seen: usize,
    },
    /// Inside something the shape has no columns for.
    Skip,
}

impl<'s, 'o> ShapeRow<'s, 'o> {
    pub(crate) fn new(
        root: &'s Shape,
        out: &'o mut Vec<u8>,
        stack: &'o mut Vec<RowFrame<'s>>,
    ) -> Self {
        stack.clear();
        Self { root, out, stack }
    }

    /// The shape of the value that comes next (`None`: no columns for it).
    fn next_shape(&mut self) -> Option<&'s Shape> {
        match self.stack.last_mut() {
            None => Some(self.root),
            Some(RowFrame::Struct { cur, .. }) => *cur,
            Some(RowFrame::Array { len, elem, seen }) => {
                let s = (*seen < *len).then_some(*elem);
                *seen += 1;
                s
            }
            Some(RowFrame::Skip) => None,
        }
    }

    fn blank(&mut self, s: &Shape) {
        self.out.extend(std::iter::repeat_n(b',', s.width()));
    }
}

impl<'a> super::walk::Visitor<'a> for ShapeRow<'_, '_> {
    fn begin_struct(&mut self, _ty: &super::TypeInfo) {
        let frame = match self.next_shape() {
            Some(Shape::Struct(fields)) => RowFrame::Struct { fields, cur: None },
            Some(Shape::Empty) | None => RowFrame::Skip,
            Some(s) => {
                self.blank(s);
                RowFrame::Skip
            }
        };
        self.stack.push(frame);
    }
    fn member(&mut self, _ty: &super::TypeInfo, index: usize) {
        if let Some(RowFrame::Struct { fields, cur }) = self.stack.last_mut() {
            *cur = fields.get(index).map(|(_, s)| s);
        }
    }
    fn end_struct(&mut self) {
        self.stack.pop();
    }
    fn begin_array(&mut self, _len: usize) {
        let frame = match self.next_shape() {
            Some(Shape::Array { len, elem }) => RowFrame::Array {
                len: *len,
                elem,
                seen: 0,
            },
            Some(Shape::Empty) | None => RowFrame::Skip,
            Some(s) => {
                self.blank(s);
                RowFrame::Skip
            }
        };
        self.stack.push(frame);
    }
    fn end_array(&mut self) {
        if let Some(RowFrame::Array { len, elem, seen }) = self.stack.pop() {
            if seen < len {
                let n = (len - seen) * elem.width();
                self.out.extend(std::iter::repeat_n(b',', n));
            }
        }
    }
    #[inline]
    fn scalar(&mut self, s: super::walk::Scalar<'a>) {
        match self.next_shape() {
            Some(Shape::Scalar) => {
                self.out.push(b',');
                super::plan::push_csv_scalar(self.out, s);
            }
            Some(Shape::Empty) | None => {}
            Some(other) => self.blank(other),
        }
    }
}

/// [`Shape::merge`] while walking, without the value tree: widens `shape` to cover the message
/// being walked. Walk a message with it only after it validated (a failed walk stops midway,
/// and the shape would cover the part seen).
pub(crate) struct ShapeMerge<'s> {
    root: &'s mut Shape,
    /// From the root to the value being walked: `Some(i)` a struct member, `None` an array
    /// element.
    path: Vec<Option<usize>>,
}

impl<'s> ShapeMerge<'s> {
    pub(crate) fn new(root: &'s mut Shape) -> Self {
        Self {
            root,
            path: Vec::with_capacity(8),
        }
    }

    /// The shape node of the value being walked (`None` where the shape is of another kind).
    fn node(&mut self) -> Option<&mut Shape> {
        let mut s: &mut Shape = self.root;
        for step in &self.path {
            s = match (s, step) {
                (Shape::Struct(fields), Some(i)) => &mut fields.get_mut(*i)?.1,
                (Shape::Array { elem, .. }, None) => elem,
                _ => return None,
            };
        }
        Some(s)
    }
}

impl<'a> super::walk::Visitor<'a> for ShapeMerge<'_> {
    fn begin_struct(&mut self, ty: &super::TypeInfo) {
        if let Some(s) = self.node() {
            if *s == Shape::Empty {
                *s = Shape::Struct(
                    ty.members
                        .iter()
                        .map(|m| (m.name.clone(), Shape::Empty))
                        .collect(),
                );
            }
        }
        self.path.push(Some(usize::MAX));
    }
    fn member(&mut self, _ty: &super::TypeInfo, index: usize) {
        if let Some(step) = self.path.last_mut() {
            *step = Some(index);
        }
    }
    fn end_struct(&mut self) {
        self.path.pop();
    }
    fn begin_array(&mut self, len: usize) {
        match self.node() {
            Some(s @ Shape::Empty) => {
                *s = Shape::Array {
                    len,
                    elem: Box::new(Shape::Empty),
                }
            }
            Some(Shape::Array { len: l, .. }) => *l = (*l).max(len),
            _ => {}
        }
        self.path.push(None);
    }
    fn end_array(&mut self) {
        self.path.pop();
    }
    #[inline]
    fn scalar(&mut self, _s: super::walk::Scalar<'a>) {
        if let Some(s @ Shape::Empty) = self.node() {
            *s = Shape::Scalar;
        }
    }
}
