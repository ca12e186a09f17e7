//! The decoded form of a message: a tree that keeps the schema's member order and primitive
//! kinds, so a viewer can print `int8_t` differently from `double` and CSV keeps integers exact.

use std::fmt::Write as _;
use std::sync::Arc;

use super::walk::Scalar;

/// One decoded value.
#[derive(Debug, Clone, PartialEq)]
pub enum Value {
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
    /// `string` (invalid UTF-8 replaced by U+FFFD).
    Str(String),
    /// One dimension of an array; a `m[2][3]` member is an array of arrays, row-major.
    Array(Vec<Value>),
    /// A nested struct.
    Struct(Box<StructValue>),
}

/// A decoded struct: its full type name and its members in schema order.
#[derive(Debug, Clone, PartialEq)]
pub struct StructValue {
    /// `package.name`.
    pub type_name: Arc<str>,
    /// Member names and values, in schema order.
    pub fields: Vec<(Arc<str>, Value)>,
}

impl StructValue {
    /// The member called `name`, if the type has one.
    pub fn get(&self, name: &str) -> Option<&Value> {
        self.fields
            .iter()
            .find(|(n, _)| &**n == name)
            .map(|(_, v)| v)
    }
}

impl From<Scalar<'_>> for Value {
    /// The owned value of a wire scalar; a string's invalid UTF-8 becomes U+FFFD, as the
    /// official Python decoder does.
    #[inline]
    fn from(s: Scalar<'_>) -> Value {
        match s {
            Scalar::I8(v) => Value::I8(v),
            Scalar::I16(v) => Value::I16(v),
            Scalar::I32(v) => Value::I32(v),
            Scalar::I64(v) => Value::I64(v),
            Scalar::Byte(v) => Value::Byte(v),
            Scalar::Bool(v) => Value::Bool(v),
            Scalar::F32(v) => Value::F32(v),
            Scalar::F64(v) => Value::F64(v),
            Scalar::Str(b) => Value::Str(String::from_utf8_lossy(b).into_owned()),
        }
    }
}

impl Value {
    /// Integer primitives (and `byte`) widened to i64; `None` for anything else.
    pub fn as_i64(&self) -> Option<i64> {
        match *self {
            Value::I8(v) => Some(i64::from(v)),
            Value::I16(v) => Some(i64::from(v)),
            Value::I32(v) => Some(i64::from(v)),
            Value::I64(v) => Some(v),
            Value::Byte(v) => Some(i64::from(v)),
            _ => None,
        }
    }

    /// Any numeric primitive as f64 (booleans as 0/1); `None` for strings and composites.
    pub fn as_f64(&self) -> Option<f64> {
        match *self {
            Value::F32(v) => Some(f64::from(v)),
            Value::F64(v) => Some(v),
            Value::Bool(v) => Some(f64::from(u8::from(v))),
            // Lossy above 2^53, which is what plotting wants.
            _ => self.as_i64().map(|v| v as f64),
        }
    }

    /// A struct's members, `None` for anything else.
    pub fn as_struct(&self) -> Option<&StructValue> {
        match self {
            Value::Struct(s) => Some(s),
            _ => None,
        }
    }

    /// A primitive (a CSV cell); arrays and structs are not.
    pub fn is_scalar(&self) -> bool {
        !matches!(self, Value::Array(_) | Value::Struct(_))
    }

    /// Appends a primitive's text form: integers exact, floats in the shortest form that reads
    /// back to the same bits (f32 widened to f64 first, as Python shows it), `NaN`, `inf`,
    /// `-inf`, booleans `true`/`false`, strings as they are. Composites append nothing.
    pub fn write_scalar(&self, out: &mut String) {
        // `write!` into a String cannot fail.
        let _ = match self {
            Value::I8(v) => write!(out, "{v}"),
            Value::I16(v) => write!(out, "{v}"),
            Value::I32(v) => write!(out, "{v}"),
            Value::I64(v) => write!(out, "{v}"),
            Value::Byte(v) => write!(out, "{v}"),
            Value::Bool(v) => write!(out, "{v}"),
            Value::F32(v) => write_float(out, f64::from(*v)),
            Value::F64(v) => write_float(out, *v),
            Value::Str(s) => {
                out.push_str(s);
                Ok(())
            }
            Value::Array(_) | Value::Struct(_) => Ok(()),
        };
    }
}

impl Value {
    /// [`Value::write_scalar`] as one CSV cell (quoted as the `csv` crate quotes), appended to
    /// a byte buffer.
    pub fn push_csv_cell(&self, out: &mut Vec<u8>) {
        use super::text::{push_csv_field, push_f64_debug, push_int};
        match self {
            Value::I8(v) => push_int(out, *v),
            Value::I16(v) => push_int(out, *v),
            Value::I32(v) => push_int(out, *v),
            Value::I64(v) => push_int(out, *v),
            Value::Byte(v) => push_int(out, *v),
            Value::Bool(v) => out.extend_from_slice(if *v { b"true" } else { b"false" }),
            Value::F32(v) => push_f64_debug(out, f64::from(*v)),
            Value::F64(v) => push_f64_debug(out, *v),
            Value::Str(s) => push_csv_field(out, s.as_bytes()),
            Value::Array(_) | Value::Struct(_) => {}
        }
    }
}

fn write_float(out: &mut String, v: f64) -> std::fmt::Result {
    if v.is_nan() {
        out.push_str("NaN");
        Ok(())
    } else if v.is_infinite() {
        out.push_str(if v > 0.0 { "inf" } else { "-inf" });
        Ok(())
    } else {
        // Debug is the shortest round-trip form, with an exponent for very large or small
        // magnitudes (Display would print 1e300 as 301 digits).
        write!(out, "{v:?}")
    }
}
