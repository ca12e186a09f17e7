//! The decode API for every reader of logs (export, MCAP, Parquet, plots, replay): a type's
//! columns, a message's scalars in column order, a message's JSON object. One path, one set of
//! errors, no value tree.
//!
//! ```
//! use hsc_tools::schema::{Decoder, Registry, Scalar, ScalarVisitor, Slot};
//!
//! let reg = Registry::hsc().unwrap();
//! // 1. Per type: its leaves (one per primitive member, arrays not expanded) and, for a type
//! //    without variable-length arrays, its flat columns (exactly the CSV header of
//! //    `hsc-log export` after `log_timestamp_us`).
//! let idx = reg.index_of("hsc.wheel_state_t").unwrap();
//! let layout = reg.layout(idx).unwrap();
//! let columns = layout.columns.as_ref().unwrap();
//! assert_eq!(columns[0].name, "utime");
//! # let msg = {
//! #     use lcm::Message;
//! #     hsc_lcmtypes::hsc::wheel_state_t::default().encode().unwrap()
//! # };
//!
//! // 2. Per message: every scalar, in column order, typed and borrowed from the bytes.
//! struct Sum(f64);
//! impl<'a> ScalarVisitor<'a> for Sum {
//!     fn scalar(&mut self, at: Slot, value: Scalar<'a>) {
//!         // at.ordinal: index in `columns` (fixed-shape types); at.leaf: index in `leaves`.
//!         if let Scalar::F64(v) = value { self.0 += v; }
//!     }
//! }
//! let mut dec = Decoder::new(&reg);          // one per thread, reused for every message
//! let mut sum = Sum(0.0);
//! let ty = dec.visit(&msg, &mut sum).unwrap(); // type found by the fingerprint
//! assert_eq!(ty, idx);
//!
//! // 3. Per message: its JSON object (exactly the `"value"` of an `hsc-log export` JSON line).
//! let mut out = Vec::new();
//! dec.append_json(&msg, &mut out).unwrap();
//! assert!(out.starts_with(b"{\"utime\":0,"));
//! ```
//!
//! - **Types** are registry indices ([`Registry::index_of`], [`Registry::type_index_of`] of a
//!   message, [`Registry::type_at`]); [`Registry::layout`] gives a type's [`TypeLayout`].
//! - **Leaves** ([`Leaf`]): one per primitive member reached through nested structs, in schema
//!   order, named by the member path (`origin.x`, `pts.label`), with every array dimension on
//!   the way ([`Dim::Fixed`] or [`Dim::Var`], outermost first). A Parquet writer makes one
//!   column per leaf (a list column when [`Leaf::is_variable`]); a plot picks a series by leaf.
//! - **Columns** ([`Column`]): for a fixed-shape type (no variable dimension anywhere inside),
//!   every scalar of a message, arrays expanded row-major (`m[1][2]`, `pts[3].label`): the CSV
//!   header. A type with variable arrays has `columns: None`: its CSV is as wide as the longest
//!   message seen (see [`super::Shape`]); visit its leaves instead.
//! - **Visiting** ([`Decoder::visit`], [`Decoder::visit_as`]): [`ScalarVisitor::scalar`] once per
//!   scalar in wire order, which is column order; [`Slot::ordinal`] counts the scalars of the
//!   message (the column index for a fixed-shape type), [`Slot::leaf`] is the leaf. Strings are
//!   the raw bytes without the NUL (`String::from_utf8_lossy` them, as the Python decoder does).
//!   A fixed-shape type (the wheel state, the vehicle state, the status) is decoded from a plan
//!   compiled once, by offset, without walking the schema; its strings (at most 8) split the
//!   offsets into segments, each string's length and NUL checked as the walk checks them.
//! - **JSON** ([`Decoder::append_json`]): members in schema order, compact, integers exact,
//!   floats in serde_json's shortest round-trip form, NaN/±inf as the strings `"NaN"`,
//!   `"inf"`, `"-inf"`, strings escaped as serde_json escapes them.
//! - **Errors**: the same [`DecodeError`] for the same bytes whatever the method (unknown
//!   fingerprint, short or malformed body, too many values). On an error a visitor may already
//!   have seen some of the message's scalars (discard them); `append_json` leaves `out` as it
//!   was. Nothing panics on hostile input.

use std::sync::Arc;

use lcm_gen::ir::Primitive;

use super::decode::DecodeError;
use super::flatten::{Shape, ShapeRow};
use super::registry::{DimLayout, Elem, Registry, TypeInfo};
use super::text::{push_f64_json, push_json_str};
use super::walk::{Scalar, Validate, Visitor, Walker};

/// A primitive's kind, as the schema declares it.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ScalarKind {
    /// `int8_t`.
    I8,
    /// `int16_t`.
    I16,
    /// `int32_t`.
    I32,
    /// `int64_t`.
    I64,
    /// `byte`.
    Byte,
    /// `boolean`.
    Bool,
    /// `float`.
    F32,
    /// `double`.
    F64,
    /// `string`.
    Str,
}

impl ScalarKind {
    pub(crate) fn of(p: Primitive) -> Self {
        match p {
            Primitive::Int8 => Self::I8,
            Primitive::Int16 => Self::I16,
            Primitive::Int32 => Self::I32,
            Primitive::Int64 => Self::I64,
            Primitive::Byte => Self::Byte,
            Primitive::Boolean => Self::Bool,
            Primitive::Float => Self::F32,
            Primitive::Double => Self::F64,
            Primitive::String => Self::Str,
        }
    }

    /// The LCM name (`int8_t`, `double`, `string`, ...).
    pub fn lcm_name(self) -> &'static str {
        match self {
            Self::I8 => "int8_t",
            Self::I16 => "int16_t",
            Self::I32 => "int32_t",
            Self::I64 => "int64_t",
            Self::Byte => "byte",
            Self::Bool => "boolean",
            Self::F32 => "float",
            Self::F64 => "double",
            Self::Str => "string",
        }
    }
}

/// One array dimension on a leaf's path.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Dim {
    /// The same length in every message.
    Fixed(usize),
    /// Sized per message by the named integer member of the struct that holds the array.
    Var(Arc<str>),
}

/// One primitive member of a type, reached through nested structs (arrays not expanded).
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Leaf {
    /// Member names from the top, joined by `.` (`tick`, `origin.x`, `pts.label`).
    pub name: String,
    /// The primitive's kind.
    pub kind: ScalarKind,
    /// Every array dimension from the top down to the leaf, outermost first (`pts[n].m[2]`
    /// gives `[Var("n"), Fixed(2)]`); empty for a plain scalar.
    pub dims: Vec<Dim>,
}

impl Leaf {
    /// A variable dimension on the path: the number of values differs between messages.
    pub fn is_variable(&self) -> bool {
        self.dims.iter().any(|d| matches!(d, Dim::Var(_)))
    }
}

/// One flat column of a fixed-shape type.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Column {
    /// The CSV header cell: `tick`, `preview_angle_rad[0]`, `m[1][2]`, `origin.x`.
    pub name: String,
    /// The primitive's kind.
    pub kind: ScalarKind,
    /// Index into [`TypeLayout::leaves`].
    pub leaf: usize,
}

/// A type's leaves and (for a fixed shape) its columns.
#[derive(Debug, Clone)]
pub struct TypeLayout {
    /// `package.name`.
    pub name: Arc<str>,
    /// The type's LCM fingerprint.
    pub fingerprint: u64,
    /// Every primitive member, depth first in schema order.
    pub leaves: Vec<Leaf>,
    /// `Some` when the type has no variable dimension anywhere inside: then every message
    /// visits exactly these columns in this order.
    pub columns: Option<Vec<Column>>,
}

/// [`Slot::leaf`] of scalars below a struct that contains itself (only possible through a
/// variable array); such a type's leaves stop at the recursion.
pub const NO_LEAF: usize = usize::MAX;

/// Where a visited scalar sits.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Slot {
    /// Index into [`TypeLayout::leaves`] ([`NO_LEAF`] below a recursive member).
    pub leaf: usize,
    /// 0, 1, 2, ... over the scalars of the message; the index into [`TypeLayout::columns`]
    /// for a fixed-shape type.
    pub ordinal: usize,
}

/// Receives a message's scalars in column order ([`Decoder::visit`]).
pub trait ScalarVisitor<'a> {
    /// One scalar of the message, at `at`.
    fn scalar(&mut self, at: Slot, value: Scalar<'a>);
}

/// Where a struct member's leaves are, in a root type's leaf tree.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Node {
    Leaf(usize),
    /// A nested struct: its index in [`Compiled::nodes`].
    Struct(usize),
    /// Below a recursion: no leaves.
    Cut,
}

/// One scalar of a fixed plan: its kind and byte offset in its segment of the body (for a
/// string, the offset of its length prefix).
#[derive(Debug, Clone, Copy)]
pub(crate) struct Op {
    pub(crate) prim: Primitive,
    pub(crate) offset: u32,
    /// The segment: the number of strings before this scalar.
    pub(crate) seg: u16,
    pub(crate) leaf: u32,
    /// The JSON text before the value: `lits[start..end]`.
    pub(crate) lit_start: u32,
    pub(crate) lit_end: u32,
    /// The same text zero-padded to [`KEY`] bytes when it fits (`lit_end - lit_start <= KEY`),
    /// copied whole in one fixed-size copy by the fixed-size JSON path.
    pub(crate) key: [u8; KEY],
}

/// The longest JSON text before a value (`,"member":`, with any `{` `[` of nested structs and
/// arrays) held inline in [`Op::key`]; longer ones are copied from [`FixedPlan::lits`].
pub(crate) const KEY: usize = super::text::ROOM;

/// A fixed-shape type's decode plan, compiled once: every scalar at a fixed offset in its
/// segment. A type without strings (fixed size: the wheel state) is one segment; each string
/// (the vehicle state's `source`, the status' `version`) ends one, since its length varies.
#[derive(Debug, Clone)]
pub(crate) struct FixedPlan {
    /// Without strings, the body's length; with strings, the bytes after the last one.
    pub(crate) body_len: usize,
    /// The string ops' indices in `ops`, in order (at most [`MAX_STRINGS`]).
    pub(crate) strings: Vec<usize>,
    pub(crate) ops: Vec<Op>,
    pub(crate) lits: Vec<u8>,
    /// JSON text after the last value (`}` and any closing brackets).
    pub(crate) tail: (u32, u32),
    /// Bytes one fixed-size message's JSON (or CSV cells) can take at most, reserved once per
    /// message: every literal byte, then [`super::text::ROOM`] per value and one more `ROOM`
    /// (each value takes at most ROOM bytes and each write wants ROOM spare bytes).
    pub(crate) max_text: usize,
}

/// Strings a fixed plan takes (more, and the type is walked).
const MAX_STRINGS: usize = 8;

/// Where each segment of a message starts in its body (index = segment).
type Bases = [usize; MAX_STRINGS + 1];

impl FixedPlan {
    /// The body of a message of a type without strings, if the plan applies to it: the walk
    /// would accept it (checked on a zero-filled message of the minimum length when compiling;
    /// the walk's value budget only grows with the length).
    #[inline]
    pub(crate) fn body<'a>(&self, data: &'a [u8]) -> Option<&'a [u8]> {
        if !self.strings.is_empty() {
            return None;
        }
        data.get(8..8 + self.body_len)
    }

    /// The body and its segments' starts, if the plan applies: every string's length prefix,
    /// length (at least 1), bytes and NUL inside the body, as the walk checks them, and the
    /// scalars after the last string too. Anything else is left to the walk and its errors.
    /// As for a type without strings, the walk accepted the message of the minimum length
    /// (each string empty) when compiling, and longer strings only raise its budget.
    #[inline]
    fn segments<'a>(&self, data: &'a [u8]) -> Option<(&'a [u8], Bases)> {
        let body = data.get(8..)?;
        let mut bases = [0usize; MAX_STRINGS + 1];
        let mut base = 0usize;
        for (k, &i) in self.strings.iter().enumerate() {
            let at = base.checked_add(self.ops.get(i)?.offset as usize)?;
            let prefix: [u8; 4] = body.get(at..at.checked_add(4)?)?.try_into().ok()?;
            let len = usize::try_from(i32::from_be_bytes(prefix)).ok()?;
            let end = (at + 4).checked_add(len)?;
            if len < 1 || body.get(end - 1) != Some(&0) {
                return None;
            }
            base = end;
            *bases.get_mut(k + 1)? = base;
        }
        body.get(base..base.checked_add(self.body_len)?)?;
        Some((body, bases))
    }

    /// Calls `f` with every scalar of the message in order, if the plan applies to it (else
    /// returns false and calls nothing).
    #[inline(always)]
    fn each<'a>(&self, data: &'a [u8], mut f: impl FnMut(usize, &Op, Scalar<'a>)) -> bool {
        if let Some(body) = self.body(data) {
            for (i, op) in self.ops.iter().enumerate() {
                f(i, op, read_op(body, op));
            }
            return true;
        }
        if self.strings.is_empty() {
            return false;
        }
        let Some((body, bases)) = self.segments(data) else {
            return false;
        };
        for (i, op) in self.ops.iter().enumerate() {
            let seg = usize::from(op.seg);
            let base = bases.get(seg).copied().unwrap_or(0);
            let s = match op.prim {
                Primitive::String => {
                    // Between the length prefix and the NUL before the next segment.
                    let start = base + op.offset as usize + 4;
                    let end = bases.get(seg + 1).copied().unwrap_or(0).saturating_sub(1);
                    Scalar::Str(body.get(start..end).unwrap_or_default())
                }
                _ => read_op(body.get(base..).unwrap_or_default(), op),
            };
            f(i, op, s);
        }
        true
    }
}

/// Everything compiled for one type.
#[derive(Debug, Clone)]
pub(crate) struct Compiled {
    pub(crate) layout: TypeLayout,
    /// The leaf tree: per struct node, one entry per member.
    nodes: Vec<Vec<Node>>,
    pub(crate) fixed: Option<FixedPlan>,
}

impl Registry {
    /// The registry index of a type by its full name (`hsc.wheel_state_t`).
    pub fn index_of(&self, full_name: &str) -> Option<usize> {
        self.index_of_name(full_name)
    }

    /// The leaves and columns of the type at `index`.
    pub fn layout(&self, index: usize) -> Option<&TypeLayout> {
        self.compiled.get(index).map(|c| &c.layout)
    }

    pub(crate) fn compile_plans(&mut self) {
        let compiled = (0..self.types.len()).map(|i| compile(self, i)).collect();
        self.compiled = compiled;
    }
}

fn compile(reg: &Registry, idx: usize) -> Compiled {
    let t = &reg.types[idx];
    let mut leaves = Vec::new();
    let mut nodes = Vec::new();
    let mut path = vec![idx];
    leaf_tree(reg, idx, "", &[], &mut path, &mut leaves, &mut nodes);
    let columns = t.fixed_shape.then(|| {
        let by_name: std::collections::HashMap<&str, usize> = leaves
            .iter()
            .enumerate()
            .map(|(i, l)| (l.name.as_str(), i))
            .collect();
        let mut cols = Vec::new();
        push_columns(reg, idx, "", "", &mut cols);
        cols.into_iter()
            .map(|(name, leaf, kind)| Column {
                leaf: by_name.get(leaf.as_str()).copied().unwrap_or(NO_LEAF),
                name,
                kind,
            })
            .collect()
    });
    let mut c = Compiled {
        layout: TypeLayout {
            name: t.name.clone(),
            fingerprint: t.fingerprint,
            leaves,
            columns,
        },
        nodes,
        fixed: None,
    };
    if t.fixed_shape {
        c.fixed = fixed_plan(reg, idx, &c);
    }
    c
}

/// Builds the leaf list and the node tree of a struct (node pushed first, children after).
fn leaf_tree(
    reg: &Registry,
    idx: usize,
    prefix: &str,
    dims: &[Dim],
    path: &mut Vec<usize>,
    leaves: &mut Vec<Leaf>,
    nodes: &mut Vec<Vec<Node>>,
) -> usize {
    let t = &reg.types[idx];
    let me = nodes.len();
    nodes.push(Vec::with_capacity(t.members.len()));
    for m in &t.members {
        let name = if prefix.is_empty() {
            m.name.to_string()
        } else {
            format!("{prefix}.{}", m.name)
        };
        let mut d = dims.to_vec();
        d.extend(m.dims.iter().map(|d| {
            match *d {
                DimLayout::Fixed(n) => Dim::Fixed(n),
                DimLayout::Member(j) => Dim::Var(
                    t.members
                        .get(j)
                        .map_or_else(|| Arc::from(""), |o| o.name.clone()),
                ),
            }
        }));
        let node = match m.elem {
            Elem::Prim(p) => {
                leaves.push(Leaf {
                    name,
                    kind: ScalarKind::of(p),
                    dims: d,
                });
                Node::Leaf(leaves.len() - 1)
            }
            Elem::Struct(j) if path.contains(&j) => Node::Cut,
            Elem::Struct(j) => {
                path.push(j);
                let n = leaf_tree(reg, j, &name, &d, path, leaves, nodes);
                path.pop();
                Node::Struct(n)
            }
        };
        nodes[me].push(node);
    }
    me
}

/// The flat columns of a fixed-shape struct, named as [`super::Shape::columns`] names them:
/// (column name, leaf name, kind).
fn push_columns(
    reg: &Registry,
    idx: usize,
    prefix: &str,
    leaf_prefix: &str,
    out: &mut Vec<(String, String, ScalarKind)>,
) {
    for m in &reg.types[idx].members {
        let join = |p: &str| {
            if p.is_empty() {
                m.name.to_string()
            } else {
                format!("{p}.{}", m.name)
            }
        };
        let (name, leaf) = (join(prefix), join(leaf_prefix));
        let dims: Vec<usize> = m
            .dims
            .iter()
            .map(|d| match *d {
                DimLayout::Fixed(n) => n,
                DimLayout::Member(_) => 0,
            })
            .collect();
        let mut names = Vec::new();
        expand(&name, &dims, &mut names);
        for n in names {
            match m.elem {
                Elem::Prim(p) => out.push((n, leaf.clone(), ScalarKind::of(p))),
                Elem::Struct(j) => push_columns(reg, j, &n, &leaf, out),
            }
        }
    }
}

/// `name[i][j]...` for every index, row-major.
fn expand(name: &str, dims: &[usize], out: &mut Vec<String>) {
    let Some((&n, rest)) = dims.split_first() else {
        out.push(name.to_owned());
        return;
    };
    for i in 0..n {
        let p = format!("{name}[{i}]");
        if rest.is_empty() {
            out.push(p);
        } else {
            expand(&p, rest, out);
        }
    }
}

/// Tracks which leaf the walk is at (the walker's member/struct calls over the leaf tree).
#[derive(Debug, Default)]
struct LeafTrack {
    /// (struct node, the member being walked).
    stack: Vec<(Option<usize>, Node)>,
    ordinal: usize,
}

impl LeafTrack {
    fn reset(&mut self) {
        self.stack.clear();
        self.ordinal = 0;
    }

    #[inline]
    fn begin_struct(&mut self) {
        let node = match self.stack.last() {
            None => Some(0),
            Some((_, Node::Struct(n))) => Some(*n),
            Some(_) => None,
        };
        self.stack.push((node, Node::Cut));
    }

    #[inline]
    fn member(&mut self, nodes: &[Vec<Node>], index: usize) {
        if let Some((node, m)) = self.stack.last_mut() {
            *m = node
                .and_then(|n| nodes.get(n))
                .and_then(|ms| ms.get(index))
                .copied()
                .unwrap_or(Node::Cut);
        }
    }

    #[inline]
    fn end_struct(&mut self) {
        self.stack.pop();
    }

    #[inline]
    fn slot(&mut self) -> Slot {
        let leaf = match self.stack.last() {
            Some((_, Node::Leaf(l))) => *l,
            _ => NO_LEAF,
        };
        let s = Slot {
            leaf,
            ordinal: self.ordinal,
        };
        self.ordinal += 1;
        s
    }
}

/// Adapts a [`ScalarVisitor`] to the walker's [`Visitor`].
struct Tracked<'v, 'n, V> {
    track: &'v mut LeafTrack,
    nodes: &'n [Vec<Node>],
    inner: &'v mut V,
}

impl<'a, V: ScalarVisitor<'a>> Visitor<'a> for Tracked<'_, '_, V> {
    #[inline]
    fn begin_struct(&mut self, _ty: &TypeInfo) {
        self.track.begin_struct();
    }
    #[inline]
    fn member(&mut self, _ty: &TypeInfo, index: usize) {
        self.track.member(self.nodes, index);
    }
    #[inline]
    fn end_struct(&mut self) {
        self.track.end_struct();
    }
    #[inline]
    fn scalar(&mut self, s: Scalar<'a>) {
        let at = self.track.slot();
        self.inner.scalar(at, s);
    }
}

fn prim_size(p: Primitive) -> usize {
    match p {
        Primitive::Int8 | Primitive::Byte | Primitive::Boolean => 1,
        Primitive::Int16 => 2,
        Primitive::Int32 | Primitive::Float => 4,
        Primitive::Int64 | Primitive::Double => 8,
        Primitive::String => 0,
    }
}

fn prim_of(s: &Scalar<'_>) -> Primitive {
    match s {
        Scalar::I8(_) => Primitive::Int8,
        Scalar::I16(_) => Primitive::Int16,
        Scalar::I32(_) => Primitive::Int32,
        Scalar::I64(_) => Primitive::Int64,
        Scalar::Byte(_) => Primitive::Byte,
        Scalar::Bool(_) => Primitive::Boolean,
        Scalar::F32(_) => Primitive::Float,
        Scalar::F64(_) => Primitive::Double,
        Scalar::Str(_) => Primitive::String,
    }
}

/// Records a walk of a zero-filled message as a fixed plan: the JSON writer's text between
/// values becomes literals, every scalar an op at the running offset.
struct Recorder<'k> {
    json: JsonWriter<'k>,
    track: LeafTrack,
    nodes: &'k [Vec<Node>],
    ops: Vec<Op>,
    lit_start: usize,
    /// Offset in the current segment, and the segment (strings so far).
    offset: usize,
    seg: usize,
}

impl<'a> Visitor<'a> for Recorder<'_> {
    fn begin_struct(&mut self, ty: &TypeInfo) {
        self.track.begin_struct();
        self.json.begin_struct(ty);
    }
    fn member(&mut self, ty: &TypeInfo, index: usize) {
        self.track.member(self.nodes, index);
        self.json.member(ty, index);
    }
    fn end_struct(&mut self) {
        self.track.end_struct();
        self.json.end_struct();
    }
    fn begin_array(&mut self, len: usize) {
        self.json.begin_array(len);
    }
    fn end_array(&mut self) {
        self.json.end_array();
    }
    fn scalar(&mut self, s: Scalar<'a>) {
        self.json.element();
        let prim = prim_of(&s);
        let at = self.track.slot();
        self.ops.push(Op {
            prim,
            offset: self.offset as u32,
            seg: self.seg as u16,
            leaf: at.leaf as u32,
            lit_start: self.lit_start as u32,
            lit_end: self.json.out.len() as u32,
            key: {
                let mut key = [0u8; KEY];
                if let Some(lit) = self.json.out.get(self.lit_start..) {
                    if lit.len() <= KEY {
                        key[..lit.len()].copy_from_slice(lit);
                    }
                }
                key
            },
        });
        self.lit_start = self.json.out.len();
        if prim == Primitive::String {
            // The next segment starts after this string, wherever its length puts that.
            self.seg += 1;
            self.offset = 0;
        } else {
            self.offset += prim_size(prim);
        }
    }
}

/// The smallest message of a fixed-shape type (fingerprint zero, every value zero, every
/// string empty), or `None` if it would be over `limit` bytes.
fn min_message(reg: &Registry, idx: usize, limit: usize) -> Option<Vec<u8>> {
    fn body(reg: &Registry, idx: usize, out: &mut Vec<u8>, limit: usize, depth: usize) -> bool {
        if depth > 64 {
            return false;
        }
        for m in &reg.types[idx].members {
            let mut n = 1usize;
            for d in &m.dims {
                match *d {
                    DimLayout::Fixed(k) => n = n.saturating_mul(k),
                    DimLayout::Member(_) => return false,
                }
            }
            for _ in 0..n {
                match m.elem {
                    Elem::Prim(Primitive::String) => out.extend_from_slice(&[0, 0, 0, 1, 0]),
                    Elem::Prim(p) => out.extend(std::iter::repeat_n(0u8, prim_size(p))),
                    Elem::Struct(j) => {
                        if !body(reg, j, out, limit, depth + 1) {
                            return false;
                        }
                    }
                }
                if out.len() > limit {
                    return false;
                }
            }
        }
        true
    }
    let mut out = vec![0u8; 8];
    body(reg, idx, &mut out, limit, 0).then_some(out)
}

fn fixed_plan(reg: &Registry, idx: usize, c: &Compiled) -> Option<FixedPlan> {
    let t = &reg.types[idx];
    // Offsets and literal positions are u32; a type this large is walked instead.
    if t.min_body_size > (u32::MAX / 2) as usize {
        return None;
    }
    let zero = min_message(reg, idx, 8 + t.min_body_size)?;
    let mut walker = Walker::new();
    walker.walk_as(reg, idx, &zero, &mut Validate).ok()?;
    let mut lits = Vec::new();
    let mut stack = Vec::new();
    let mut rec = Recorder {
        json: JsonWriter {
            out: &mut lits,
            stack: &mut stack,
        },
        track: LeafTrack::default(),
        nodes: &c.nodes,
        ops: Vec::new(),
        lit_start: 0,
        offset: 0,
        seg: 0,
    };
    walker.walk_as(reg, idx, &zero, &mut rec).ok()?;
    let body_len = rec.offset;
    let ops = std::mem::take(&mut rec.ops);
    let strings: Vec<usize> = ops
        .iter()
        .enumerate()
        .filter(|(_, op)| op.prim == Primitive::String)
        .map(|(i, _)| i)
        .collect();
    // The plan read the whole minimal message: its segments and strings add up to it.
    if strings.len() > MAX_STRINGS
        || 8 + body_len + strings.len() * 5 + segs_len(&ops) != zero.len()
    {
        return None;
    }
    let tail = (rec.lit_start as u32, rec.json.out.len() as u32);
    drop(rec);
    let max_text = lits.len() + (ops.len() + 1) * (super::text::ROOM + 1);
    Some(FixedPlan {
        body_len,
        strings,
        ops,
        lits,
        tail,
        max_text,
    })
}

/// Bytes of the fixed scalars before each string (each string op's offset in its segment).
fn segs_len(ops: &[Op]) -> usize {
    ops.iter()
        .filter(|op| op.prim == Primitive::String)
        .map(|op| op.offset as usize)
        .sum()
}

/// Reads op `op`'s scalar from a fixed plan's body (long enough: checked by the caller).
#[inline(always)]
pub(crate) fn read_op<'a>(body: &'a [u8], op: &Op) -> Scalar<'a> {
    let o = op.offset as usize;
    let b8 = |n: usize| -> [u8; 8] {
        let mut a = [0u8; 8];
        if let Some(s) = body.get(o..o + n) {
            a[..n].copy_from_slice(s);
        }
        a
    };
    match op.prim {
        Primitive::Int8 => Scalar::I8(body.get(o).copied().unwrap_or(0) as i8),
        Primitive::Byte => Scalar::Byte(body.get(o).copied().unwrap_or(0)),
        Primitive::Boolean => Scalar::Bool(body.get(o).copied().unwrap_or(0) != 0),
        Primitive::Int16 => {
            let a = b8(2);
            Scalar::I16(i16::from_be_bytes([a[0], a[1]]))
        }
        Primitive::Int32 => {
            let a = b8(4);
            Scalar::I32(i32::from_be_bytes([a[0], a[1], a[2], a[3]]))
        }
        Primitive::Float => {
            let a = b8(4);
            Scalar::F32(f32::from_be_bytes([a[0], a[1], a[2], a[3]]))
        }
        Primitive::Int64 => Scalar::I64(i64::from_be_bytes(b8(8))),
        Primitive::Double => Scalar::F64(f64::from_be_bytes(b8(8))),
        // Fixed-size plans hold no strings.
        Primitive::String => Scalar::Str(&[]),
    }
}

/// A message as JSON, written while walking (the reference form of the fixed plans too).
pub(crate) struct JsonWriter<'o> {
    pub(crate) out: &'o mut Vec<u8>,
    /// Open containers: (is an array, nothing written in it yet).
    pub(crate) stack: &'o mut Vec<(bool, bool)>,
}

impl JsonWriter<'_> {
    #[inline]
    fn element(&mut self) {
        if let Some((true, first)) = self.stack.last_mut() {
            if !*first {
                self.out.push(b',');
            }
            *first = false;
        }
    }
}

impl<'a> Visitor<'a> for JsonWriter<'_> {
    fn begin_struct(&mut self, _ty: &TypeInfo) {
        self.element();
        self.out.push(b'{');
        self.stack.push((false, true));
    }
    #[inline]
    fn member(&mut self, ty: &TypeInfo, index: usize) {
        if let Some((_, first)) = self.stack.last_mut() {
            if !*first {
                self.out.push(b',');
            }
            *first = false;
        }
        if let Some(m) = ty.members.get(index) {
            self.out.extend_from_slice(&m.json_key);
        }
    }
    fn end_struct(&mut self) {
        self.stack.pop();
        self.out.push(b'}');
    }
    fn begin_array(&mut self, _len: usize) {
        self.element();
        self.out.push(b'[');
        self.stack.push((true, true));
    }
    fn end_array(&mut self) {
        self.stack.pop();
        self.out.push(b']');
    }
    #[inline]
    fn scalar(&mut self, s: Scalar<'a>) {
        self.element();
        push_json_scalar(self.out, s);
    }
}

/// One scalar as JSON.
#[inline]
pub(crate) fn push_json_scalar(out: &mut Vec<u8>, s: Scalar<'_>) {
    use super::text::push_int;
    match s {
        Scalar::I8(v) => push_int(out, v),
        Scalar::I16(v) => push_int(out, v),
        Scalar::I32(v) => push_int(out, v),
        Scalar::I64(v) => push_int(out, v),
        Scalar::Byte(v) => push_int(out, v),
        Scalar::Bool(v) => out.extend_from_slice(if v { b"true" } else { b"false" }),
        Scalar::F32(v) => push_f64_json(out, f64::from(v)),
        Scalar::F64(v) => push_f64_json(out, v),
        Scalar::Str(b) => push_json_str(out, &String::from_utf8_lossy(b)),
    }
}

/// Decodes messages through the registry's compiled plans. Keep one per thread (it holds the
/// walker's scratch state) and reuse it for every message; creating one is cheap.
#[derive(Debug)]
pub struct Decoder<'r> {
    reg: &'r Registry,
    walker: Walker,
    track: LeafTrack,
    json_stack: Vec<(bool, bool)>,
}

impl<'r> Decoder<'r> {
    /// A decoder over `reg`'s compiled plans; reuse it across messages (it keeps its buffers).
    pub fn new(reg: &'r Registry) -> Self {
        Self {
            reg,
            walker: Walker::new(),
            track: LeafTrack::default(),
            json_stack: Vec::new(),
        }
    }

    /// The registry it decodes with.
    pub fn registry(&self) -> &'r Registry {
        self.reg
    }

    /// Visits every scalar of a whole message (fingerprint + body) as the type its fingerprint
    /// names; returns that type's registry index.
    pub fn visit<'a, V: ScalarVisitor<'a>>(
        &mut self,
        data: &'a [u8],
        v: &mut V,
    ) -> Result<usize, DecodeError> {
        let idx = self.reg.type_index_of(data)?;
        self.visit_as(idx, data, v)?;
        Ok(idx)
    }

    /// [`Decoder::visit`] as the type at `idx`, without checking the fingerprint (the caller
    /// found `idx` from it, e.g. once per channel).
    pub fn visit_as<'a, V: ScalarVisitor<'a>>(
        &mut self,
        idx: usize,
        data: &'a [u8],
        v: &mut V,
    ) -> Result<(), DecodeError> {
        let reg = self.reg;
        let Some(c) = reg.compiled.get(idx) else {
            return Err(DecodeError::UnknownType(format!("#{idx}")));
        };
        if let Some(plan) = &c.fixed {
            let done = plan.each(data, |i, op, s| {
                v.scalar(
                    Slot {
                        leaf: op.leaf as usize,
                        ordinal: i,
                    },
                    s,
                );
            });
            if done {
                return Ok(());
            }
        }
        self.track.reset();
        let mut t = Tracked {
            track: &mut self.track,
            nodes: &c.nodes,
            inner: v,
        };
        self.walker.walk_as(reg, idx, data, &mut t)
    }

    /// Appends a whole message's JSON object to `out`; returns its type's registry index. On
    /// an error `out` is left as it was.
    pub fn append_json(&mut self, data: &[u8], out: &mut Vec<u8>) -> Result<usize, DecodeError> {
        let idx = self.reg.type_index_of(data)?;
        self.append_json_as(idx, data, out)?;
        Ok(idx)
    }

    /// [`Decoder::append_json`] as the type at `idx`, without checking the fingerprint.
    pub fn append_json_as(
        &mut self,
        idx: usize,
        data: &[u8],
        out: &mut Vec<u8>,
    ) -> Result<(), DecodeError> {
        let reg = self.reg;
        let Some(c) = reg.compiled.get(idx) else {
            return Err(DecodeError::UnknownType(format!("#{idx}")));
        };
        if let Some(plan) = &c.fixed {
            let lit = |a: u32, b: u32| plan.lits.get(a as usize..b as usize).unwrap_or_default();
            if let Some(body) = plan.body(data) {
                push_fixed_json(plan, body, out);
                return Ok(());
            }
            let done = plan.each(data, |_, op, s| {
                use super::text::{ROOM, push_f64_json_reserved, push_int_reserved};
                let key = lit(op.lit_start, op.lit_end);
                // One reserve for the key and the number after it (a string may be longer).
                out.reserve(key.len() + ROOM);
                // SAFETY: `key.len() + ROOM` bytes of spare capacity: the key takes its own
                // length, leaving ROOM for the number (at most 24 bytes).
                unsafe {
                    super::text::push_short_reserved(out, key);
                    match s {
                        Scalar::F64(v) => push_f64_json_reserved(out, v),
                        Scalar::F32(v) => push_f64_json_reserved(out, f64::from(v)),
                        Scalar::I64(v) => push_int_reserved(out, v),
                        Scalar::I32(v) => push_int_reserved(out, v),
                        _ => push_json_scalar(out, s),
                    }
                }
            });
            if done {
                out.extend_from_slice(lit(plan.tail.0, plan.tail.1));
                return Ok(());
            }
        }
        let start = out.len();
        self.json_stack.clear();
        let mut w = JsonWriter {
            out,
            stack: &mut self.json_stack,
        };
        let r = self.walker.walk_as(reg, idx, data, &mut w);
        if r.is_err() {
            out.truncate(start);
        }
        r
    }

    /// Appends `,cell` for every column of a fixed-shape message (what `hsc-log export` writes
    /// after the time column); `None` when the type has variable arrays (its CSV needs a
    /// [`super::Shape`]). On an error `out` is left as it was.
    pub(crate) fn append_csv_cells_as(
        &mut self,
        idx: usize,
        data: &[u8],
        out: &mut Vec<u8>,
    ) -> Option<Result<(), DecodeError>> {
        let reg = self.reg;
        let c = reg.compiled.get(idx)?;
        if let Some(plan) = &c.fixed {
            if let Some(body) = plan.body(data) {
                push_fixed_csv_cells(plan, body, out);
                return Some(Ok(()));
            }
            let done = plan.each(data, |_, _, s| {
                out.push(b',');
                push_csv_scalar(out, s);
            });
            if done {
                return Some(Ok(()));
            }
        }
        c.layout.columns.as_ref()?;
        let start = out.len();
        let r = self.walker.walk_as(reg, idx, data, &mut CsvCells { out });
        if r.is_err() {
            out.truncate(start);
        }
        Some(r)
    }

    /// Appends `,cell` for every column of `shape` (grown over the messages of a file with
    /// [`super::Shape::merge`]): [`super::Shape::write_row`] of the message, without the value
    /// tree. On an error `out` is left as it was.
    pub(crate) fn append_shaped_csv_cells_as(
        &mut self,
        idx: usize,
        data: &[u8],
        shape: &Shape,
        out: &mut Vec<u8>,
    ) -> Result<(), DecodeError> {
        let start = out.len();
        // Borrows the shape, so it cannot live in the decoder; one small allocation.
        let mut stack = Vec::with_capacity(8);
        let r = self.walker.walk_as(
            self.reg,
            idx,
            data,
            &mut ShapeRow::new(shape, out, &mut stack),
        );
        if r.is_err() {
            out.truncate(start);
        }
        r
    }

    /// Walks with any [`Visitor`] (the value tree for variable-shape CSV rows and layouts).
    pub(crate) fn walk_as<'a, V: Visitor<'a>>(
        &mut self,
        idx: usize,
        data: &'a [u8],
        v: &mut V,
    ) -> Result<(), DecodeError> {
        self.walker.walk_as(self.reg, idx, data, v)
    }

    /// Whether a message of the type at `idx` is well formed, without visiting anything.
    pub fn validate_as(&mut self, idx: usize, data: &[u8]) -> Result<(), DecodeError> {
        if let Some(plan) = self.reg.compiled.get(idx).and_then(|c| c.fixed.as_ref()) {
            if plan.body(data).is_some() || plan.segments(data).is_some() {
                return Ok(());
            }
        }
        self.walker.walk_as(self.reg, idx, data, &mut Validate)
    }
}

/// A fixed-shape message as CSV cells: `,cell` per scalar.
struct CsvCells<'o> {
    out: &'o mut Vec<u8>,
}

impl<'a> Visitor<'a> for CsvCells<'_> {
    #[inline]
    fn scalar(&mut self, s: Scalar<'a>) {
        self.out.push(b',');
        push_csv_scalar(self.out, s);
    }
}

/// A fixed-size plan's op as its big-endian bytes (`body` long enough: [`FixedPlan::body`]).
#[inline(always)]
fn be<const N: usize>(body: &[u8], o: usize) -> [u8; N] {
    body.get(o..o + N)
        .and_then(|b| b.try_into().ok())
        .unwrap_or([0; N])
}

/// `,cell` for every op of a fixed-size plan (a type without strings), `body` long enough:
/// [`push_csv_scalar`] of each [`read_op`], dispatched once per cell instead of twice, after
/// one `reserve` for the whole row.
#[inline]
fn push_fixed_csv_cells(plan: &FixedPlan, body: &[u8], out: &mut Vec<u8>) {
    use super::text::{ROOM, push_f64_debug_reserved, push_int_reserved};
    // Each cell takes at most 1 + ROOM bytes (`,` and a number of at most 24 bytes, `true`,
    // `false`); `max_text` >= (ops + 1) * (ROOM + 1).
    out.reserve(plan.max_text);
    for op in &plan.ops {
        debug_assert!(out.capacity() - out.len() > ROOM);
        out.push(b',');
        let o = op.offset as usize;
        // SAFETY: before the k-th of n cells the spare capacity is at least
        // (n - k + 1) * (ROOM + 1) (reserved above, each earlier cell took at most ROOM + 1),
        // so at least ROOM after the comma.
        unsafe {
            match op.prim {
                Primitive::Double => push_f64_debug_reserved(out, f64::from_be_bytes(be(body, o))),
                Primitive::Int64 => push_int_reserved(out, i64::from_be_bytes(be(body, o))),
                Primitive::Int32 => push_int_reserved(out, i32::from_be_bytes(be(body, o))),
                Primitive::Float => {
                    push_f64_debug_reserved(out, f64::from(f32::from_be_bytes(be(body, o))))
                }
                Primitive::Int8 => push_int_reserved(out, i8::from_be_bytes(be(body, o))),
                Primitive::Int16 => push_int_reserved(out, i16::from_be_bytes(be(body, o))),
                Primitive::Byte => push_int_reserved(out, u8::from_be_bytes(be(body, o))),
                _ => push_csv_scalar(out, read_op(body, op)),
            }
        }
    }
}

/// A fixed-size message's JSON object ([`push_json_scalar`] of each [`read_op`] after its
/// literal, `body` long enough), dispatched once per value, written through a cursor into the
/// spare capacity after one `reserve`; keys of at most [`KEY`] bytes copied whole from
/// [`Op::key`].
#[inline]
fn push_fixed_json(plan: &FixedPlan, body: &[u8], out: &mut Vec<u8>) {
    use super::text::{ROOM, write_f64_json, write_int, write_short};
    out.reserve(plan.max_text);
    let start = out.len();
    // Bytes written so far. Invariant: before op k, `at <= lits_k + k * 24` (lits_k: the
    // literal bytes of ops 0..k; every value is at most 24 bytes), so any store of at most
    // ROOM bytes at `at` + the rest of op k's literal stays below
    // lits.len() + (ops + 1) * ROOM <= max_text, the spare capacity reserved.
    let mut at = 0usize;
    // SAFETY: `start <= capacity`: the start of the spare capacity.
    let base = unsafe { out.as_mut_ptr().add(start) };
    for op in &plan.ops {
        let n = (op.lit_end - op.lit_start) as usize;
        debug_assert!(at + n.max(KEY) + ROOM <= plan.max_text);
        if n <= KEY {
            // SAFETY: by the invariant KEY = ROOM bytes at `at` are spare capacity; the first
            // `n` of the padded key are the literal.
            unsafe { std::ptr::copy_nonoverlapping(op.key.as_ptr(), base.add(at), KEY) };
        } else {
            let lit = plan.lits.get(op.lit_start as usize..op.lit_end as usize);
            let lit = lit.unwrap_or_default();
            // SAFETY: the literal's `n` bytes at `at` are inside the reserve (invariant);
            // `lits` is not `out`.
            unsafe { std::ptr::copy_nonoverlapping(lit.as_ptr(), base.add(at), lit.len()) };
        }
        at += n;
        let o = op.offset as usize;
        // SAFETY: by the invariant ROOM bytes at `at` are spare capacity, all each writer
        // stores (write_int: INT_STORE <= ROOM, the others at most ROOM).
        let len = unsafe {
            let dst = base.add(at);
            match op.prim {
                Primitive::Double => write_f64_json(dst, f64::from_be_bytes(be(body, o))),
                Primitive::Int64 => write_int(dst, i64::from_be_bytes(be(body, o))),
                Primitive::Int32 => write_int(dst, i32::from_be_bytes(be(body, o))),
                Primitive::Float => write_f64_json(dst, f64::from(f32::from_be_bytes(be(body, o)))),
                Primitive::Int8 => write_int(dst, i8::from_be_bytes(be(body, o))),
                Primitive::Int16 => write_int(dst, i16::from_be_bytes(be(body, o))),
                Primitive::Byte => write_int(dst, u8::from_be_bytes(be(body, o))),
                Primitive::Boolean => {
                    let v = body.get(o).is_some_and(|&b| b != 0);
                    write_short(dst, if v { b"true" } else { b"false" })
                }
                // A fixed-size plan holds no strings ([`read_op`]'s empty string).
                Primitive::String => write_short(dst, b"\"\""),
            }
        };
        at += len;
    }
    let tail = plan.lits.get(plan.tail.0 as usize..plan.tail.1 as usize);
    let tail = tail.unwrap_or_default();
    debug_assert!(at + tail.len() <= plan.max_text);
    // SAFETY: the tail's bytes at `at` are inside the reserve (the invariant after the last
    // op); then `at + tail.len()` bytes after `start` are initialized.
    unsafe {
        std::ptr::copy_nonoverlapping(tail.as_ptr(), base.add(at), tail.len());
        out.set_len(start + at + tail.len());
    }
}

/// One scalar as a CSV cell (what [`super::Value::push_csv_cell`] writes).
#[inline]
pub(crate) fn push_csv_scalar(out: &mut Vec<u8>, s: Scalar<'_>) {
    use super::text::{push_csv_field, push_f64_debug, push_int};
    match s {
        Scalar::I8(v) => push_int(out, v),
        Scalar::I16(v) => push_int(out, v),
        Scalar::I32(v) => push_int(out, v),
        Scalar::I64(v) => push_int(out, v),
        Scalar::Byte(v) => push_int(out, v),
        Scalar::Bool(v) => out.extend_from_slice(if v { b"true" } else { b"false" }),
        Scalar::F32(v) => push_f64_debug(out, f64::from(v)),
        Scalar::F64(v) => push_f64_debug(out, v),
        Scalar::Str(b) => push_csv_field(out, String::from_utf8_lossy(b).as_bytes()),
    }
}
