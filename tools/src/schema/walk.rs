//! The one decode path: a message's bytes walked in schema order, each member, array and
//! primitive handed to a [`Visitor`]. Every reader of logs goes through it: the [`Value`] tree
//! ([`Registry::decode`], hsc-spy, plots) is one visitor, the CSV and JSON-lines writers of
//! `hsc-log export` are others that format straight into their output buffers, and the layout
//! scan is a visitor that only validates.
//!
//! The walk follows the generated decoders exactly: fingerprint, then members in order, arrays
//! row-major, nested structs as bare bodies; array counts checked against the remaining input
//! (`Reader::check_count`), nesting bounded by `Reader::nested`, and the number of values capped
//! at a multiple of the input size (zero-sized elements cannot multiply into millions of
//! visits). Whatever the visitor, the same bytes give the same [`DecodeError`].
//!
//! [`Value`]: super::Value

use lcm::Reader;
use lcm_gen::ir::Primitive;

use super::decode::DecodeError;
use super::registry::{DimLayout, Elem, Registry, TypeInfo};

/// Values allowed per input byte (every real value but an empty array or empty struct takes at
/// least one byte), plus a constant for small messages full of empty arrays.
const VALUES_PER_BYTE: usize = 2;
const VALUES_BASE: usize = 4096;

/// One primitive as it came off the wire. Strings are the raw bytes without the NUL (not yet
/// checked for UTF-8; [`Scalar::Str`] users replace invalid sequences with U+FFFD, as the
/// official Python decoder does).
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Scalar<'a> {
    /// `int8_t`.
    I8(i8),
    /// `int16_t`.
    I16(i16),
    /// `int32_t`.
    I32(i32),
    /// `int64_t`.
    I64(i64),
    /// `byte`.
    Byte(u8),
    /// `boolean`.
    Bool(bool),
    /// `float`.
    F32(f32),
    /// `double`.
    F64(f64),
    /// `string`: its bytes without the NUL.
    Str(&'a [u8]),
}

impl Scalar<'_> {
    /// Integer primitives (and `byte`) widened to i64, as array dimensions read them.
    pub fn as_i64(&self) -> Option<i64> {
        match *self {
            Scalar::I8(v) => Some(i64::from(v)),
            Scalar::I16(v) => Some(i64::from(v)),
            Scalar::I32(v) => Some(i64::from(v)),
            Scalar::I64(v) => Some(v),
            Scalar::Byte(v) => Some(i64::from(v)),
            _ => None,
        }
    }
}

/// Receives a message as it is walked. Calls nest properly: `begin_struct`, then for each member
/// `member` followed by its value (a scalar, or `begin_array` .. `end_array` around the
/// elements, or a nested struct), then `end_struct`. After an error the calls simply stop.
pub trait Visitor<'a> {
    /// A struct (the message, or a member) begins.
    fn begin_struct(&mut self, _ty: &TypeInfo) {}
    /// Member `index` of the innermost struct (named `ty.member_name(index)`) comes next.
    fn member(&mut self, _ty: &TypeInfo, _index: usize) {}
    /// The innermost struct ends.
    fn end_struct(&mut self) {}
    /// An array of `len` elements begins.
    fn begin_array(&mut self, _len: usize) {}
    /// The innermost array ends.
    fn end_array(&mut self) {}
    /// One primitive value.
    fn scalar(&mut self, s: Scalar<'a>);
}

/// A visitor that only lets the walk validate the message.
#[derive(Debug, Clone, Copy)]
pub struct Validate;

impl Visitor<'_> for Validate {
    #[inline]
    fn scalar(&mut self, _: Scalar<'_>) {}
}

pub(crate) enum Fail {
    Wire(lcm::DecodeError),
    Budget,
}

impl From<lcm::DecodeError> for Fail {
    fn from(e: lcm::DecodeError) -> Self {
        Fail::Wire(e)
    }
}

/// Reusable walking state (the dimension slots of the structs being walked); keep one per
/// thread and walk any number of messages with it.
#[derive(Debug, Default)]
pub struct Walker {
    slots: Vec<i64>,
}

struct Ctx<'r> {
    reg: &'r Registry,
    budget: usize,
    slots: &'r mut Vec<i64>,
}

impl Ctx<'_> {
    #[inline]
    fn spend(&mut self, n: usize) -> Result<(), Fail> {
        self.budget = self.budget.checked_sub(n).ok_or(Fail::Budget)?;
        Ok(())
    }
}

impl Registry {
    /// The registry index of the type a whole message (fingerprint + body) declares.
    pub fn type_index_of(&self, data: &[u8]) -> Result<usize, DecodeError> {
        let fingerprint = fingerprint_of(data)?;
        self.index_of_fingerprint(fingerprint)
            .ok_or(DecodeError::UnknownFingerprint { fingerprint })
    }

    /// The type at a registry index (from [`Registry::type_index_of`]).
    pub fn type_at(&self, index: usize) -> Option<&TypeInfo> {
        self.types.get(index)
    }
}

impl Walker {
    /// A walker with empty buffers (it keeps them across messages).
    pub fn new() -> Self {
        Self::default()
    }

    /// Walks a whole message (fingerprint + body) as whatever type its fingerprint names;
    /// returns the type's registry index. Trailing bytes are ignored, as the official decoders
    /// ignore them.
    pub fn walk<'a, V: Visitor<'a>>(
        &mut self,
        reg: &Registry,
        data: &'a [u8],
        v: &mut V,
    ) -> Result<usize, DecodeError> {
        let idx = reg.type_index_of(data)?;
        self.walk_as(reg, idx, data, v)?;
        Ok(idx)
    }

    /// Walks a whole message as the type at `idx`, without checking the fingerprint (the
    /// caller found `idx` from it).
    pub fn walk_as<'a, V: Visitor<'a>>(
        &mut self,
        reg: &Registry,
        idx: usize,
        data: &'a [u8],
        v: &mut V,
    ) -> Result<(), DecodeError> {
        let len = data.len();
        let body = data.get(8..).unwrap_or_default();
        let limit = len
            .saturating_mul(VALUES_PER_BYTE)
            .saturating_add(VALUES_BASE);
        self.slots.clear();
        let mut ctx = Ctx {
            reg,
            budget: limit,
            slots: &mut self.slots,
        };
        let mut r = Reader::new(body);
        walk_struct(&mut ctx, idx, &mut r, v).map_err(|f| {
            let type_name = reg.types[idx].name.clone();
            match f {
                Fail::Wire(source) => DecodeError::Body { type_name, source },
                Fail::Budget => DecodeError::TooManyValues {
                    type_name,
                    limit,
                    len,
                },
            }
        })
    }
}

pub(crate) fn fingerprint_of(data: &[u8]) -> Result<u64, DecodeError> {
    let head: [u8; 8] = data
        .get(..8)
        .and_then(|h| h.try_into().ok())
        .ok_or(DecodeError::NoFingerprint { len: data.len() })?;
    Ok(u64::from_be_bytes(head))
}

fn walk_struct<'a, V: Visitor<'a>>(
    ctx: &mut Ctx<'_>,
    idx: usize,
    r: &mut Reader<'a>,
    v: &mut V,
) -> Result<(), Fail> {
    ctx.spend(1)?;
    let reg = ctx.reg;
    let t = &reg.types[idx];
    let base = ctx.slots.len();
    ctx.slots.extend(std::iter::repeat_n(-1, t.dim_slots));
    v.begin_struct(t);
    let mut failed = None;
    // `nested` bounds the recursion depth; it only takes a closure returning lcm's error, so a
    // budget failure is carried out beside it.
    let out = r.nested(|r| {
        for (i, m) in t.members.iter().enumerate() {
            v.member(t, i);
            let res = if m.dims.is_empty() {
                match m.elem {
                    Elem::Prim(p) => match read_scalar(p, r) {
                        Ok(s) => {
                            if let Some(slot) = m.slot {
                                if let (Some(n), Some(cell)) =
                                    (s.as_i64(), ctx.slots.get_mut(base + slot))
                                {
                                    *cell = n;
                                }
                            }
                            v.scalar(s);
                            Ok(())
                        }
                        Err(e) => Err(Fail::Wire(e)),
                    },
                    Elem::Struct(j) => walk_struct(ctx, j, r, v),
                }
            } else {
                let mut counts = [0i64; 8];
                let mut heap;
                let counts: &mut [i64] = if m.dims.len() <= counts.len() {
                    &mut counts[..m.dims.len()]
                } else {
                    heap = vec![0i64; m.dims.len()];
                    &mut heap
                };
                for (c, d) in counts.iter_mut().zip(&m.dims) {
                    *c = match *d {
                        DimLayout::Fixed(n) => n as i64,
                        DimLayout::Member(j) => t
                            .members
                            .get(j)
                            .and_then(|o| o.slot)
                            .and_then(|s| ctx.slots.get(base + s))
                            .copied()
                            .unwrap_or(-1),
                    };
                }
                walk_member(ctx, m.elem, counts, r, v)
            };
            match res {
                Ok(()) => {}
                Err(Fail::Wire(e)) => return Err(e),
                Err(Fail::Budget) => {
                    failed = Some(Fail::Budget);
                    return Ok(());
                }
            }
        }
        Ok(())
    });
    ctx.slots.truncate(base);
    if let Some(f) = failed {
        return Err(f);
    }
    out?;
    v.end_struct();
    Ok(())
}

/// Smallest encoding of one element of `elem`.
fn elem_min_size(reg: &Registry, elem: Elem) -> usize {
    match elem {
        Elem::Prim(p) => p.min_size(),
        Elem::Struct(j) => reg.types[j].min_body_size,
    }
}

fn walk_member<'a, V: Visitor<'a>>(
    ctx: &mut Ctx<'_>,
    elem: Elem,
    counts: &[i64],
    r: &mut Reader<'a>,
    v: &mut V,
) -> Result<(), Fail> {
    let Some((&n, inner)) = counts.split_first() else {
        return match elem {
            Elem::Prim(p) => {
                v.scalar(read_scalar(p, r)?);
                Ok(())
            }
            Elem::Struct(j) => walk_struct(ctx, j, r, v),
        };
    };
    // The least one element of this dimension takes: the inner fixed counts times the element
    // size (a variable inner count may be 0, so it contributes 0).
    let mut min = elem_min_size(ctx.reg, elem);
    for &c in inner {
        min = min.saturating_mul(usize::try_from(c).unwrap_or(0));
    }
    let n = r.check_count(n, min)?;
    ctx.spend(n)?;
    v.begin_array(n);
    if inner.is_empty() {
        if let Elem::Prim(p) = elem {
            for _ in 0..n {
                v.scalar(read_scalar(p, r)?);
            }
            v.end_array();
            return Ok(());
        }
    }
    for _ in 0..n {
        walk_member(ctx, elem, inner, r, v)?;
    }
    v.end_array();
    Ok(())
}

#[inline]
fn read_scalar<'a>(p: Primitive, r: &mut Reader<'a>) -> Result<Scalar<'a>, lcm::DecodeError> {
    Ok(match p {
        Primitive::Int8 => Scalar::I8(r.get_i8()?),
        Primitive::Int16 => Scalar::I16(r.get_i16()?),
        Primitive::Int32 => Scalar::I32(r.get_i32()?),
        Primitive::Int64 => Scalar::I64(r.get_i64()?),
        Primitive::Byte => Scalar::Byte(r.get_u8()?),
        Primitive::Boolean => Scalar::Bool(r.get_bool()?),
        Primitive::Float => Scalar::F32(r.get_f32()?),
        Primitive::Double => Scalar::F64(r.get_f64()?),
        Primitive::String => Scalar::Str(get_str(r)?),
    })
}

/// `Reader::get_string` without the copy: the same checks and errors, the bytes borrowed.
fn get_str<'a>(r: &mut Reader<'a>) -> Result<&'a [u8], lcm::DecodeError> {
    let offset = r.position();
    let len = r.get_i32()?;
    if len < 1 {
        return Err(lcm::DecodeError::InvalidLength {
            offset,
            value: i64::from(len),
        });
    }
    let bytes = r.get_bytes(len as usize)?;
    let (text, nul) = bytes.split_at(bytes.len() - 1);
    if nul != [0] {
        return Err(lcm::DecodeError::MissingNul { offset });
    }
    Ok(text)
}
