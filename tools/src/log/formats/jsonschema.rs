//! JSON Schemas (draft 2020-12) of our LCM types, generated from the schema IR: the MCAP
//! channels' and the Foxglove WebSocket channels' `jsonschema`, so Foxglove's plot and raw
//! message panels list named fields with the schemas' comments (units) as descriptions.
//!
//! A message's JSON is the JSON-lines export's `value` object: structs as objects in member
//! order, arrays as arrays (fixed dimensions have exactly that many items), integers exact.
//! JSON has no NaN or infinity; the export writes those as the strings `"NaN"`, `"inf"`,
//! `"-inf"`. The schema still says `number` for floats (Foxglove's schema reader wants one
//! type per field to plot it), so only a message carrying a non-finite float fails validation.

use serde_json::{Map, Value as Json, json};

use super::docs::{Docs, unit};
use crate::schema::Registry;
use crate::schema::registry::{DimLayout, Elem};
use lcm_gen::ir::Primitive;

/// The JSON Schema of the type `type_name`, or `None` if the registry lacks it.
pub fn schema_of(reg: &Registry, docs: &Docs, type_name: &str) -> Option<Json> {
    let idx = reg.index_of_name(type_name)?;
    let mut s = struct_schema(reg, docs, idx, &mut Vec::new());
    if let Json::Object(m) = &mut s {
        m.insert(
            "$schema".into(),
            json!("https://json-schema.org/draft/2020-12/schema"),
        );
        m.insert("title".into(), json!(type_name));
    }
    Some(s)
}

fn struct_schema(reg: &Registry, docs: &Docs, idx: usize, stack: &mut Vec<usize>) -> Json {
    let Some(t) = reg.type_at(idx) else {
        return json!({});
    };
    if stack.contains(&idx) {
        // A type containing itself (through a variable array): no inline expansion.
        return json!({ "type": "object" });
    }
    stack.push(idx);
    let mut props = Map::new();
    let mut required = Vec::new();
    for m in &t.members {
        let mut s = elem_schema(reg, docs, m.elem, stack);
        for d in m.dims.iter().rev() {
            s = match d {
                DimLayout::Fixed(n) => {
                    json!({ "type": "array", "items": s, "minItems": n, "maxItems": n })
                }
                DimLayout::Member(_) => json!({ "type": "array", "items": s }),
            };
        }
        let doc = docs.member(&t.name, &m.name);
        if let Json::Object(o) = &mut s {
            if let Some(d) = doc {
                o.insert("description".into(), json!(d.replace('\n', " ")));
            }
            if let Some(u) = unit(doc, &m.name) {
                o.insert("x-unit".into(), json!(u));
            }
        }
        props.insert(m.name.to_string(), s);
        required.push(json!(m.name.to_string()));
    }
    stack.pop();
    let mut out = Map::new();
    out.insert("type".into(), json!("object"));
    if let Some(d) = docs.type_doc(&t.name) {
        out.insert("description".into(), json!(d.replace('\n', " ")));
    }
    out.insert("properties".into(), Json::Object(props));
    out.insert("required".into(), Json::Array(required));
    out.insert("additionalProperties".into(), json!(false));
    Json::Object(out)
}

fn elem_schema(reg: &Registry, docs: &Docs, elem: Elem, stack: &mut Vec<usize>) -> Json {
    match elem {
        Elem::Struct(j) => struct_schema(reg, docs, j, stack),
        Elem::Prim(p) => match p {
            Primitive::Int8 => int(i64::from(i8::MIN), i64::from(i8::MAX)),
            Primitive::Int16 => int(i64::from(i16::MIN), i64::from(i16::MAX)),
            Primitive::Int32 => int(i64::from(i32::MIN), i64::from(i32::MAX)),
            Primitive::Int64 => int(i64::MIN, i64::MAX),
            Primitive::Byte => int(0, 255),
            Primitive::Boolean => json!({ "type": "boolean" }),
            Primitive::Float | Primitive::Double => json!({ "type": "number" }),
            Primitive::String => json!({ "type": "string" }),
        },
    }
}

fn int(min: i64, max: i64) -> Json {
    json!({ "type": "integer", "minimum": min, "maximum": max })
}
