//! Serialises any `serde::Serialize` value into a `serde_json::Value` in which every float is a
//! tagged bit pattern (`"f32:7fc00001"`, `"f64:c0cbe5a492492492"`) instead of a JSON number.
//!
//! Why: JSON has no NaN or infinity and `serde_json` turns them into `null`, and decimal text
//! can hide a payload or sign-of-zero difference. The conformance peers compare values exactly,
//! so floats cross the process boundary as the bits the wire carries. Everything else maps as
//! `serde_json` would map it (structs to objects, arrays and `Vec`s to arrays, integers to
//! numbers), which is what `tests/peers/codec_peer.py` expects.

use serde::Serialize;
use serde::ser::{self, Impossible};
use serde_json::{Map, Value};
use std::fmt;

/// Why a value could not be turned into tagged JSON (only unsupported serde shapes).
#[derive(Debug)]
pub struct Error(String);

impl fmt::Display for Error {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for Error {}

impl ser::Error for Error {
    fn custom<T: fmt::Display>(msg: T) -> Self {
        Error(msg.to_string())
    }
}

/// Tagged text of an `f32` bit pattern.
pub fn f32_tag(v: f32) -> String {
    format!("f32:{:08x}", v.to_bits())
}

/// Tagged text of an `f64` bit pattern.
pub fn f64_tag(v: f64) -> String {
    format!("f64:{:016x}", v.to_bits())
}

/// The tagged-JSON form of `value`.
pub fn to_tagged<T: Serialize + ?Sized>(value: &T) -> Result<Value, Error> {
    value.serialize(TaggedSerializer)
}

/// Decodes `bytes` as `M` and returns its tagged JSON and its re-encoding (the generated
/// [`crate::decode_tagged`] dispatches here by LCM type name).
pub fn decode_as<M: lcm::Message + Serialize>(bytes: &[u8]) -> Result<(Value, Vec<u8>), String> {
    let v = M::decode(bytes).map_err(|e| format!("decode: {e}"))?;
    let tagged = to_tagged(&v).map_err(|e| format!("tagged JSON: {e}"))?;
    let again = v.encode().map_err(|e| format!("re-encode: {e}"))?;
    Ok((tagged, again))
}

#[derive(Debug, Clone, Copy)]
struct TaggedSerializer;

fn unsupported(what: &str) -> Error {
    Error(format!("tagged JSON does not support {what}"))
}

impl ser::Serializer for TaggedSerializer {
    type Ok = Value;
    type Error = Error;
    type SerializeSeq = SeqBuilder;
    type SerializeTuple = SeqBuilder;
    type SerializeTupleStruct = SeqBuilder;
    type SerializeTupleVariant = Impossible<Value, Error>;
    type SerializeMap = Impossible<Value, Error>;
    type SerializeStruct = StructBuilder;
    type SerializeStructVariant = Impossible<Value, Error>;

    fn serialize_bool(self, v: bool) -> Result<Value, Error> {
        Ok(Value::Bool(v))
    }
    fn serialize_i8(self, v: i8) -> Result<Value, Error> {
        Ok(Value::from(v))
    }
    fn serialize_i16(self, v: i16) -> Result<Value, Error> {
        Ok(Value::from(v))
    }
    fn serialize_i32(self, v: i32) -> Result<Value, Error> {
        Ok(Value::from(v))
    }
    fn serialize_i64(self, v: i64) -> Result<Value, Error> {
        Ok(Value::from(v))
    }
    fn serialize_u8(self, v: u8) -> Result<Value, Error> {
        Ok(Value::from(v))
    }
    fn serialize_u16(self, v: u16) -> Result<Value, Error> {
        Ok(Value::from(v))
    }
    fn serialize_u32(self, v: u32) -> Result<Value, Error> {
        Ok(Value::from(v))
    }
    fn serialize_u64(self, v: u64) -> Result<Value, Error> {
        Ok(Value::from(v))
    }
    fn serialize_f32(self, v: f32) -> Result<Value, Error> {
        Ok(Value::String(f32_tag(v)))
    }
    fn serialize_f64(self, v: f64) -> Result<Value, Error> {
        Ok(Value::String(f64_tag(v)))
    }
    fn serialize_char(self, v: char) -> Result<Value, Error> {
        Ok(Value::String(v.to_string()))
    }
    fn serialize_str(self, v: &str) -> Result<Value, Error> {
        Ok(Value::String(v.to_owned()))
    }
    fn serialize_bytes(self, v: &[u8]) -> Result<Value, Error> {
        Ok(Value::Array(v.iter().map(|b| Value::from(*b)).collect()))
    }
    fn serialize_none(self) -> Result<Value, Error> {
        Ok(Value::Null)
    }
    fn serialize_some<T: Serialize + ?Sized>(self, value: &T) -> Result<Value, Error> {
        value.serialize(self)
    }
    fn serialize_unit(self) -> Result<Value, Error> {
        Ok(Value::Null)
    }
    fn serialize_unit_struct(self, _name: &'static str) -> Result<Value, Error> {
        Ok(Value::Null)
    }
    fn serialize_unit_variant(
        self,
        _name: &'static str,
        _index: u32,
        variant: &'static str,
    ) -> Result<Value, Error> {
        Ok(Value::String(variant.to_owned()))
    }
    fn serialize_newtype_struct<T: Serialize + ?Sized>(
        self,
        _name: &'static str,
        value: &T,
    ) -> Result<Value, Error> {
        value.serialize(self)
    }
    fn serialize_newtype_variant<T: Serialize + ?Sized>(
        self,
        _name: &'static str,
        _index: u32,
        _variant: &'static str,
        _value: &T,
    ) -> Result<Value, Error> {
        Err(unsupported("enum variants"))
    }
    fn serialize_seq(self, len: Option<usize>) -> Result<SeqBuilder, Error> {
        Ok(SeqBuilder(Vec::with_capacity(len.unwrap_or(0))))
    }
    fn serialize_tuple(self, len: usize) -> Result<SeqBuilder, Error> {
        Ok(SeqBuilder(Vec::with_capacity(len)))
    }
    fn serialize_tuple_struct(self, _name: &'static str, len: usize) -> Result<SeqBuilder, Error> {
        Ok(SeqBuilder(Vec::with_capacity(len)))
    }
    fn serialize_tuple_variant(
        self,
        _name: &'static str,
        _index: u32,
        _variant: &'static str,
        _len: usize,
    ) -> Result<Self::SerializeTupleVariant, Error> {
        Err(unsupported("enum variants"))
    }
    fn serialize_map(self, _len: Option<usize>) -> Result<Self::SerializeMap, Error> {
        Err(unsupported("maps"))
    }
    fn serialize_struct(self, _name: &'static str, _len: usize) -> Result<StructBuilder, Error> {
        Ok(StructBuilder(Map::new()))
    }
    fn serialize_struct_variant(
        self,
        _name: &'static str,
        _index: u32,
        _variant: &'static str,
        _len: usize,
    ) -> Result<Self::SerializeStructVariant, Error> {
        Err(unsupported("enum variants"))
    }
}

#[derive(Debug)]
struct SeqBuilder(Vec<Value>);

impl SeqBuilder {
    fn push<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), Error> {
        self.0.push(value.serialize(TaggedSerializer)?);
        Ok(())
    }
}

impl ser::SerializeSeq for SeqBuilder {
    type Ok = Value;
    type Error = Error;
    fn serialize_element<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), Error> {
        self.push(value)
    }
    fn end(self) -> Result<Value, Error> {
        Ok(Value::Array(self.0))
    }
}

impl ser::SerializeTuple for SeqBuilder {
    type Ok = Value;
    type Error = Error;
    fn serialize_element<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), Error> {
        self.push(value)
    }
    fn end(self) -> Result<Value, Error> {
        Ok(Value::Array(self.0))
    }
}

impl ser::SerializeTupleStruct for SeqBuilder {
    type Ok = Value;
    type Error = Error;
    fn serialize_field<T: Serialize + ?Sized>(&mut self, value: &T) -> Result<(), Error> {
        self.push(value)
    }
    fn end(self) -> Result<Value, Error> {
        Ok(Value::Array(self.0))
    }
}

#[derive(Debug)]
struct StructBuilder(Map<String, Value>);

impl ser::SerializeStruct for StructBuilder {
    type Ok = Value;
    type Error = Error;
    fn serialize_field<T: Serialize + ?Sized>(
        &mut self,
        key: &'static str,
        value: &T,
    ) -> Result<(), Error> {
        self.0
            .insert(key.to_owned(), value.serialize(TaggedSerializer)?);
        Ok(())
    }
    fn end(self) -> Result<Value, Error> {
        Ok(Value::Object(self.0))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Serialize)]
    struct Probe {
        a: i64,
        f: f32,
        d: [f64; 2],
        v: Vec<u8>,
        s: String,
        ok: bool,
    }

    #[test]
    fn floats_become_bit_tags_and_the_rest_is_plain_json() {
        let p = Probe {
            a: i64::MIN,
            f: f32::from_bits(0x7fc0_0001),
            d: [-0.0, f64::INFINITY],
            v: vec![0, 255],
            s: "ü€".into(),
            ok: true,
        };
        let v = to_tagged(&p).unwrap();
        assert_eq!(
            v,
            serde_json::json!({
                "a": i64::MIN, "f": "f32:7fc00001",
                "d": ["f64:8000000000000000", "f64:7ff0000000000000"],
                "v": [0, 255], "s": "ü€", "ok": true
            })
        );
    }
}
