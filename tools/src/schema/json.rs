//! [`Value`] to JSON for JSON-lines export and `--json` views. Structs become objects in member
//! order, arrays arrays, integers exact numbers. JSON has no NaN or infinity: those floats
//! become the strings `"NaN"`, `"inf"`, `"-inf"` so no value is silently lost.

use serde_json::{Map, Number, Value as Json};

use super::value::Value;

impl Value {
    /// The value as JSON, as the JSON-lines export writes it.
    pub fn to_json(&self) -> Json {
        match self {
            Value::I8(v) => Json::from(*v),
            Value::I16(v) => Json::from(*v),
            Value::I32(v) => Json::from(*v),
            Value::I64(v) => Json::from(*v),
            Value::Byte(v) => Json::from(*v),
            Value::Bool(v) => Json::Bool(*v),
            Value::F32(v) => float(f64::from(*v)),
            Value::F64(v) => float(*v),
            Value::Str(s) => Json::String(s.clone()),
            Value::Array(items) => Json::Array(items.iter().map(Value::to_json).collect()),
            Value::Struct(s) => {
                let mut m = Map::with_capacity(s.fields.len());
                for (name, v) in &s.fields {
                    m.insert(name.to_string(), v.to_json());
                }
                Json::Object(m)
            }
        }
    }
}

fn float(v: f64) -> Json {
    match Number::from_f64(v) {
        Some(n) => Json::Number(n),
        None if v.is_nan() => Json::String("NaN".into()),
        None if v > 0.0 => Json::String("inf".into()),
        None => Json::String("-inf".into()),
    }
}
