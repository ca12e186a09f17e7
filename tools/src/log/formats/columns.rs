//! The flat columns of one (channel, type), shared by Parquet and `hsc-log plot`: exactly the
//! CSV export's columns ([`Shape::columns`]: `tick`, `preview_angle_rad[0]`, `origin.x`), each
//! with the primitive the schema declares for it and the member's comment.
//!
//! The [`Shape`] (variable arrays as wide as the longest seen) comes from a first pass over the
//! log; [`cells`] then lays a decoded message out in exactly those columns, `None` where a
//! shorter variable array has no element.

use lcm_gen::ir::Primitive;

use super::docs::Docs;
use crate::schema::registry::Elem;
use crate::schema::{Registry, Shape, Value};

/// One flat column.
#[derive(Debug, Clone, PartialEq)]
pub struct Column {
    /// The CSV header of the column (`m[1][2]`, `origin.x`).
    pub name: String,
    /// The LCM primitive of the column's values.
    pub prim: Primitive,
    /// The comment of the innermost member the column belongs to.
    pub doc: Option<String>,
    /// Whether some message may lack the value (inside a variable-length array).
    pub nullable: bool,
}

/// The columns of `type_name` laid out as `shape`; empty if the registry lacks the type.
pub fn columns(reg: &Registry, docs: &Docs, type_name: &str, shape: &Shape) -> Vec<Column> {
    let mut out = Vec::new();
    if let Some(idx) = reg.index_of_name(type_name) {
        push_struct(reg, docs, idx, shape, "", false, &mut out);
    }
    out
}

fn push_struct(
    reg: &Registry,
    docs: &Docs,
    idx: usize,
    shape: &Shape,
    prefix: &str,
    nullable: bool,
    out: &mut Vec<Column>,
) {
    let (Some(t), Shape::Struct(fields)) = (reg.type_at(idx), shape) else {
        return;
    };
    for (m, (name, s)) in t.members.iter().zip(fields) {
        let path = if prefix.is_empty() {
            name.to_string()
        } else {
            format!("{prefix}.{name}")
        };
        let doc = docs.member(&t.name, name).map(str::to_owned);
        let var = m
            .dims
            .iter()
            .map(|d| matches!(d, crate::schema::registry::DimLayout::Member(_)))
            .collect::<Vec<_>>();
        push_member(reg, docs, m.elem, &var, s, &path, &doc, nullable, out);
    }
}

#[allow(clippy::too_many_arguments)]
fn push_member(
    reg: &Registry,
    docs: &Docs,
    elem: Elem,
    var_dims: &[bool],
    shape: &Shape,
    prefix: &str,
    doc: &Option<String>,
    nullable: bool,
    out: &mut Vec<Column>,
) {
    if let Some((&var, rest)) = var_dims.split_first() {
        if let Shape::Array { len, elem: es } = shape {
            for i in 0..*len {
                let p = format!("{prefix}[{i}]");
                push_member(reg, docs, elem, rest, es, &p, doc, nullable || var, out);
            }
        }
        return;
    }
    match elem {
        Elem::Prim(prim) => {
            if matches!(shape, Shape::Scalar) {
                out.push(Column {
                    name: prefix.to_owned(),
                    prim,
                    doc: doc.clone(),
                    nullable,
                });
            }
        }
        Elem::Struct(j) => push_struct(reg, docs, j, shape, prefix, nullable, out),
    }
}

/// Appends exactly `shape.width()` cells for `v` (the layout of [`Shape::row`]): its scalars,
/// `None` where the shape has an element `v` lacks.
pub fn cells<'v>(shape: &Shape, v: &'v Value, out: &mut Vec<Option<&'v Value>>) {
    match (shape, v) {
        (Shape::Empty, _) => {}
        (Shape::Scalar, v) if v.is_scalar() => out.push(Some(v)),
        (Shape::Struct(fields), Value::Struct(s)) if fields.len() == s.fields.len() => {
            for ((_, fs), (_, fv)) in fields.iter().zip(&s.fields) {
                cells(fs, fv, out);
            }
        }
        (Shape::Array { len, elem }, Value::Array(items)) => {
            for i in 0..*len {
                match items.get(i) {
                    Some(it) => cells(elem, it, out),
                    None => out.extend(std::iter::repeat_n(None, elem.width())),
                }
            }
        }
        (s, _) => out.extend(std::iter::repeat_n(None, s.width())),
    }
}
