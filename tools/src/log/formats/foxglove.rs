//! Foxglove's well-known views of the driving world, beside the raw channels: each
//! `HSC_VEHICLE_STATE` (`hsc.vehicle_state_t`) also becomes
//! - `/hsc/vehicle/pose`, a `foxglove.PoseInFrame` in frame `world` (x east, y north, m; the
//!   heading as a rotation about +z);
//! - `/tf`, a `foxglove.FrameTransform` `world` -> `vehicle`, so the 3D panel follows the car;
//! - `/hsc/vehicle/scene`, a `foxglove.SceneUpdate` with the vehicle as a box in frame
//!   `vehicle`, coloured red while the collision flag is set.
//!
//! The JSON Schemas are the fields of Foxglove's published schemas that these messages use
//! (timestamps as `{sec, nsec}`), in JSON encoding.

use std::collections::BTreeMap;
use std::io::{Seek, Write};

use ::mcap::Writer;
use ::mcap::records::MessageHeader;
use serde_json::{Value as Json, json};

use crate::schema::Value;

/// The LCM type whose messages get the views.
pub const VEHICLE_TYPE: &str = "hsc.vehicle_state_t";
/// Topic of the vehicle's foxglove.PoseInFrame.
pub const POSE_TOPIC: &str = "/hsc/vehicle/pose";
/// Topic of the vehicle's foxglove.FrameTransform.
pub const TF_TOPIC: &str = "/tf";
/// Topic of the vehicle box's foxglove.SceneUpdate.
pub const SCENE_TOPIC: &str = "/hsc/vehicle/scene";
/// The vehicle box drawn in the scene (a passenger car), m.
const CAR_LENGTH_M: f64 = 4.5;
const CAR_WIDTH_M: f64 = 1.8;
const CAR_HEIGHT_M: f64 = 1.5;
/// Rear axle to the car's centre, m (the pose is the rear axle centre).
const REAR_TO_CENTRE_M: f64 = 1.4;

fn time_schema() -> Json {
    json!({ "type": "object", "properties": {
        "sec": { "type": "integer", "minimum": 0 },
        "nsec": { "type": "integer", "minimum": 0, "maximum": 999_999_999 } } })
}

fn vec3_schema() -> Json {
    json!({ "type": "object", "properties": {
        "x": { "type": "number" }, "y": { "type": "number" }, "z": { "type": "number" } } })
}

fn quat_schema() -> Json {
    json!({ "type": "object", "properties": {
        "x": { "type": "number" }, "y": { "type": "number" },
        "z": { "type": "number" }, "w": { "type": "number" } } })
}

fn pose_schema() -> Json {
    json!({ "type": "object", "properties": {
        "position": vec3_schema(), "orientation": quat_schema() } })
}

/// `(name, JSON Schema)` of the three views.
pub fn schemas() -> [(&'static str, Json); 3] {
    let color = json!({ "type": "object", "properties": {
        "r": { "type": "number" }, "g": { "type": "number" },
        "b": { "type": "number" }, "a": { "type": "number" } } });
    [
        (
            "foxglove.PoseInFrame",
            json!({ "title": "foxglove.PoseInFrame", "type": "object", "properties": {
                "timestamp": time_schema(), "frame_id": { "type": "string" },
                "pose": pose_schema() } }),
        ),
        (
            "foxglove.FrameTransform",
            json!({ "title": "foxglove.FrameTransform", "type": "object", "properties": {
                "timestamp": time_schema(), "parent_frame_id": { "type": "string" },
                "child_frame_id": { "type": "string" }, "translation": vec3_schema(),
                "rotation": quat_schema() } }),
        ),
        (
            "foxglove.SceneUpdate",
            json!({ "title": "foxglove.SceneUpdate", "type": "object", "properties": {
                "deletions": { "type": "array", "items": { "type": "object" } },
                "entities": { "type": "array", "items": { "type": "object", "properties": {
                    "timestamp": time_schema(), "frame_id": { "type": "string" },
                    "id": { "type": "string" }, "frame_locked": { "type": "boolean" },
                    "cubes": { "type": "array", "items": { "type": "object", "properties": {
                        "pose": pose_schema(), "size": vec3_schema(), "color": color.clone() } } },
                    "lines": { "type": "array", "items": { "type": "object", "properties": {
                        "type": { "type": "integer" }, "pose": pose_schema(),
                        "thickness": { "type": "number" }, "scale_invariant": { "type": "boolean" },
                        "points": { "type": "array", "items": vec3_schema() }, "color": color } } }
                } } } } }),
        ),
    ]
}

/// The views of one vehicle state (by the schema names of [`schemas`]), or `None` when `v` is
/// not a vehicle state with the members the views read.
pub fn views(v: &Value, log_time_ns: u64) -> Option<[(&'static str, Json); 3]> {
    let Value::Struct(s) = v else { return None };
    if &*s.type_name != VEHICLE_TYPE {
        return None;
    }
    let num = |n: &str| s.get(n).and_then(Value::as_f64);
    let (x, y, h) = (num("x_m")?, num("y_m")?, num("heading_rad")?);
    let collision = s.get("flags").and_then(Value::as_i64).unwrap_or(0) & 1 != 0;
    let ts = json!({ "sec": log_time_ns / 1_000_000_000, "nsec": log_time_ns % 1_000_000_000 });
    let q = json!({ "x": 0.0, "y": 0.0, "z": (h / 2.0).sin(), "w": (h / 2.0).cos() });
    let pos = json!({ "x": x, "y": y, "z": 0.0 });
    let pose = json!({ "timestamp": ts, "frame_id": "world",
        "pose": { "position": pos, "orientation": q } });
    let tf = json!({ "timestamp": ts, "parent_frame_id": "world", "child_frame_id": "vehicle",
        "translation": pos, "rotation": q });
    let color = if collision {
        json!({ "r": 0.9, "g": 0.1, "b": 0.1, "a": 0.8 })
    } else {
        json!({ "r": 0.2, "g": 0.5, "b": 0.9, "a": 0.8 })
    };
    let scene = json!({ "deletions": [], "entities": [ {
        "timestamp": ts, "frame_id": "vehicle", "id": "vehicle", "frame_locked": true,
        "lifetime": { "sec": 0, "nsec": 0 }, "metadata": [], "arrows": [], "spheres": [],
        "cylinders": [], "lines": [], "triangles": [], "texts": [], "models": [],
        "cubes": [ {
            "pose": { "position": { "x": REAR_TO_CENTRE_M, "y": 0.0, "z": CAR_HEIGHT_M / 2.0 },
                      "orientation": { "x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0 } },
            "size": { "x": CAR_LENGTH_M, "y": CAR_WIDTH_M, "z": CAR_HEIGHT_M },
            "color": color } ] } ] });
    Some([
        ("foxglove.PoseInFrame", pose),
        ("foxglove.FrameTransform", tf),
        ("foxglove.SceneUpdate", scene),
    ])
}

/// The topic of each view schema.
pub fn topic_of(schema: &str) -> &'static str {
    match schema {
        "foxglove.PoseInFrame" => POSE_TOPIC,
        "foxglove.FrameTransform" => TF_TOPIC,
        _ => SCENE_TOPIC,
    }
}

/// The views written into an MCAP as vehicle states go by (channels added on first use).
#[derive(Debug, Default)]
pub struct WorldViews {
    channels: BTreeMap<&'static str, (u16, u32)>,
    body: Vec<u8>,
}

impl WorldViews {
    /// No views written yet.
    pub fn new() -> Self {
        Self {
            channels: BTreeMap::new(),
            body: Vec::new(),
        }
    }

    /// Writes the views one decoded message makes (a value that makes none is passed over).
    pub fn on_message<W: Write + Seek>(
        &mut self,
        w: &mut Writer<W>,
        _channel: &str,
        v: &Value,
        log_time_ns: u64,
    ) -> anyhow::Result<()> {
        let Some(views) = views(v, log_time_ns) else {
            return Ok(());
        };
        for (schema, msg) in views {
            let (id, seq) = match self.channels.get(schema) {
                Some(&c) => c,
                None => {
                    let js = schemas()
                        .into_iter()
                        .find(|(n, _)| *n == schema)
                        .map(|(_, s)| s)
                        .unwrap_or_default();
                    let sid = w.add_schema(schema, "jsonschema", &serde_json::to_vec(&js)?)?;
                    let cid = w.add_channel(sid, topic_of(schema), "json", &BTreeMap::new())?;
                    (cid, 0)
                }
            };
            self.body.clear();
            serde_json::to_writer(&mut self.body, &msg)?;
            w.write_to_known_channel(
                &MessageHeader {
                    channel_id: id,
                    sequence: seq,
                    log_time: log_time_ns,
                    publish_time: log_time_ns,
                },
                &self.body,
            )?;
            self.channels.insert(schema, (id, seq.wrapping_add(1)));
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schema::Registry;
    use crate::schema::registry::Elem;
    use hsc_lcmtypes::channels::names;

    const LAYOUT: &str = include_str!("../../../docs/foxglove-layout.json");

    /// The channels the layout reads and their types (as hscd and hsc-drive publish them).
    const CHANNELS: &[(&str, &str)] = &[
        (names::AUTHORITY, "hsc.authority_t"),
        (names::VEHICLE_STATE, "hsc.vehicle_state_t"),
        (names::WHEEL_STATE, "hsc.wheel_state_t"),
        (names::ROAD_TORQUE, "hsc.road_torque_t"),
        (names::STATUS, "hsc.status_t"),
    ];

    #[test]
    fn the_layout_names_only_fields_and_topics_we_publish() {
        let reg = Registry::hsc().expect("registry");
        let layout: Json = serde_json::from_str(LAYOUT).expect("layout JSON");
        let cfg = layout["configById"].as_object().expect("configById");
        let mut plots = 0;
        for (id, panel) in cfg {
            if id.starts_with("Plot!") {
                for p in panel["paths"].as_array().expect("paths") {
                    let path = p["value"].as_str().expect("path");
                    let (topic, field) = path.split_once('.').expect("TOPIC.field");
                    let ty = CHANNELS
                        .iter()
                        .find(|(c, _)| *c == topic)
                        .map(|(_, t)| *t)
                        .unwrap_or_else(|| panic!("{path}: unknown channel"));
                    let t = reg.by_name(ty).expect("type");
                    let m = t
                        .members
                        .iter()
                        .find(|m| &*m.name == field)
                        .unwrap_or_else(|| panic!("{path}: no such member"));
                    assert!(m.dims.is_empty(), "{path}: a scalar");
                    assert!(
                        matches!(m.elem, Elem::Prim(p) if p != lcm_gen::ir::Primitive::String),
                        "{path}: numeric"
                    );
                    plots += 1;
                }
            }
            if id.starts_with("RawMessages!") {
                let topic = panel["topicPath"].as_str().expect("topic");
                assert!(CHANNELS.iter().any(|(c, _)| *c == topic), "{topic}");
            }
            if id.starts_with("3D!") {
                assert_eq!(panel["followTf"], "vehicle");
                for topic in panel["topics"].as_object().expect("topics").keys() {
                    assert!(
                        [POSE_TOPIC, SCENE_TOPIC, super::super::scene::TRACK_TOPIC]
                            .contains(&topic.as_str()),
                        "{topic}"
                    );
                }
            }
        }
        assert!(plots >= 12, "{plots} plotted fields");
    }
}
