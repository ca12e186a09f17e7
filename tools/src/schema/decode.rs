//! Bytes to [`Value`]: the [`ValueBuilder`] visitor on the one decode path ([`super::walk`]),
//! which follows a [`Registry`] layout exactly as the generated decoders do.
//!
//! Hostile input cannot make it panic or allocate much: array counts are checked against the
//! remaining input (`Reader::check_count`, as generated code does), struct nesting goes through
//! `Reader::nested`, and the number of values built is capped at a multiple of the input size so
//! zero-sized elements (empty arrays of empty arrays) cannot multiply into millions of nodes.

use std::sync::Arc;

use super::registry::{Registry, TypeInfo};
use super::value::{StructValue, Value};
use super::walk::{Scalar, Visitor, Walker, fingerprint_of};

/// Why a message could not be decoded.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum DecodeError {
    /// The message is shorter than the 8-byte fingerprint.
    #[error("message of {len} bytes is shorter than a fingerprint")]
    NoFingerprint {
        /// The message's length in bytes.
        len: usize,
    },
    /// No type in the registry has the message's fingerprint.
    #[error("unknown fingerprint {fingerprint:#018x}")]
    UnknownFingerprint {
        /// The message's first 8 bytes, big-endian.
        fingerprint: u64,
    },
    /// No type of that name in the registry.
    #[error("unknown type '{0}'")]
    UnknownType(String),
    /// The body does not decode as the type.
    #[error("{type_name}: {source}")]
    Body {
        /// The type it was decoded as.
        type_name: Arc<str>,
        /// What went wrong.
        #[source]
        source: lcm::DecodeError,
    },
    /// More values than the message's size allows (a hostile or corrupt length).
    #[error("{type_name}: more than {limit} values in a message of {len} bytes")]
    TooManyValues {
        /// The type it was decoded as.
        type_name: Arc<str>,
        /// The most values allowed for the message.
        limit: usize,
        /// The message's length in bytes.
        len: usize,
    },
}

impl Registry {
    /// Decodes a whole message (fingerprint + body) as whatever type its fingerprint names.
    /// Trailing bytes are ignored, as the official decoders ignore them.
    pub fn decode(&self, data: &[u8]) -> Result<(&str, Value), DecodeError> {
        let mut b = ValueBuilder::default();
        let idx = Walker::new().walk(self, data, &mut b)?;
        Ok((&self.types[idx].name, b.finish()))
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
        let mut b = ValueBuilder::default();
        Walker::new().walk_as(self, idx, data, &mut b)?;
        Ok(b.finish())
    }
}

#[derive(Debug)]
enum Frame {
    Struct(StructValue, Option<Arc<str>>),
    Array(Vec<Value>),
}

/// The [`Visitor`] that builds the [`Value`] tree.
#[derive(Debug, Default)]
pub struct ValueBuilder {
    stack: Vec<Frame>,
    done: Option<Value>,
}

impl ValueBuilder {
    fn attach(&mut self, v: Value) {
        match self.stack.last_mut() {
            Some(Frame::Struct(s, name)) => {
                let name = name.take().unwrap_or_else(|| Arc::from(""));
                s.fields.push((name, v));
            }
            Some(Frame::Array(items)) => items.push(v),
            None => self.done = Some(v),
        }
    }

    /// The value built by a complete walk (an empty struct after a failed one).
    pub fn finish(self) -> Value {
        self.done.unwrap_or(Value::Array(Vec::new()))
    }
}

impl<'a> Visitor<'a> for ValueBuilder {
    fn begin_struct(&mut self, ty: &TypeInfo) {
        self.stack.push(Frame::Struct(
            StructValue {
                type_name: ty.name.clone(),
                fields: Vec::with_capacity(ty.members.len()),
            },
            None,
        ));
    }
    fn member(&mut self, ty: &TypeInfo, index: usize) {
        if let (Some(Frame::Struct(_, name)), Some(m)) =
            (self.stack.last_mut(), ty.members.get(index))
        {
            *name = Some(m.name.clone());
        }
    }
    fn end_struct(&mut self) {
        if let Some(Frame::Struct(s, _)) = self.stack.pop() {
            self.attach(Value::Struct(Box::new(s)));
        }
    }
    fn begin_array(&mut self, len: usize) {
        self.stack.push(Frame::Array(Vec::with_capacity(len)));
    }
    fn end_array(&mut self) {
        if let Some(Frame::Array(items)) = self.stack.pop() {
            self.attach(Value::Array(items));
        }
    }
    fn scalar(&mut self, s: Scalar<'a>) {
        self.attach(Value::from(s));
    }
}
