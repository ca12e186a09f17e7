//! The track: a centreline with arc length, heading and curvature, its lanes, and the
//! closest-point query.
//!
//! Frame (ours, everywhere in `hsc-drive`): right-handed plane, x east, y north, heading
//! counter-clockwise from +x (a left turn increases it), curvature positive to the left,
//! lateral offsets positive to the left of the direction of travel.
//!
//! A track is a polyline of [`CentrePoint`]s (the builders in [`build`] produce evenly spaced
//! ones). On a closed track the last point joins the first (the *seam*) and arc length wraps;
//! on an open one queries beyond either end extend the end tangent in a straight line, so a
//! preview that runs past the finish stays defined.
//!
//! [`Track::project`] finds the closest centreline point: with the previous answer as a hint it
//! walks from there to the nearest local minimum of the distance (O(1) amortised for a vehicle
//! that moves a few points per query, and continuous: a vehicle on a hairpin keeps its own
//! branch); without one, or when the walk runs far, it asks a uniform grid over the segments
//! (exact; O(1) expected near the track, independent of its length).

pub mod build;
mod grid;

use grid::SegmentGrid;

/// One sample of the centreline.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CentrePoint {
    /// World x, m.
    pub x_m: f64,
    /// World y, m.
    pub y_m: f64,
    /// Heading of the direction of travel, rad. Stored unwrapped (continuous along the track),
    /// reported wrapped to (−π, π].
    pub heading_rad: f64,
    /// Curvature, 1/m, positive turning left.
    pub curvature_1_m: f64,
}

/// The lanes of the road, all of one width, laid out symmetrically about the centreline and
/// numbered from the right: with two lanes, lane 0 is centred at −width/2 (the right-hand lane)
/// and lane 1 at +width/2.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Lanes {
    /// Number of lanes, >= 1.
    pub count: u32,
    /// Width of each lane, m.
    pub width_m: f64,
}

impl Default for Lanes {
    fn default() -> Self {
        Self {
            count: 2,
            width_m: 3.5,
        }
    }
}

impl Lanes {
    /// Lateral offset of lane `lane`'s centre from the centreline, m (left positive).
    pub fn centre_offset_m(&self, lane: u32) -> f64 {
        (f64::from(lane) + 0.5) * self.width_m - f64::from(self.count) * self.width_m / 2.0
    }

    /// Lateral offset of the road's left (`+`) and right (`−`) edge, m: ±count·width/2.
    pub fn half_width_m(&self) -> f64 {
        f64::from(self.count) * self.width_m / 2.0
    }

    /// The lane a lateral offset lies in, or `None` off the road.
    pub fn lane_at(&self, lateral_m: f64) -> Option<u32> {
        let from_right = lateral_m + self.half_width_m();
        if !(0.0..=2.0 * self.half_width_m()).contains(&from_right) {
            return None;
        }
        Some(((from_right / self.width_m) as u32).min(self.count.saturating_sub(1)))
    }
}

/// A centreline point found by arc length or by projection.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Station {
    /// Arc length, m: in [0, length) on a closed track; on an open one it may lie outside
    /// [0, length] (the straight extension).
    pub s_m: f64,
    /// World x, m.
    pub x_m: f64,
    /// World y, m.
    pub y_m: f64,
    /// Heading of the direction of travel, rad, wrapped to (−π, π].
    pub heading_rad: f64,
    /// Curvature, 1/m, positive turning left.
    pub curvature_1_m: f64,
}

/// The answer of [`Track::project`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Projection {
    /// The closest centreline point.
    pub station: Station,
    /// Signed distance from the centreline, m, positive to the left of the direction of travel.
    pub lateral_m: f64,
    /// Segment the foot point lies on (segment i joins point i and i + 1): the hint for the
    /// next query.
    pub segment: usize,
}

/// What is wrong with a centreline.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TrackError {
    /// Fewer points than a centreline needs.
    #[error("a track needs at least {min} points, got {got}")]
    TooFewPoints {
        /// The minimum.
        min: usize,
        /// The points given.
        got: usize,
    },
    /// A point with a NaN or infinite coordinate, heading or curvature.
    #[error("point {index} is not finite")]
    NotFinite {
        /// The point's index.
        index: usize,
    },
    /// Two consecutive points at the same position.
    #[error("points {index} and {next} coincide (segments must have a length)")]
    ZeroLength {
        /// The first point's index.
        index: usize,
        /// The next one's (0 for a closed track's seam).
        next: usize,
    },
    /// The lane layout is unusable (why, as text).
    #[error("lanes: {0}")]
    Lanes(String),
}

/// A centreline with lanes. Immutable once built; all queries take `&self`.
#[derive(Debug, Clone)]
pub struct Track {
    points: Vec<CentrePoint>,
    /// Arc length at each point; `s[0] = 0`.
    s: Vec<f64>,
    length_m: f64,
    closed: bool,
    lanes: Lanes,
    grid: SegmentGrid,
}

/// Walk no farther than this from the hint before asking the grid: a hint that far off is no
/// hint.
const MAX_WALK_SEGMENTS: usize = 256;

impl Track {
    /// A track from centreline points (at least 2; 3 when closed). `closed`: the last point
    /// joins the first; do not repeat the first point at the end.
    pub fn new(points: Vec<CentrePoint>, closed: bool, lanes: Lanes) -> Result<Self, TrackError> {
        let min = if closed { 3 } else { 2 };
        if points.len() < min {
            return Err(TrackError::TooFewPoints {
                min,
                got: points.len(),
            });
        }
        if let Some(index) = points.iter().position(|p| {
            !(p.x_m.is_finite()
                && p.y_m.is_finite()
                && p.heading_rad.is_finite()
                && p.curvature_1_m.is_finite())
        }) {
            return Err(TrackError::NotFinite { index });
        }
        if !(lanes.count >= 1 && lanes.width_m.is_finite() && lanes.width_m > 0.0) {
            return Err(TrackError::Lanes(format!(
                "need at least one lane of a positive width, got {} of {} m",
                lanes.count, lanes.width_m
            )));
        }
        let n = points.len();
        let segments = if closed { n } else { n - 1 };
        let mut s = Vec::with_capacity(n);
        s.push(0.0);
        let mut length_m = 0.0;
        for i in 0..segments {
            let j = (i + 1) % n;
            let d = ((points[j].x_m - points[i].x_m).powi(2)
                + (points[j].y_m - points[i].y_m).powi(2))
            .sqrt();
            if d <= 0.0 {
                return Err(TrackError::ZeroLength { index: i, next: j });
            }
            length_m += d;
            if j != 0 {
                s.push(length_m);
            }
        }
        let grid = SegmentGrid::new(&points, closed);
        Ok(Self {
            points,
            s,
            length_m,
            closed,
            lanes,
            grid,
        })
    }

    /// A track from positions alone: heading from the chord directions, curvature from the
    /// heading's change per arc length (central differences).
    pub fn from_xy(xy: &[(f64, f64)], closed: bool, lanes: Lanes) -> Result<Self, TrackError> {
        let points = xy
            .iter()
            .map(|&(x_m, y_m)| CentrePoint {
                x_m,
                y_m,
                heading_rad: 0.0,
                curvature_1_m: 0.0,
            })
            .collect();
        let mut track = Self::new(points, closed, lanes)?;
        track.derive_heading_and_curvature();
        Ok(track)
    }

    /// Recomputes heading (unwrapped) and curvature from the positions: at each point, the
    /// turning angle between the incoming and the outgoing chord over their mean length, and
    /// the heading halfway between them. Open ends take their one chord and the neighbour's
    /// curvature.
    fn derive_heading_and_curvature(&mut self) {
        let n = self.points.len();
        let chord = |pts: &[CentrePoint], i: usize, j: usize| {
            let (a, b) = (&pts[i], &pts[j]);
            let (dx, dy) = (b.x_m - a.x_m, b.y_m - a.y_m);
            (dy.atan2(dx), (dx * dx + dy * dy).sqrt())
        };
        let mut heading = vec![0.0; n];
        let mut curvature = vec![0.0; n];
        for i in 0..n {
            let (prev, next) = self.neighbours(i);
            if prev == i {
                heading[i] = chord(&self.points, i, next).0;
            } else if next == i {
                heading[i] = chord(&self.points, prev, i).0;
            } else {
                let (h_in, l_in) = chord(&self.points, prev, i);
                let (h_out, l_out) = chord(&self.points, i, next);
                let turn = wrap_angle(h_out - h_in);
                heading[i] = h_in + turn / 2.0;
                curvature[i] = turn / (0.5 * (l_in + l_out));
            }
        }
        if !self.closed {
            curvature[0] = curvature[1.min(n - 1)];
            curvature[n - 1] = curvature[n.saturating_sub(2)];
        }
        unwrap_in_place(&mut heading);
        for (p, (h, k)) in self
            .points
            .iter_mut()
            .zip(heading.into_iter().zip(curvature))
        {
            p.heading_rad = h;
            p.curvature_1_m = k;
        }
    }

    /// Neighbour indices used for differences at point i (one-sided at open ends).
    fn neighbours(&self, i: usize) -> (usize, usize) {
        let n = self.points.len();
        if self.closed {
            ((i + n - 1) % n, (i + 1) % n)
        } else {
            (i.saturating_sub(1), (i + 1).min(n - 1))
        }
    }

    /// Replaces the curvature of every point (the builders smooth differenced curvature).
    /// `curvature_1_m` holds one value per point; extra values are ignored, missing ones leave
    /// their points as they were.
    pub(crate) fn set_curvature(&mut self, curvature_1_m: &[f64]) {
        for (p, &k) in self.points.iter_mut().zip(curvature_1_m) {
            p.curvature_1_m = k;
        }
    }

    /// Length of the centreline, m (a closed track's includes the seam segment).
    pub fn length_m(&self) -> f64 {
        self.length_m
    }

    /// Whether the track is a loop (arc length wraps at the seam) rather than open-ended
    /// (extended straight beyond both ends).
    pub fn is_closed(&self) -> bool {
        self.closed
    }

    /// The lane layout.
    pub fn lanes(&self) -> Lanes {
        self.lanes
    }

    /// The centreline samples.
    pub fn points(&self) -> &[CentrePoint] {
        &self.points
    }

    /// Arc length of sample i.
    pub fn s_of(&self, i: usize) -> f64 {
        self.s[i]
    }

    fn segment_count(&self) -> usize {
        if self.closed {
            self.points.len()
        } else {
            self.points.len() - 1
        }
    }

    /// Arc length on a closed track wrapped into [0, length); unchanged on an open one.
    pub fn wrap_s(&self, s_m: f64) -> f64 {
        if self.closed {
            s_m.rem_euclid(self.length_m)
        } else {
            s_m
        }
    }

    /// Signed arc length from `from_m` forward to `to_m`: on a closed track the shorter way
    /// round, in (−length/2, length/2].
    pub fn ds(&self, from_m: f64, to_m: f64) -> f64 {
        let d = to_m - from_m;
        if self.closed {
            let l = self.length_m;
            let w = d.rem_euclid(l);
            if w > l / 2.0 { w - l } else { w }
        } else {
            d
        }
    }

    /// The centreline at arc length `s_m` (wrapped on a closed track, the straight end
    /// extension beyond an open one's ends). Heading and curvature are interpolated linearly
    /// between samples. O(log n).
    pub fn station(&self, s_m: f64) -> Station {
        let n = self.points.len();
        let s_m = self.wrap_s(s_m);
        if !self.closed {
            if s_m <= 0.0 {
                return self.extend(0, s_m);
            }
            if s_m >= self.length_m {
                return self.extend(n - 1, s_m - self.length_m);
            }
        }
        // The segment containing s: the last sample with s[i] <= s_m.
        let i = match self.s.binary_search_by(|v| v.total_cmp(&s_m)) {
            Ok(i) => i,
            Err(i) => i - 1,
        }
        .min(self.segment_count() - 1);
        self.on_segment(i, s_m - self.s[i])
    }

    /// Straight extension from end point `i` by `along_m` (negative before the start).
    fn extend(&self, i: usize, along_m: f64) -> Station {
        let p = &self.points[i];
        let (sin, cos) = p.heading_rad.sin_cos();
        Station {
            s_m: self.s[i] + along_m,
            x_m: p.x_m + along_m * cos,
            y_m: p.y_m + along_m * sin,
            heading_rad: wrap_angle(p.heading_rad),
            curvature_1_m: 0.0,
        }
    }

    /// The point `along_m` from the start of segment i, interpolated.
    fn on_segment(&self, i: usize, along_m: f64) -> Station {
        let n = self.points.len();
        let j = (i + 1) % n;
        let (a, b) = (&self.points[i], &self.points[j]);
        let seg_len = self.segment_length(i);
        let t = (along_m / seg_len).clamp(0.0, 1.0);
        let mut hb = b.heading_rad;
        if j == 0 {
            // Across the seam the unwrapped heading jumps by the lap's turning.
            hb = a.heading_rad + wrap_angle(b.heading_rad - a.heading_rad);
        }
        Station {
            s_m: self.wrap_s(self.s[i] + t * seg_len),
            x_m: a.x_m + t * (b.x_m - a.x_m),
            y_m: a.y_m + t * (b.y_m - a.y_m),
            heading_rad: wrap_angle(a.heading_rad + t * (hb - a.heading_rad)),
            curvature_1_m: a.curvature_1_m + t * (b.curvature_1_m - a.curvature_1_m),
        }
    }

    fn segment_length(&self, i: usize) -> f64 {
        let n = self.points.len();
        if i + 1 < n {
            self.s[i + 1] - self.s[i]
        } else {
            self.length_m - self.s[i]
        }
    }

    /// The world position `lateral_m` to the left of the centreline at `s_m`, and the
    /// centreline heading there.
    pub fn pose_at(&self, s_m: f64, lateral_m: f64) -> (f64, f64, f64) {
        let st = self.station(s_m);
        let (sin, cos) = st.heading_rad.sin_cos();
        (
            st.x_m - lateral_m * sin,
            st.y_m + lateral_m * cos,
            st.heading_rad,
        )
    }

    /// Squared distance from (x, y) to segment i, and the foot point's parameter t ∈ [0, 1]
    /// (unclamped beyond the ends of an open track's first and last segments).
    fn to_segment(&self, i: usize, x: f64, y: f64) -> (f64, f64) {
        let n = self.points.len();
        let (a, b) = (&self.points[i], &self.points[(i + 1) % n]);
        let (dx, dy) = (b.x_m - a.x_m, b.y_m - a.y_m);
        let len2 = dx * dx + dy * dy;
        let mut t = ((x - a.x_m) * dx + (y - a.y_m) * dy) / len2;
        let lo = if !self.closed && i == 0 {
            f64::NEG_INFINITY
        } else {
            0.0
        };
        let hi = if !self.closed && i + 2 == n {
            f64::INFINITY
        } else {
            1.0
        };
        t = t.clamp(lo, hi);
        let (fx, fy) = (a.x_m + t * dx, a.y_m + t * dy);
        ((x - fx).powi(2) + (y - fy).powi(2), t)
    }

    /// The closest centreline point to (x, y). `hint`: the previous answer for the same moving
    /// point (walks from its segment; O(1) amortised), or `None` (the grid; O(1) expected).
    pub fn project(&self, x_m: f64, y_m: f64, hint: Option<&Projection>) -> Projection {
        let best = match hint {
            Some(h) if h.segment < self.segment_count() => match self.walk(h.segment, x_m, y_m) {
                Some(seg) => seg,
                // The walk ran out: the point moved too far for the hint to mean anything.
                None => self.grid_closest(x_m, y_m),
            },
            _ => self.grid_closest(x_m, y_m),
        };
        self.projection_on(best, x_m, y_m)
    }

    /// Steepest descent over segments from `start`: the local minimum of the distance nearest
    /// the previous answer, which keeps a moving point's station continuous (also off the
    /// road, where a grid search would cost more the farther the point is). `None` when the
    /// walk goes on for more than [`MAX_WALK_SEGMENTS`] in a direction.
    fn walk(&self, start: usize, x: f64, y: f64) -> Option<usize> {
        let m = self.segment_count();
        let step = |i: usize, fwd: bool| -> Option<usize> {
            if fwd {
                if i + 1 < m {
                    Some(i + 1)
                } else if self.closed {
                    Some(0)
                } else {
                    None
                }
            } else if i > 0 {
                Some(i - 1)
            } else if self.closed {
                Some(m - 1)
            } else {
                None
            }
        };
        let mut best = start;
        let mut best_d2 = self.to_segment(start, x, y).0;
        for fwd in [true, false] {
            let mut i = best;
            let mut walked = 0;
            while let Some(j) = step(i, fwd) {
                let d2 = self.to_segment(j, x, y).0;
                if d2 >= best_d2 {
                    break;
                }
                walked += 1;
                if walked > MAX_WALK_SEGMENTS {
                    return None;
                }
                best = j;
                best_d2 = d2;
                i = j;
            }
        }
        Some(best)
    }

    fn grid_closest(&self, x: f64, y: f64) -> usize {
        self.grid.closest(x, y, |i| self.to_segment(i, x, y).0)
    }

    fn projection_on(&self, i: usize, x: f64, y: f64) -> Projection {
        let (_, t) = self.to_segment(i, x, y);
        let seg_len = self.segment_length(i);
        let station = if !self.closed && t < 0.0 {
            self.extend(0, t * seg_len)
        } else if !self.closed && t > 1.0 {
            let n = self.points.len();
            self.extend(n - 1, (t - 1.0) * seg_len)
        } else {
            self.on_segment(i, t * seg_len)
        };
        // Lateral offset: along the segment's left normal.
        let n = self.points.len();
        let (a, b) = (&self.points[i], &self.points[(i + 1) % n]);
        let (dx, dy) = ((b.x_m - a.x_m) / seg_len, (b.y_m - a.y_m) / seg_len);
        let foot = (a.x_m + t * (b.x_m - a.x_m), a.y_m + t * (b.y_m - a.y_m));
        let lateral_m = dx * (y - foot.1) - dy * (x - foot.0);
        Projection {
            station,
            lateral_m,
            segment: i,
        }
    }
}

/// An angle wrapped to (−π, π].
pub fn wrap_angle(a: f64) -> f64 {
    use std::f64::consts::{PI, TAU};
    let w = (a + PI).rem_euclid(TAU) - PI;
    if w <= -PI { w + TAU } else { w }
}

/// Removes 2π jumps between consecutive angles.
pub fn unwrap_in_place(angles: &mut [f64]) {
    for i in 1..angles.len() {
        let d = wrap_angle(angles[i] - angles[i - 1]);
        angles[i] = angles[i - 1] + d;
    }
}

#[cfg(test)]
mod tests;
