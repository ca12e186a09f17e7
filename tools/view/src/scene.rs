//! The scenario as the pages draw it: the track's centreline (decimated to about a metre),
//! lanes, both agents' paths and the obstacles, in the track's world frame (x east, y north,
//! heading counter-clockwise from +x). Pure: built once at start and served as JSON from
//! `/api/scene`.

use hsc_drive::Scenario;
use hsc_drive::events::{Rect, SeenBy};
use hsc_drive::path::Path;
use serde::Serialize;

/// Most centreline points sent (a longer track is decimated further).
pub const MAX_POINTS: usize = 20_000;

/// Centreline spacing aimed at, m.
pub const TARGET_SPACING_M: f64 = 1.0;

/// Everything a page needs to draw the world.
#[derive(Debug, Clone, Serialize)]
pub struct Scene {
    /// The scenario's name.
    pub name: String,
    /// The scenario's description (free text).
    pub description: String,
    /// How long a trial on it runs, s.
    pub duration_s: f64,
    /// A closed loop track (the centreline wraps; no end point is repeated).
    pub closed: bool,
    /// Track length along the centreline, m.
    pub length_m: f64,
    /// The lane layout.
    pub lanes: SceneLanes,
    /// Arc length between consecutive centreline points, m (point i is at s = i·ds_m; an open
    /// track's last point is at `length_m`).
    pub ds_m: f64,
    /// Centreline x, y (m) and heading (rad, unwrapped), rounded to mm / µrad.
    pub x: Vec<f64>,
    /// Centreline y, m (parallel to `x`).
    pub y: Vec<f64>,
    /// Centreline heading, rad (parallel to `x`).
    pub h: Vec<f64>,
    /// The human's path.
    pub human: ScenePath,
    /// The automation's path.
    pub automation: ScenePath,
    /// The obstacles, in the scenario's order.
    pub obstacles: Vec<SceneObstacle>,
    /// Where the vehicle starts, arc length along the centreline, m.
    pub start_s_m: f64,
    /// Bounding box of the road (centreline ± the road's half width), m.
    pub bounds: Bounds,
}

/// The track's lanes: all the same width, side by side, together centred on the centreline.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct SceneLanes {
    /// Number of lanes.
    pub count: u32,
    /// Width of one lane, m.
    pub width_m: f64,
}

/// An agent's path sampled at the centreline's points.
#[derive(Debug, Clone, Serialize)]
pub struct ScenePath {
    /// The lane the path starts in (the scenario's `lane`).
    pub lane: u32,
    /// Lateral offset from the centreline at each centreline point, m, left positive.
    pub lateral_m: Vec<f64>,
    /// The path's world x at each centreline point, m.
    pub x: Vec<f64>,
    /// The path's world y at each centreline point, m.
    pub y: Vec<f64>,
}

/// One obstacle: a rectangle placed along the track.
#[derive(Debug, Clone, Serialize)]
pub struct SceneObstacle {
    /// Its centre's arc length along the centreline, m.
    pub s_m: f64,
    /// Its centre's lateral offset from the centreline, m, left positive.
    pub lateral_m: f64,
    /// Extent along the track, m.
    pub length_m: f64,
    /// Extent across the track, m.
    pub width_m: f64,
    /// "both", "human" or "automation".
    pub seen_by: &'static str,
    /// Centre x in the world frame, m.
    pub x: f64,
    /// Centre y in the world frame, m.
    pub y: f64,
    /// Heading in the world frame (the track's there), rad.
    pub heading_rad: f64,
    /// Footprint corners, counter-clockwise from front-left, [x, y] m.
    pub corners: [[f64; 2]; 4],
}

/// An axis-aligned box in the world frame, m.
#[derive(Debug, Clone, Copy, Serialize)]
pub struct Bounds {
    /// West edge.
    pub x_min: f64,
    /// East edge.
    pub x_max: f64,
    /// South edge.
    pub y_min: f64,
    /// North edge.
    pub y_max: f64,
}

fn r3(v: f64) -> f64 {
    (v * 1000.0).round() / 1000.0
}

fn r6(v: f64) -> f64 {
    (v * 1e6).round() / 1e6
}

impl Scene {
    /// The scene of `sc`.
    pub fn new(sc: &Scenario) -> Self {
        let track = &sc.track;
        let pts = track.points();
        let n = pts.len();
        let spacing = if n > 1 {
            track.s_of(1) - track.s_of(0)
        } else {
            track.length_m().max(1.0)
        };
        let mut step = (TARGET_SPACING_M / spacing).round().max(1.0) as usize;
        if n / step > MAX_POINTS {
            step = n.div_ceil(MAX_POINTS);
        }
        let mut idx: Vec<usize> = (0..n).step_by(step).collect();
        if !track.is_closed() && idx.last() != Some(&(n - 1)) && n > 0 {
            idx.push(n - 1);
        }
        let lanes = track.lanes();
        let s: Vec<f64> = idx.iter().map(|&i| track.s_of(i)).collect();
        let path = |p: &Path| {
            let lateral_m: Vec<f64> = s
                .iter()
                .map(|&s| r3(p.lateral_at(&lanes, s).offset_m))
                .collect();
            let (mut x, mut y) = (Vec::with_capacity(s.len()), Vec::with_capacity(s.len()));
            for (&s, &l) in s.iter().zip(&lateral_m) {
                let (px, py, _) = track.pose_at(s, l);
                x.push(r3(px));
                y.push(r3(py));
            }
            ScenePath {
                lane: p.lane,
                lateral_m,
                x,
                y,
            }
        };
        let hw = lanes.half_width_m();
        let mut b = Bounds {
            x_min: f64::INFINITY,
            x_max: f64::NEG_INFINITY,
            y_min: f64::INFINITY,
            y_max: f64::NEG_INFINITY,
        };
        for &i in &idx {
            let p = &pts[i];
            b.x_min = b.x_min.min(p.x_m - hw);
            b.x_max = b.x_max.max(p.x_m + hw);
            b.y_min = b.y_min.min(p.y_m - hw);
            b.y_max = b.y_max.max(p.y_m + hw);
        }
        let obstacles = sc
            .obstacles
            .iter()
            .map(|o| {
                let r = Rect::obstacle(track, o);
                SceneObstacle {
                    s_m: o.s_m,
                    lateral_m: o.lateral_m,
                    length_m: o.length_m,
                    width_m: o.width_m,
                    seen_by: match o.seen_by {
                        SeenBy::Both => "both",
                        SeenBy::Human => "human",
                        SeenBy::Automation => "automation",
                    },
                    x: r3(r.cx),
                    y: r3(r.cy),
                    heading_rad: r6(r.heading_rad),
                    corners: r.corners().map(|(x, y)| [r3(x), r3(y)]),
                }
            })
            .collect();
        Self {
            name: sc.name.clone(),
            description: sc.description.clone(),
            duration_s: sc.duration_s,
            closed: track.is_closed(),
            length_m: track.length_m(),
            lanes: SceneLanes {
                count: lanes.count,
                width_m: lanes.width_m,
            },
            ds_m: spacing * step as f64,
            x: idx.iter().map(|&i| r3(pts[i].x_m)).collect(),
            y: idx.iter().map(|&i| r3(pts[i].y_m)).collect(),
            h: idx.iter().map(|&i| r6(pts[i].heading_rad)).collect(),
            human: path(&sc.human),
            automation: path(&sc.automation),
            obstacles,
            start_s_m: sc.start_s_m,
            bounds: b,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SCENARIO: &str = r#"
name = "scene-test"
duration_s = 10.0
[track]
spacing_m = 0.25
[[track.segment]]
straight = { length_m = 100.0 }
[[track.segment]]
arc = { radius_m = 50.0, angle_deg = 90.0 }
[speed]
constant_m_s = 10.0
[human]
lane = 0
[[human.offset]]
s_m = 20.0
length_m = 10.0
offset_m = 1.0
[[obstacle]]
s_m = 50.0
lateral_m = 1.75
length_m = 4.0
width_m = 2.0
seen_by = "automation"
"#;

    fn scenario() -> Scenario {
        Scenario::from_toml(SCENARIO, "scene-test.toml", |_| {
            Err(std::io::Error::other("no files"))
        })
        .expect("scenario")
    }

    #[test]
    fn centreline_is_decimated_to_about_a_metre_and_keeps_the_end() {
        let sc = scenario();
        let scene = Scene::new(&sc);
        assert!((scene.ds_m - 1.0).abs() < 0.01, "{}", scene.ds_m);
        let n = scene.x.len();
        assert_eq!(n, scene.y.len());
        assert_eq!(n, scene.h.len());
        let len = sc.track.length_m();
        assert!((scene.length_m - len).abs() < 1e-9);
        let (ex, ey, _) = sc.track.pose_at(len, 0.0);
        assert!((scene.x[n - 1] - ex).abs() < 0.01 && (scene.y[n - 1] - ey).abs() < 0.01);
        // The straight runs east from the origin.
        assert!((scene.x[10] - 10.0).abs() < 0.01 && scene.y[10] == 0.0);
    }

    #[test]
    fn paths_and_obstacles_are_placed_on_the_track() {
        let scene = Scene::new(&scenario());
        // Lane 0 of two 3.5 m lanes is at −1.75; after the offset, −0.75.
        assert_eq!(scene.human.lateral_m[5], -1.75);
        assert_eq!(scene.human.y[5], -1.75);
        assert_eq!(scene.human.lateral_m[40], -0.75);
        let o = &scene.obstacles[0];
        assert_eq!((o.x, o.y, o.seen_by), (50.0, 1.75, "automation"));
        assert_eq!(o.corners[0], [52.0, 2.75]);
        assert!(scene.bounds.y_min <= -3.5 && scene.bounds.x_min <= 0.0);
        let json = serde_json::to_string(&scene).expect("json");
        assert!(json.contains("\"seen_by\":\"automation\""));
    }
}
