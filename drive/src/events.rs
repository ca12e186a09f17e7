//! Events of a drive: static obstacles, and what the vehicle's footprint touches — obstacles
//! (collisions, clearance), lane markings (departures) and the road's edges.
//!
//! Footprints are rectangles: the vehicle's centred on its centre of gravity along its
//! heading, an obstacle's centred at its station and lateral offset along the track's heading
//! there. Overlap is the separating-axis test of two oriented rectangles; clearance is the
//! distance between them (0 when they overlap).

use crate::track::{Projection, Track};
use crate::vehicle::{VehicleParams, VehicleState};

/// A static obstacle.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Obstacle {
    /// Arc length of its centre, m.
    pub s_m: f64,
    /// Lateral offset of its centre from the centreline, m, left positive.
    pub lateral_m: f64,
    /// Along the track, m.
    pub length_m: f64,
    /// Across the track, m.
    pub width_m: f64,
    /// Who sees it (for the scenario's story; the world does not hide it): "both", "human"
    /// (an obstacle only the human avoids) or "automation".
    #[serde(default = "both")]
    pub seen_by: SeenBy,
}

fn both() -> SeenBy {
    SeenBy::Both
}

/// Which agent's path is drawn around an obstacle.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum SeenBy {
    /// Both agents' paths go around it.
    Both,
    /// Only the human's path goes around it (the non-cooperative scenario).
    Human,
    /// Only the automation's path goes around it.
    Automation,
}

/// An oriented rectangle: centre, heading, half length and half width.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rect {
    /// Centre, world x, m.
    pub cx: f64,
    /// Centre, world y, m.
    pub cy: f64,
    /// Direction of the length axis, rad (world frame).
    pub heading_rad: f64,
    /// Half the extent along the heading, m.
    pub half_length_m: f64,
    /// Half the extent across it, m.
    pub half_width_m: f64,
}

impl Rect {
    /// The vehicle's footprint.
    pub fn vehicle(p: &VehicleParams, s: &VehicleState) -> Self {
        Self {
            cx: s.x_m,
            cy: s.y_m,
            heading_rad: s.heading_rad,
            half_length_m: p.length_m / 2.0,
            half_width_m: p.width_m / 2.0,
        }
    }

    /// An obstacle's footprint on `track`.
    pub fn obstacle(track: &Track, o: &Obstacle) -> Self {
        let (cx, cy, heading_rad) = track.pose_at(o.s_m, o.lateral_m);
        Self {
            cx,
            cy,
            heading_rad,
            half_length_m: o.length_m / 2.0,
            half_width_m: o.width_m / 2.0,
        }
    }

    /// The four corners, counter-clockwise from front-left.
    pub fn corners(&self) -> [(f64, f64); 4] {
        let (sin, cos) = self.heading_rad.sin_cos();
        let (l, w) = (self.half_length_m, self.half_width_m);
        [(l, w), (-l, w), (-l, -w), (l, -w)]
            .map(|(a, b)| (self.cx + a * cos - b * sin, self.cy + a * sin + b * cos))
    }

    fn axes(&self) -> [(f64, f64); 2] {
        let (sin, cos) = self.heading_rad.sin_cos();
        [(cos, sin), (-sin, cos)]
    }

    /// Whether the two rectangles overlap (touching counts).
    pub fn overlaps(&self, other: &Rect) -> bool {
        let (ca, cb) = (self.corners(), other.corners());
        for axis in self.axes().into_iter().chain(other.axes()) {
            let proj = |cs: &[(f64, f64); 4]| {
                cs.iter().fold((f64::MAX, f64::MIN), |(lo, hi), &(x, y)| {
                    let d = x * axis.0 + y * axis.1;
                    (lo.min(d), hi.max(d))
                })
            };
            let (a, b) = (proj(&ca), proj(&cb));
            if a.1 < b.0 || b.1 < a.0 {
                return false;
            }
        }
        true
    }

    /// Distance between the rectangles, m; 0 when they overlap.
    pub fn distance(&self, other: &Rect) -> f64 {
        if self.overlaps(other) {
            return 0.0;
        }
        let (ca, cb) = (self.corners(), other.corners());
        let mut best = f64::INFINITY;
        for i in 0..4 {
            let (a0, a1) = (ca[i], ca[(i + 1) % 4]);
            let (b0, b1) = (cb[i], cb[(i + 1) % 4]);
            for &p in &cb {
                best = best.min(point_segment(p, a0, a1));
            }
            for &p in &ca {
                best = best.min(point_segment(p, b0, b1));
            }
        }
        best
    }
}

fn point_segment(p: (f64, f64), a: (f64, f64), b: (f64, f64)) -> f64 {
    let (dx, dy) = (b.0 - a.0, b.1 - a.1);
    let len2 = dx * dx + dy * dy;
    let t = if len2 > 0.0 {
        (((p.0 - a.0) * dx + (p.1 - a.1) * dy) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    ((p.0 - a.0 - t * dx).powi(2) + (p.1 - a.1 - t * dy).powi(2)).sqrt()
}

/// The lateral extent of the vehicle's footprint relative to the centreline: the leftmost and
/// rightmost corner offsets (each corner projected from the vehicle's own projection).
pub fn footprint_lateral_extent(
    track: &Track,
    footprint: &Rect,
    vehicle_projection: &Projection,
) -> (f64, f64) {
    footprint
        .corners()
        .iter()
        .fold((f64::MAX, f64::MIN), |(lo, hi), &(x, y)| {
            let l = track.project(x, y, Some(vehicle_projection)).lateral_m;
            (lo.min(l), hi.max(l))
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rect(cx: f64, cy: f64, h: f64) -> Rect {
        Rect {
            cx,
            cy,
            heading_rad: h,
            half_length_m: 2.0,
            half_width_m: 1.0,
        }
    }

    #[test]
    fn overlap_and_distance() {
        let a = rect(0.0, 0.0, 0.0);
        assert!(a.overlaps(&rect(3.9, 0.0, 0.0)));
        assert!(!a.overlaps(&rect(4.1, 0.0, 0.0)));
        assert!((a.distance(&rect(5.0, 0.0, 0.0)) - 1.0).abs() < 1e-12);
        assert!((a.distance(&rect(0.0, 3.5, 0.0)) - 1.5).abs() < 1e-12);
        // Rotated 45°: the corner reaches sqrt(5) ≈ 2.236 from the centre.
        let r = rect(4.0, 0.0, std::f64::consts::FRAC_PI_4);
        let reach = (2.0_f64.powi(2) + 1.0).sqrt();
        assert!(!a.overlaps(&rect(2.0 + reach + 0.3, 0.0, 0.6)));
        assert!(a.overlaps(&r));
        assert_eq!(a.distance(&r), 0.0);
    }
}
