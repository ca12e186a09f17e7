//! Bytes to [`Value`], following a [`Registry`] layout exactly as the generated decoders do:
//! fingerprint, then members in order, arrays row-major, nested structs as bare bodies.
//!
//! Hostile input cannot make it panic or allocate much: array counts are checked against the
//! remaining input (`Reader::check_count`, as generated code does), struct nesting goes through
//! `Reader::nested`, and the number of values built is capped at a multiple of the input size so
//! zero-sized elements (empty arrays of empty arrays) cannot multiply into millions of nodes.

use std::sync::Arc;

use lcm::Reader;
use lcm_gen::ir::Primitive;

use super::registry::{DimLayout, Elem, Registry};
use super::value::{StructValue, Value};

/// Why a message could not be decoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    #[error("message of {len} bytes is shorter than a fingerprint")]
    NoFingerprint { len: usize },
    #[error("unknown fingerprint {fingerprint:#018x}")]
    UnknownFingerprint { fingerprint: u64 },
    #[error("unknown type '{0}'")]
    UnknownType(String),
    #[error("{type_name}: {source}")]
    Body {
        type_name: Arc<str>,
        #[source]
        source: lcm::DecodeError,
    },
    #[error("{type_name}: more than {limit} values in a message of {len} bytes")]
    TooManyValues {
        type_name: Arc<str>,
        limit: usize,
        len: usize,
    },
}

/// Values allowed per input byte (every real value but an empty array or empty struct takes at
/// least one byte), plus a constant for small messages full of empty arrays.
const VALUES_PER_BYTE: usize = 2;
const VALUES_BASE: usize = 4096;

enum Fail {
    Wire(lcm::DecodeError),
    Budget,
}

impl From<lcm::DecodeError> for Fail {
    fn from(e: lcm::DecodeError) -> Self {
        Fail::Wire(e)
    }
}

struct Ctx<'r> {
    reg: &'r Registry,
    budget: usize,
}

impl Ctx<'_> {
    fn spend(&mut self, n: usize) -> Result<(), Fail> {
        self.budget = self.budget.checked_sub(n).ok_or(Fail::Budget)?;
        Ok(())
    }
}

impl Registry {
    /// Decodes a whole message (fingerprint + body) as whatever type its fingerprint names.
    /// Trailing bytes are ignored, as the official decoders ignore them.
    pub fn decode(&self, data: &[u8]) -> Result<(&str, Value), DecodeError> {
        let fingerprint = fingerprint_of(data)?;
        let idx = self
            .index_of_fingerprint(fingerprint)
            .ok_or(DecodeError::UnknownFingerprint { fingerprint })?;
        let v = self.decode_index(idx, &data[8..], data.len())?;
        Ok((&self.types[idx].name, v))
    }

    /// Decodes a whole message as `type_name`, checking its fingerprint.
    pub fn decode_as(&self, type_name: &str, data: &[u8]) -> Result<Value, DecodeError> {
        let idx = self
            .index_of_name(type_name)
            .ok_or_else(|| DecodeError::UnknownType(type_name.to_owned()))?;
        let found = fingerprint_of(data)?;
        let t = &self.types[idx];
        if found != t.fingerprint {
            return Err(DecodeError::Body {
                type_name: t.name.clone(),
                source: lcm::DecodeError::FingerprintMismatch {
                    expected: t.fingerprint,
                    found,
                },
            });
        }
        self.decode_index(idx, &data[8..], data.len())
    }

    fn decode_index(&self, idx: usize, body: &[u8], len: usize) -> Result<Value, DecodeError> {
        let limit = len
            .saturating_mul(VALUES_PER_BYTE)
            .saturating_add(VALUES_BASE);
        let mut ctx = Ctx {
            reg: self,
            budget: limit,
        };
        let mut r = Reader::new(body);
        let type_name = self.types[idx].name.clone();
        decode_struct(&mut ctx, idx, &mut r).map_err(|f| match f {
            Fail::Wire(source) => DecodeError::Body { type_name, source },
            Fail::Budget => DecodeError::TooManyValues {
                type_name,
                limit,
                len,
            },
        })
    }
}

fn fingerprint_of(data: &[u8]) -> Result<u64, DecodeError> {
    let head: [u8; 8] = data
        .get(..8)
        .and_then(|h| h.try_into().ok())
        .ok_or(DecodeError::NoFingerprint { len: data.len() })?;
    Ok(u64::from_be_bytes(head))
}

fn decode_struct(ctx: &mut Ctx<'_>, idx: usize, r: &mut Reader<'_>) -> Result<Value, Fail> {
    ctx.spend(1)?;
    let reg = ctx.reg;
    let t = &reg.types[idx];
    let mut fields: Vec<(Arc<str>, Value)> = Vec::with_capacity(t.members.len());
    let mut nested_err = None;
    // `nested` bounds the recursion depth; it only takes a closure returning lcm's error, so a
    // budget failure is carried out beside it.
    let out = r.nested(|r| {
        for m in &t.members {
            let mut counts = Vec::with_capacity(m.dims.len());
            for d in &m.dims {
                let n = match *d {
                    DimLayout::Fixed(n) => n as i64,
                    DimLayout::Member(j) => {
                        fields.get(j).and_then(|(_, v)| v.as_i64()).unwrap_or(-1)
                    }
                };
                counts.push(n);
            }
            match decode_member(ctx, m.elem, &counts, r) {
                Ok(v) => fields.push((m.name.clone(), v)),
                Err(Fail::Wire(e)) => return Err(e),
                Err(Fail::Budget) => {
                    nested_err = Some(Fail::Budget);
                    return Ok(());
                }
            }
        }
        Ok(())
    });
    if let Some(f) = nested_err {
        return Err(f);
    }
    out?;
    Ok(Value::Struct(Box::new(StructValue {
        type_name: t.name.clone(),
        fields,
    })))
}

/// Smallest encoding of one element of `elem`.
fn elem_min_size(ctx: &Ctx<'_>, elem: Elem) -> usize {
    match elem {
        Elem::Prim(p) => p.min_size(),
        Elem::Struct(j) => ctx.reg.types[j].min_body_size,
    }
}

fn decode_member(
    ctx: &mut Ctx<'_>,
    elem: Elem,
    counts: &[i64],
    r: &mut Reader<'_>,
) -> Result<Value, Fail> {
    let Some((&n, inner)) = counts.split_first() else {
        return decode_elem(ctx, elem, r);
    };
    // The least one element of this dimension takes: the inner fixed counts times the element
    // size (a variable inner count may be 0, so it contributes 0).
    let mut min = elem_min_size(ctx, elem);
    for &c in inner {
        min = min.saturating_mul(usize::try_from(c).unwrap_or(0));
    }
    let n = r.check_count(n, min)?;
    ctx.spend(n)?;
    let mut items = Vec::with_capacity(n);
    for _ in 0..n {
        items.push(decode_member(ctx, elem, inner, r)?);
    }
    Ok(Value::Array(items))
}

fn decode_elem(ctx: &mut Ctx<'_>, elem: Elem, r: &mut Reader<'_>) -> Result<Value, Fail> {
    Ok(match elem {
        Elem::Struct(j) => return decode_struct(ctx, j, r),
        Elem::Prim(p) => match p {
            Primitive::Int8 => Value::I8(r.get_i8()?),
            Primitive::Int16 => Value::I16(r.get_i16()?),
            Primitive::Int32 => Value::I32(r.get_i32()?),
            Primitive::Int64 => Value::I64(r.get_i64()?),
            Primitive::Byte => Value::Byte(r.get_u8()?),
            Primitive::Boolean => Value::Bool(r.get_bool()?),
            Primitive::Float => Value::F32(r.get_f32()?),
            Primitive::Double => Value::F64(r.get_f64()?),
            Primitive::String => Value::Str(r.get_string()?),
        },
    })
}
