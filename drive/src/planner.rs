//! The path-following steering planner: both intents as previews.
//!
//! From the vehicle state and a [`Path`], the planner gives the steering-wheel angle needed at
//! each of the next Np + 1 samples at Ts (the daemon's horizon) by rolling the vehicle model
//! forward along its own plan. At each rollout substep the steering is
//!
//! ```text
//! κ_cmd = κ_path(s) − 2·e_ahead / d²        d = max(u·T_ahead, d_min)
//! e_ahead = e_lat + d·sin(e_course)          (pure pursuit's look-ahead error)
//! δ = (L + K_us·u²)·κ_cmd                    (the steady-state steering for that curvature)
//! ```
//!
//! — curvature feedforward from the path, lateral and heading (course) feedback through the
//! look-ahead point, and the understeer gradient so the feedforward is exact in a steady turn.
//! The automation runs it on its own path (keep its lane); the participant's pre-designed path
//! run through it is the controller's estimate of θ_H. Allocation-free: the caller owns the
//! output slice.

use crate::path::Path;
use crate::profile::Profile;
use crate::track::{Projection, Track, wrap_angle};
use crate::vehicle::{self, VehicleParams, VehicleState};

/// Planner tuning.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PlannerParams {
    /// Look-ahead time T_ahead of the feedback point, s.
    pub look_ahead_s: f64,
    /// Shortest look-ahead distance (low speed), m.
    pub look_ahead_min_m: f64,
    /// Rollout substep, s (Ts is split into whole substeps).
    pub substep_s: f64,
    /// Largest road-wheel angle the planner asks for, rad.
    pub max_road_wheel_rad: f64,
}

impl Default for PlannerParams {
    fn default() -> Self {
        Self {
            look_ahead_s: 0.9,
            look_ahead_min_m: 4.0,
            substep_s: 0.025,
            max_road_wheel_rad: 0.6,
        }
    }
}

impl PlannerParams {
    /// A parameter that is not finite and positive, by name.
    pub fn invalid_key(&self) -> Option<&'static str> {
        [
            ("look_ahead_s", self.look_ahead_s),
            ("look_ahead_min_m", self.look_ahead_min_m),
            ("substep_s", self.substep_s),
            ("max_road_wheel_rad", self.max_road_wheel_rad),
        ]
        .into_iter()
        .find(|(_, v)| !(v.is_finite() && *v > 0.0))
        .map(|(k, _)| k)
    }
}

/// What the planner needs of the world (borrowed; nothing is copied per call).
#[derive(Debug, Clone, Copy)]
pub struct Road<'a> {
    /// The road's geometry.
    pub track: &'a Track,
    /// The vehicle model (wheelbase, steering ratio) the command is computed for.
    pub vehicle: &'a VehicleParams,
    /// Longitudinal speed along the track, m/s.
    pub speed: &'a Profile,
}

/// Where the vehicle is relative to a path.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tracking {
    /// Lateral error, m: the vehicle's lateral position minus the path's (left positive).
    pub lateral_m: f64,
    /// Course error, rad: the velocity's direction minus the path's heading.
    pub course_rad: f64,
    /// The path's curvature at the vehicle's station, 1/m.
    pub path_curvature_1_m: f64,
    /// The vehicle's projection on the centreline (the next query's hint).
    pub projection: Projection,
}

/// The vehicle's errors relative to `path`. `hint`: the previous projection of this vehicle.
pub fn path_error(
    road: &Road<'_>,
    path: &Path,
    state: &VehicleState,
    hint: Option<&Projection>,
) -> Tracking {
    let proj = road.track.project(state.x_m, state.y_m, hint);
    let st = proj.station;
    let lat = path.lateral_at(&road.track.lanes(), road.track.wrap_s(st.s_m));
    // The offset curve: its heading turns by atan(l') and its curvature is the centreline's
    // scaled by the offset plus the profile's own.
    let scale = 1.0 - st.curvature_1_m * lat.offset_m;
    let path_heading = st.heading_rad + (lat.slope / scale).atan();
    let path_curvature_1_m = st.curvature_1_m / scale + lat.curvature_1_m;
    let beta = if state.speed_m_s > 0.1 {
        (state.lateral_velocity_m_s / state.speed_m_s).atan()
    } else {
        0.0
    };
    Tracking {
        lateral_m: proj.lateral_m - lat.offset_m,
        course_rad: wrap_angle(state.heading_rad + beta - path_heading),
        path_curvature_1_m,
        projection: proj,
    }
}

/// The steering-wheel angle the planner's law asks for now, and the projection it used.
pub fn steer(
    road: &Road<'_>,
    params: &PlannerParams,
    path: &Path,
    state: &VehicleState,
    hint: Option<&Projection>,
) -> (f64, Projection) {
    let e = path_error(road, path, state, hint);
    let u = state.speed_m_s.max(0.0);
    let d = (u * params.look_ahead_s).max(params.look_ahead_min_m);
    let e_ahead = e.lateral_m + d * e.course_rad.sin();
    let kappa_cmd = e.path_curvature_1_m - 2.0 * e_ahead / (d * d);
    let delta = road
        .vehicle
        .steady_delta_for_curvature(u, kappa_cmd)
        .clamp(-params.max_road_wheel_rad, params.max_road_wheel_rad);
    (delta * road.vehicle.steering_ratio, e.projection)
}

/// Fills `out[j]` with the planned steering-wheel angle at `j·ts_s` from now, j = 0 …
/// out.len() − 1, by rolling the vehicle model forward under the planner's own law from
/// `state`. `hint`: the vehicle's current projection (speeds up the first query).
pub fn preview(
    road: &Road<'_>,
    params: &PlannerParams,
    path: &Path,
    state: &VehicleState,
    hint: Option<&Projection>,
    ts_s: f64,
    out: &mut [f64],
) {
    let substeps = ((ts_s / params.substep_s).round() as usize).max(1);
    let h = ts_s / substeps as f64;
    let mut s = *state;
    let mut proj = hint.copied();
    let n = out.len();
    for (j, slot) in out.iter_mut().enumerate() {
        let (wheel, p) = steer(road, params, path, &s, proj.as_ref());
        *slot = wheel;
        proj = Some(p);
        if j + 1 == n {
            break;
        }
        let mut wheel_now = wheel;
        for sub in 0..substeps {
            if sub > 0 {
                let (w, p) = steer(road, params, path, &s, proj.as_ref());
                wheel_now = w;
                proj = Some(p);
            }
            let u = road
                .speed
                .at(road.track.wrap_s(proj.map_or(0.0, |p| p.station.s_m)));
            s = vehicle::step(road.vehicle, &s, wheel_now, u, h);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::track::{CentrePoint, Lanes};

    /// A straight, a clothoid into a 150 m arc, the arc, and a clothoid out, sampled every
    /// 0.5 m with analytic heading and curvature.
    fn clothoid_road() -> Track {
        let mut pts = Vec::new();
        let (mut x, mut y, mut h) = (0.0_f64, 0.0_f64, 0.0_f64);
        let ds = 0.5;
        let kappa_at = |s: f64| {
            let k = 1.0 / 150.0;
            match s {
                s if s < 100.0 => 0.0,
                s if s < 200.0 => k * (s - 100.0) / 100.0,
                s if s < 350.0 => k,
                s if s < 450.0 => k * (450.0 - s) / 100.0,
                _ => 0.0,
            }
        };
        let n = 1400;
        for i in 0..n {
            let s = i as f64 * ds;
            let k = kappa_at(s);
            pts.push(CentrePoint {
                x_m: x,
                y_m: y,
                heading_rad: h,
                curvature_1_m: k,
            });
            // Midpoint integration with fine substeps.
            for sub in 0..50 {
                let s_mid = s + (f64::from(sub) + 0.5) * ds / 50.0;
                let hm = h + 0.5 * kappa_at(s_mid) * ds / 50.0;
                x += ds / 50.0 * hm.cos();
                y += ds / 50.0 * hm.sin();
                h += kappa_at(s_mid) * ds / 50.0;
            }
        }
        Track::new(pts, false, Lanes::default()).expect("road")
    }

    #[test]
    fn the_planner_alone_keeps_a_clothoid_lane_at_20_m_s() {
        let track = clothoid_road();
        let vp = VehicleParams::default();
        let speed = Profile::Constant(20.0);
        let road = Road {
            track: &track,
            vehicle: &vp,
            speed: &speed,
        };
        let params = PlannerParams::default();
        let path = Path {
            lane: 0,
            offsets: vec![],
        };
        let lane_offset = track.lanes().centre_offset_m(0);
        let (x, y, h) = track.pose_at(0.0, lane_offset);
        let mut s = VehicleState::at(x, y, h, 20.0);
        let ts = 0.1;
        let mut plan = [0.0; 21];
        let mut proj: Option<Projection> = None;
        let (mut sum2, mut n, mut max) = (0.0, 0, 0.0_f64);
        // 30 s at 1 kHz; the plan is made every Ts and its wheel angle applied directly,
        // interpolated linearly between samples as hscd does.
        for tick in 0..30_000 {
            if tick % 100 == 0 {
                preview(&road, &params, &path, &s, proj.as_ref(), ts, &mut plan);
            }
            let frac = f64::from(tick % 100) / 100.0;
            let wheel = plan[0] + frac * (plan[1] - plan[0]);
            s = vehicle::step(&vp, &s, wheel, 20.0, 1e-3);
            let e = path_error(&road, &path, &s, proj.as_ref());
            proj = Some(e.projection);
            sum2 += e.lateral_m * e.lateral_m;
            n += 1;
            max = max.max(e.lateral_m.abs());
        }
        let rms = (sum2 / f64::from(n)).sqrt();
        eprintln!("planner alone, clothoid lane at 20 m/s: RMS {rms:.4} m, max {max:.4} m");
        assert!(rms < 0.1, "RMS lateral error {rms} m (max {max} m)");
    }

    #[test]
    fn a_vehicle_left_of_its_path_steers_right() {
        let track = clothoid_road();
        let vp = VehicleParams::default();
        let speed = Profile::Constant(15.0);
        let road = Road {
            track: &track,
            vehicle: &vp,
            speed: &speed,
        };
        let path = Path::default();
        let (x, y, h) = track.pose_at(20.0, track.lanes().centre_offset_m(0) + 1.0);
        let s = VehicleState::at(x, y, h, 15.0);
        let (wheel, _) = steer(&road, &PlannerParams::default(), &path, &s, None);
        assert!(wheel < 0.0, "{wheel}");
        let mut plan = [0.0; 21];
        preview(
            &road,
            &PlannerParams::default(),
            &path,
            &s,
            None,
            0.1,
            &mut plan,
        );
        assert_eq!(plan[0], wheel);
        // The plan brings the vehicle back: the steering returns toward straight.
        assert!(plan[20].abs() < 0.2 * wheel.abs(), "{plan:?}");
    }
}
