//! Segment geometry: straights, arcs, clothoids and lane changes, chained from a start pose and
//! sampled at even arc length with analytic heading and curvature.
//!
//! Arcs are closed form. A clothoid's heading is closed form (curvature linear in s), its
//! position the Fresnel-type integral of (cos θ, sin θ), done by 5-point Gauss–Legendre over
//! knots 1 m apart (error far below a micrometre for road curvatures). A lane change is the
//! quintic `q(u) = d·(10t³ − 15t⁴ + 6t⁵)`, t = u/L, laid sideways over the longitudinal distance
//! u: zero slope and zero curvature at both ends, so it joins straights without a kink or a
//! curvature jump; its heading is θ₀ + atan q′ and curvature q″/(1 + q′²)^{3/2}, and its arc
//! length (what the track's s counts) comes from Gauss–Legendre too, inverted by Newton's method.

use crate::track::CentrePoint;

/// A pose on the plane: position, m, and heading, rad (unwrapped).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct Pose {
    pub x_m: f64,
    pub y_m: f64,
    pub heading_rad: f64,
}

/// One validated segment.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) enum Shape {
    Straight {
        length_m: f64,
    },
    /// Signed curvature (positive left) and arc length.
    Arc {
        curvature_1_m: f64,
        length_m: f64,
    },
    Clothoid {
        length_m: f64,
        from_1_m: f64,
        to_1_m: f64,
    },
    LaneChange {
        length_m: f64,
        offset_m: f64,
    },
}

/// 5-point Gauss–Legendre nodes and weights on [−1, 1].
const GL5: [(f64, f64); 5] = [
    (0.0, 0.568_888_888_888_888_9),
    (-0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
    (0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
    (-0.906_179_845_938_664, 0.236_926_885_056_189_1),
    (0.906_179_845_938_664, 0.236_926_885_056_189_1),
];

/// ∫ f over [a, b] by one 5-point Gauss–Legendre panel.
fn gl5<const N: usize>(a: f64, b: f64, f: impl Fn(f64) -> [f64; N]) -> [f64; N] {
    let (mid, half) = ((a + b) / 2.0, (b - a) / 2.0);
    let mut acc = [0.0; N];
    for (node, w) in GL5 {
        let v = f(mid + half * node);
        for (a, v) in acc.iter_mut().zip(v) {
            *a += w * half * v;
        }
    }
    acc
}

/// Knot spacing of the quadrature tables, m.
const KNOT_M: f64 = 1.0;

/// A segment placed at its start pose, ready to evaluate at local arc length.
#[derive(Debug, Clone)]
pub(crate) struct Piece {
    shape: Shape,
    start: Pose,
    /// Arc length, m.
    length_m: f64,
    /// Clothoid: local (x, y) at knots s = j·KNOT_M (and the end). Lane change: arc length at
    /// knots u = j·KNOT_M.
    table: Vec<[f64; 2]>,
}

impl Piece {
    pub(crate) fn new(shape: Shape, start: Pose) -> Self {
        let mut piece = Self {
            shape,
            start,
            length_m: 0.0,
            table: Vec::new(),
        };
        match shape {
            Shape::Straight { length_m } | Shape::Arc { length_m, .. } => {
                piece.length_m = length_m;
            }
            Shape::Clothoid { length_m, .. } => {
                piece.length_m = length_m;
                piece.table = piece.knot_table(length_m, |p, s| p.clothoid_local_derivs(s));
            }
            Shape::LaneChange { length_m, .. } => {
                piece.table = piece.knot_table(length_m, |p, u| {
                    let (_, dq, _) = p.lane_change_q(u);
                    [(1.0 + dq * dq).sqrt(), 0.0]
                });
                piece.length_m = piece.table.last().map_or(length_m, |v| v[0]);
            }
        }
        piece
    }

    /// Cumulative integrals of `f` at knots 0, KNOT_M, 2·KNOT_M, ..., `span`.
    fn knot_table(&self, span: f64, f: impl Fn(&Self, f64) -> [f64; 2]) -> Vec<[f64; 2]> {
        let knots = (span / KNOT_M).ceil().max(1.0) as usize;
        let mut table = Vec::with_capacity(knots + 1);
        let mut acc = [0.0, 0.0];
        table.push(acc);
        for j in 0..knots {
            let a = j as f64 * KNOT_M;
            let b = ((j + 1) as f64 * KNOT_M).min(span);
            let d = gl5(a, b, |s| f(self, s));
            acc = [acc[0] + d[0], acc[1] + d[1]];
            table.push(acc);
        }
        table
    }

    /// Arc length, m.
    pub(crate) fn length_m(&self) -> f64 {
        self.length_m
    }

    /// The pose at the end.
    pub(crate) fn end(&self) -> Pose {
        let p = self.eval(self.length_m);
        Pose {
            x_m: p.x_m,
            y_m: p.y_m,
            heading_rad: p.heading_rad,
        }
    }

    /// Clothoid heading relative to the start, rad, at local s.
    fn clothoid_turn(&self, s: f64) -> f64 {
        match self.shape {
            Shape::Clothoid {
                length_m,
                from_1_m,
                to_1_m,
            } => from_1_m * s + (to_1_m - from_1_m) * s * s / (2.0 * length_m),
            _ => 0.0,
        }
    }

    /// d(x, y)/ds of a clothoid in its start frame.
    fn clothoid_local_derivs(&self, s: f64) -> [f64; 2] {
        let (sin, cos) = self.clothoid_turn(s).sin_cos();
        [cos, sin]
    }

    /// The lane change's lateral offset q, slope q′ and q″ at longitudinal distance u.
    fn lane_change_q(&self, u: f64) -> (f64, f64, f64) {
        match self.shape {
            Shape::LaneChange { length_m, offset_m } => {
                let t = (u / length_m).clamp(0.0, 1.0);
                let (t2, t3) = (t * t, t * t * t);
                let q = offset_m * (10.0 * t3 - 15.0 * t2 * t2 + 6.0 * t3 * t2);
                let dq = offset_m * (30.0 * t2 - 60.0 * t3 + 30.0 * t2 * t2) / length_m;
                let ddq = offset_m * (60.0 * t - 180.0 * t2 + 120.0 * t3) / (length_m * length_m);
                (q, dq, ddq)
            }
            _ => (0.0, 0.0, 0.0),
        }
    }

    /// Arc length of a lane change from its start to longitudinal distance u.
    fn lane_change_arc(&self, u: f64) -> f64 {
        let j = ((u / KNOT_M).floor().max(0.0) as usize).min(self.table.len().saturating_sub(1));
        let a = j as f64 * KNOT_M;
        let base = self.table.get(j).map_or(0.0, |v| v[0]);
        base + gl5(a, u, |v| {
            let (_, dq, _) = self.lane_change_q(v);
            [(1.0 + dq * dq).sqrt()]
        })[0]
    }

    /// The centreline at local arc length `s_m` ∈ [0, length].
    pub(crate) fn eval(&self, s_m: f64) -> CentrePoint {
        let Pose {
            x_m: x0,
            y_m: y0,
            heading_rad: h0,
        } = self.start;
        let (sin0, cos0) = h0.sin_cos();
        match self.shape {
            Shape::Straight { .. } => CentrePoint {
                x_m: x0 + s_m * cos0,
                y_m: y0 + s_m * sin0,
                heading_rad: h0,
                curvature_1_m: 0.0,
            },
            Shape::Arc { curvature_1_m, .. } => {
                let k = curvature_1_m;
                let h = h0 + k * s_m;
                CentrePoint {
                    x_m: x0 + (h.sin() - sin0) / k,
                    y_m: y0 - (h.cos() - cos0) / k,
                    heading_rad: h,
                    curvature_1_m: k,
                }
            }
            Shape::Clothoid {
                length_m,
                from_1_m,
                to_1_m,
            } => {
                let j = ((s_m / KNOT_M).floor().max(0.0) as usize)
                    .min(self.table.len().saturating_sub(1));
                let a = j as f64 * KNOT_M;
                let base = self.table.get(j).copied().unwrap_or([0.0, 0.0]);
                let d = gl5(a, s_m, |s| self.clothoid_local_derivs(s));
                let (lx, ly) = (base[0] + d[0], base[1] + d[1]);
                CentrePoint {
                    x_m: x0 + lx * cos0 - ly * sin0,
                    y_m: y0 + lx * sin0 + ly * cos0,
                    heading_rad: h0 + self.clothoid_turn(s_m),
                    curvature_1_m: from_1_m + (to_1_m - from_1_m) * s_m / length_m,
                }
            }
            Shape::LaneChange { length_m, .. } => {
                let u = self.lane_change_u(s_m, length_m);
                let (q, dq, ddq) = self.lane_change_q(u);
                CentrePoint {
                    x_m: x0 + u * cos0 - q * sin0,
                    y_m: y0 + u * sin0 + q * cos0,
                    heading_rad: h0 + dq.atan(),
                    curvature_1_m: ddq / (1.0 + dq * dq).powf(1.5),
                }
            }
        }
    }

    /// The longitudinal distance u at which a lane change's arc length is `s_m` (Newton on
    /// s(u), ds/du = √(1 + q′²) ≥ 1, so it converges in a few steps from u = s).
    fn lane_change_u(&self, s_m: f64, length_m: f64) -> f64 {
        if s_m >= self.length_m {
            return length_m;
        }
        let mut u = s_m.clamp(0.0, length_m);
        for _ in 0..8 {
            let (_, dq, _) = self.lane_change_q(u);
            let step = (self.lane_change_arc(u) - s_m) / (1.0 + dq * dq).sqrt();
            u = (u - step).clamp(0.0, length_m);
            if step.abs() < 1e-12 {
                break;
            }
        }
        u
    }
}

/// Chains `shapes` from `start`: the pieces and the end pose.
pub(crate) fn chain(shapes: &[Shape], start: Pose) -> (Vec<Piece>, Pose) {
    let mut pose = start;
    let pieces = shapes
        .iter()
        .map(|&shape| {
            let piece = Piece::new(shape, pose);
            pose = piece.end();
            piece
        })
        .collect();
    (pieces, pose)
}

/// Samples the chained pieces at `count` even steps of `step_m` from s = 0 (the caller picks
/// count and step; a closed track leaves out the end, which is the start).
pub(crate) fn sample(pieces: &[Piece], count: usize, step_m: f64) -> Vec<CentrePoint> {
    let mut out = Vec::with_capacity(count);
    let mut i = 0;
    let mut piece_start = 0.0;
    for k in 0..count {
        let s = k as f64 * step_m;
        // Advance to the piece holding s (the last one takes any rounding overshoot).
        while i + 1 < pieces.len() && s >= piece_start + pieces[i].length_m() {
            piece_start += pieces[i].length_m();
            i += 1;
        }
        let local = (s - piece_start).clamp(0.0, pieces[i].length_m());
        out.push(pieces[i].eval(local));
    }
    out
}
