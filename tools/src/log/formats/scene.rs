//! The driving scenario as one static `foxglove.SceneUpdate` in frame `world`: the road's edges
//! and lane lines, the centreline, both agents' planned paths and the obstacles (boxes), as
//! hsc-view draws them. The scenario is not on the log, so `export --format mcap --scenario
//! FILE` names it; the scene is written once, at the log's first event, on [`TRACK_TOPIC`].

use std::path::Path;

use hsc_drive::events::{Rect, SeenBy};
use hsc_drive::{LoadError, Scenario};
use serde_json::{Value as Json, json};

use crate::cli::InvalidInput;

/// Topic of the track's foxglove.SceneUpdate.
pub const TRACK_TOPIC: &str = "/hsc/track";
/// Sampling of the lines along the track, m.
const STEP_M: f64 = 1.0;
/// Height of the obstacle boxes, m.
const OBSTACLE_HEIGHT_M: f64 = 1.2;

/// Reads and validates a scenario (track files it names are read beside it).
pub fn load(path: &Path) -> anyhow::Result<Scenario> {
    Scenario::from_path(path).map_err(|e| match e {
        LoadError::Invalid(e) => InvalidInput(e.to_string()).into(),
        read => anyhow::Error::new(read),
    })
}

fn rgba(r: f64, g: f64, b: f64, a: f64) -> Json {
    json!({ "r": r, "g": g, "b": b, "a": a })
}

fn identity() -> Json {
    json!({ "position": { "x": 0.0, "y": 0.0, "z": 0.0 },
            "orientation": { "x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0 } })
}

/// A line strip through `pts` (x, y) at ground level.
fn line(pts: &[(f64, f64)], thickness: f64, color: Json) -> Json {
    let points: Vec<Json> = pts
        .iter()
        .map(|&(x, y)| json!({ "x": x, "y": y, "z": 0.01 }))
        .collect();
    json!({ "type": 0, "pose": identity(), "thickness": thickness, "scale_invariant": false,
            "points": points, "color": color, "colors": [], "indices": [] })
}

/// The scene of `sc` at `time_ns`.
pub fn track_scene(sc: &Scenario, time_ns: u64) -> Json {
    let track = &sc.track;
    let lanes = track.lanes();
    let len = track.length_m();
    let n = ((len / STEP_M).ceil() as usize).max(1);
    let s: Vec<f64> = (0..=n).map(|i| (i as f64 * STEP_M).min(len)).collect();
    let at = |lateral: &dyn Fn(f64) -> f64| -> Vec<(f64, f64)> {
        s.iter()
            .map(|&s| {
                let (x, y, _) = track.pose_at(s, lateral(s));
                (x, y)
            })
            .collect()
    };
    let hw = lanes.half_width_m();
    let mut lines = Vec::new();
    for k in 0..=lanes.count {
        let off = -hw + f64::from(k) * lanes.width_m;
        let edge = k == 0 || k == lanes.count;
        let (t, c) = if edge {
            (0.15, rgba(0.95, 0.95, 0.95, 1.0))
        } else {
            (0.1, rgba(0.9, 0.8, 0.2, 0.9))
        };
        lines.push(line(&at(&|_| off), t, c));
    }
    lines.push(line(&at(&|_| 0.0), 0.05, rgba(0.6, 0.6, 0.6, 0.6)));
    let human = at(&|s| sc.human.lateral_at(&lanes, s).offset_m);
    let automation = at(&|s| sc.automation.lateral_at(&lanes, s).offset_m);
    lines.push(line(&human, 0.12, rgba(0.84, 0.15, 0.16, 0.9)));
    lines.push(line(&automation, 0.12, rgba(0.12, 0.47, 0.71, 0.9)));
    let cubes: Vec<Json> = sc
        .obstacles
        .iter()
        .map(|o| {
            let r = Rect::obstacle(track, o);
            let color = match o.seen_by {
                SeenBy::Both => rgba(0.95, 0.5, 0.05, 0.9),
                SeenBy::Human => rgba(0.84, 0.15, 0.16, 0.7),
                SeenBy::Automation => rgba(0.12, 0.47, 0.71, 0.7),
            };
            json!({ "pose": { "position": { "x": r.cx, "y": r.cy, "z": OBSTACLE_HEIGHT_M / 2.0 },
                              "orientation": { "x": 0.0, "y": 0.0,
                                "z": (r.heading_rad / 2.0).sin(), "w": (r.heading_rad / 2.0).cos() } },
                    "size": { "x": 2.0 * r.half_length_m, "y": 2.0 * r.half_width_m, "z": OBSTACLE_HEIGHT_M },
                    "color": color })
        })
        .collect();
    let ts = json!({ "sec": time_ns / 1_000_000_000, "nsec": time_ns % 1_000_000_000 });
    json!({ "deletions": [], "entities": [ {
        "timestamp": ts, "frame_id": "world", "id": format!("track:{}", sc.name),
        "lifetime": { "sec": 0, "nsec": 0 }, "frame_locked": true, "metadata": [],
        "arrows": [], "spheres": [], "cylinders": [], "triangles": [], "texts": [], "models": [],
        "lines": lines, "cubes": cubes } ] })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_example_scenario_becomes_a_scene_with_lanes_paths_and_obstacles() {
        let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("../drive/examples/scenarios");
        let mut n = 0;
        for e in std::fs::read_dir(&dir).expect("scenarios") {
            let p = e.expect("entry").path();
            if p.extension().is_none_or(|x| x != "toml") {
                continue;
            }
            let sc = load(&p).expect("scenario");
            let scene = track_scene(&sc, 1_000_000_123);
            let ent = &scene["entities"][0];
            assert_eq!(ent["frame_id"], "world");
            assert_eq!(ent["timestamp"]["nsec"], 123);
            let lines = ent["lines"].as_array().expect("lines");
            // Lane lines (count + 1), the centreline, two paths.
            assert_eq!(
                lines.len(),
                sc.track.lanes().count as usize + 4,
                "{}",
                p.display()
            );
            assert_eq!(
                ent["cubes"].as_array().expect("cubes").len(),
                sc.obstacles.len()
            );
            let first = &lines[0]["points"][0];
            let (x, y, _) = sc.track.pose_at(0.0, -sc.track.lanes().half_width_m());
            assert!((first["x"].as_f64().expect("x") - x).abs() < 1e-9);
            assert!((first["y"].as_f64().expect("y") - y).abs() < 1e-9);
            n += 1;
        }
        assert!(n >= 2, "{n} scenarios");
    }
}
