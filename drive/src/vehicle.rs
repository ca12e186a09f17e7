//! The vehicle: a linear single-track (bicycle) model, blended into a kinematic one below
//! walking speed.
//!
//! States: pose (x, y, heading ψ) on the plane, lateral velocity v_y and yaw rate r at the
//! centre of gravity; the longitudinal speed u is an input (constant, or from a profile along
//! the track). The road-wheel angle δ is the steering-wheel angle over the steering ratio.
//!
//! Dynamic model (small angles, linear tyres, no load transfer):
//!
//! ```text
//! α_f = δ − (v_y + a·r)/u          α_r = −(v_y − b·r)/u
//! F_f = C_f·α_f                    F_r = C_r·α_r
//! m (v̇_y + u·r) = F_f + F_r        I_z ṙ = a·F_f − b·F_r
//! ```
//!
//! whose steady state is r = u·δ/(L + K_us·u²), K_us = m·b/(L·C_f) − m·a/(L·C_r) (the
//! understeer gradient, rad per m/s²). Below `blend_low_m_s` the model is kinematic (r =
//! u·tan δ/L, no tyre slip: the dynamic model's 1/u terms make it stiff and meaningless there);
//! between `blend_low_m_s` and `blend_high_m_s` the two are mixed smoothly. Each step is one
//! classical RK4 step of the dynamic states, time passed in.

use crate::track::wrap_angle;

/// Vehicle parameters; defaults are a mid-size passenger car.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct VehicleParams {
    /// Mass m.
    pub mass_kg: f64,
    /// Yaw moment of inertia about the centre of gravity.
    pub yaw_inertia_kgm2: f64,
    /// Centre of gravity to front axle.
    pub cg_to_front_m: f64,
    /// Centre of gravity to rear axle.
    pub cg_to_rear_m: f64,
    /// Front axle cornering stiffness (both tyres), N/rad.
    pub cornering_front_n_per_rad: f64,
    /// Rear axle cornering stiffness (both tyres), N/rad.
    pub cornering_rear_n_per_rad: f64,
    /// Steering-wheel angle per road-wheel angle.
    pub steering_ratio: f64,
    /// Vehicle footprint (for collisions and lane departures), centred on the CG.
    pub length_m: f64,
    /// Footprint width, m.
    pub width_m: f64,
    /// Below this speed the model is purely kinematic.
    pub blend_low_m_s: f64,
    /// Above this speed it is purely dynamic.
    pub blend_high_m_s: f64,
}

impl Default for VehicleParams {
    fn default() -> Self {
        Self {
            mass_kg: 1500.0,
            yaw_inertia_kgm2: 2500.0,
            cg_to_front_m: 1.2,
            cg_to_rear_m: 1.5,
            cornering_front_n_per_rad: 80_000.0,
            cornering_rear_n_per_rad: 100_000.0,
            steering_ratio: 15.0,
            length_m: 4.5,
            width_m: 1.8,
            blend_low_m_s: 1.0,
            blend_high_m_s: 3.0,
        }
    }
}

/// What is wrong with a parameter set.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("vehicle.{key}: {reason}")]
pub struct ParamError {
    /// The offending key under `vehicle.`.
    pub key: &'static str,
    /// What is wrong with its value.
    pub reason: String,
}

impl VehicleParams {
    /// Wheelbase L = a + b.
    pub fn wheelbase_m(&self) -> f64 {
        self.cg_to_front_m + self.cg_to_rear_m
    }

    /// Understeer gradient K_us, rad/(m/s²): positive understeers.
    pub fn understeer_gradient(&self) -> f64 {
        let l = self.wheelbase_m();
        self.mass_kg * self.cg_to_rear_m / (l * self.cornering_front_n_per_rad)
            - self.mass_kg * self.cg_to_front_m / (l * self.cornering_rear_n_per_rad)
    }

    /// Steady-state yaw rate at speed `u` and road-wheel angle `delta`, the closed form
    /// r = u·δ/(L + K_us·u²) (dynamic) or u·tan δ/L (kinematic limit, u → 0).
    pub fn steady_yaw_rate(&self, u_m_s: f64, delta_rad: f64) -> f64 {
        u_m_s * delta_rad / (self.wheelbase_m() + self.understeer_gradient() * u_m_s * u_m_s)
    }

    /// Road-wheel angle that holds a path of curvature `kappa` at speed `u` in steady state
    /// (dynamic model): δ = (L + K_us·u²)·κ. The planners' feedforward.
    pub fn steady_delta_for_curvature(&self, u_m_s: f64, kappa_1_m: f64) -> f64 {
        (self.wheelbase_m() + self.understeer_gradient() * u_m_s * u_m_s) * kappa_1_m
    }

    /// Checks every field is finite and physical.
    pub fn validate(&self) -> Result<(), ParamError> {
        let positive = [
            ("mass_kg", self.mass_kg),
            ("yaw_inertia_kgm2", self.yaw_inertia_kgm2),
            ("cg_to_front_m", self.cg_to_front_m),
            ("cg_to_rear_m", self.cg_to_rear_m),
            ("cornering_front_n_per_rad", self.cornering_front_n_per_rad),
            ("cornering_rear_n_per_rad", self.cornering_rear_n_per_rad),
            ("steering_ratio", self.steering_ratio),
            ("length_m", self.length_m),
            ("width_m", self.width_m),
            ("blend_high_m_s", self.blend_high_m_s),
        ];
        for (key, v) in positive {
            if !(v.is_finite() && v > 0.0) {
                return Err(ParamError {
                    key,
                    reason: format!("must be a positive number, got {v}"),
                });
            }
        }
        if !(self.blend_low_m_s.is_finite()
            && self.blend_low_m_s >= 0.0
            && self.blend_low_m_s < self.blend_high_m_s)
        {
            return Err(ParamError {
                key: "blend_low_m_s",
                reason: format!(
                    "must be in [0, blend_high_m_s = {}), got {}",
                    self.blend_high_m_s, self.blend_low_m_s
                ),
            });
        }
        Ok(())
    }

    /// Weight of the dynamic model at speed `u`: 0 below the blend band, 1 above, smoothstep
    /// between.
    /// How much of the dynamic (tyre) model applies at speed `u_m_s`: 0 below
    /// `blend_low_m_s` (kinematic), 1 above `blend_high_m_s`, a smoothstep between.
    pub fn dynamic_weight(&self, u_m_s: f64) -> f64 {
        let t = ((u_m_s.abs() - self.blend_low_m_s) / (self.blend_high_m_s - self.blend_low_m_s))
            .clamp(0.0, 1.0);
        t * t * (3.0 - 2.0 * t)
    }
}

/// The vehicle's state.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct VehicleState {
    /// Position, world x, m.
    pub x_m: f64,
    /// Position, world y, m.
    pub y_m: f64,
    /// Wrapped to (−π, π].
    pub heading_rad: f64,
    /// Longitudinal speed u (the input of the last step).
    pub speed_m_s: f64,
    /// Lateral velocity at the CG, body frame, left positive.
    pub lateral_velocity_m_s: f64,
    /// Yaw rate r, rad/s, counter-clockwise positive.
    pub yaw_rate_rad_s: f64,
    /// Road-wheel angle δ of the last step.
    pub road_wheel_angle_rad: f64,
    /// Front axle lateral force of the last step (tyre frame), N; what the road feel reads.
    pub front_lateral_force_n: f64,
}

impl VehicleState {
    /// At rest (or moving at `speed_m_s` straight ahead) at a pose.
    pub fn at(x_m: f64, y_m: f64, heading_rad: f64, speed_m_s: f64) -> Self {
        Self {
            x_m,
            y_m,
            heading_rad: wrap_angle(heading_rad),
            speed_m_s,
            ..Self::default()
        }
    }
}

/// Derivatives of the dynamic states (v_y, r) and the front lateral force.
fn dynamic_rates(p: &VehicleParams, u: f64, delta: f64, vy: f64, r: f64) -> (f64, f64, f64) {
    let (a, b) = (p.cg_to_front_m, p.cg_to_rear_m);
    let alpha_f = delta - (vy + a * r) / u;
    let alpha_r = -(vy - b * r) / u;
    let f_f = p.cornering_front_n_per_rad * alpha_f;
    let f_r = p.cornering_rear_n_per_rad * alpha_r;
    let vy_dot = (f_f + f_r) / p.mass_kg - u * r;
    let r_dot = (a * f_f - b * f_r) / p.yaw_inertia_kgm2;
    (vy_dot, r_dot, f_f)
}

/// Kinematic bicycle at the CG: yaw rate u·tan δ/L and the side-slip velocity u·tan β,
/// tan β = b·tan δ/L.
fn kinematic(p: &VehicleParams, u: f64, delta: f64) -> (f64, f64) {
    let l = p.wheelbase_m();
    let tan_d = delta.tan();
    (u * p.cg_to_rear_m * tan_d / l, u * tan_d / l)
}

/// Advances `s` by `dt_s` with longitudinal speed `u_m_s` and steering-wheel angle
/// `wheel_angle_rad` (held over the step). Allocation-free, a few hundred flops.
pub fn step(
    p: &VehicleParams,
    s: &VehicleState,
    wheel_angle_rad: f64,
    u_m_s: f64,
    dt_s: f64,
) -> VehicleState {
    let delta = wheel_angle_rad / p.steering_ratio;
    let w = p.dynamic_weight(u_m_s);
    let (vy_kin, r_kin) = kinematic(p, u_m_s, delta);

    // Dynamic states: RK4 where the dynamic model has weight, else the kinematic values.
    let (mut vy, mut r, mut f_f) = (vy_kin, r_kin, 0.0);
    if w > 0.0 {
        let f = |vy: f64, r: f64| dynamic_rates(p, u_m_s, delta, vy, r);
        let (vy0, r0) = (s.lateral_velocity_m_s, s.yaw_rate_rad_s);
        let k1 = f(vy0, r0);
        let k2 = f(vy0 + 0.5 * dt_s * k1.0, r0 + 0.5 * dt_s * k1.1);
        let k3 = f(vy0 + 0.5 * dt_s * k2.0, r0 + 0.5 * dt_s * k2.1);
        let k4 = f(vy0 + dt_s * k3.0, r0 + dt_s * k3.1);
        let vy_dyn = vy0 + dt_s / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0);
        let r_dyn = r0 + dt_s / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1);
        vy = w * vy_dyn + (1.0 - w) * vy_kin;
        r = w * r_dyn + (1.0 - w) * r_kin;
        // Tyre force at the end of the step (what the wheel feels now), faded with the model.
        f_f = w * dynamic_rates(p, u_m_s, delta, vy, r).2;
    }

    // Pose: trapezoidal on heading, the body velocities rotated at the mid heading.
    let psi0 = s.heading_rad;
    let r_mean = 0.5 * (s.yaw_rate_rad_s + r);
    let psi_mid = psi0 + 0.5 * dt_s * r_mean;
    let vy_mid = 0.5 * (s.lateral_velocity_m_s + vy);
    let (sin, cos) = psi_mid.sin_cos();
    VehicleState {
        x_m: s.x_m + dt_s * (u_m_s * cos - vy_mid * sin),
        y_m: s.y_m + dt_s * (u_m_s * sin + vy_mid * cos),
        heading_rad: wrap_angle(psi0 + dt_s * r_mean),
        speed_m_s: u_m_s,
        lateral_velocity_m_s: vy,
        yaw_rate_rad_s: r,
        road_wheel_angle_rad: delta,
        front_lateral_force_n: f_f,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn settle(p: &VehicleParams, u: f64, wheel: f64, seconds: f64) -> VehicleState {
        let mut s = VehicleState::at(0.0, 0.0, 0.0, u);
        for _ in 0..(seconds * 1000.0) as usize {
            s = step(p, &s, wheel, u, 1e-3);
        }
        s
    }

    #[test]
    fn steady_cornering_matches_the_closed_form() {
        let p = VehicleParams::default();
        assert!(p.understeer_gradient() > 0.0, "the default car understeers");
        for u in [5.0, 10.0, 20.0, 30.0] {
            let wheel = 0.5; // rad at the steering wheel
            let s = settle(&p, u, wheel, 10.0);
            let expect = u * (wheel / p.steering_ratio)
                / (p.wheelbase_m() + p.understeer_gradient() * u * u);
            assert!(
                (s.yaw_rate_rad_s - expect).abs() < 1e-6 * expect.abs().max(1.0),
                "u={u}: r={} closed form {expect}",
                s.yaw_rate_rad_s
            );
            assert!((p.steady_yaw_rate(u, wheel / p.steering_ratio) - expect).abs() < 1e-12);
        }
    }

    #[test]
    fn kinematic_limit_at_walking_speed() {
        let p = VehicleParams::default();
        let u = 0.5;
        let wheel = 3.0;
        let s = settle(&p, u, wheel, 1.0);
        let delta = wheel / p.steering_ratio;
        let expect = u * delta.tan() / p.wheelbase_m();
        assert!(
            (s.yaw_rate_rad_s - expect).abs() < 1e-12,
            "{}",
            s.yaw_rate_rad_s
        );
        assert_eq!(
            s.front_lateral_force_n, 0.0,
            "no tyre force in the kinematic region"
        );
        // The blend band is continuous: the yaw rate changes smoothly with speed.
        let mut last: Option<f64> = None;
        for i in 0..=40 {
            let u = 0.5 + 0.075 * f64::from(i);
            let r = settle(&p, u, wheel, 3.0).yaw_rate_rad_s / u;
            if let Some(prev) = last {
                assert!((r - prev).abs() < 0.01, "jump at u={u}: {prev} -> {r}");
            }
            last = Some(r);
        }
    }

    #[test]
    fn a_left_steer_turns_left_and_the_circle_closes() {
        let p = VehicleParams::default();
        let u = 15.0;
        let wheel = 0.6;
        let r = p.steady_yaw_rate(u, wheel / p.steering_ratio);
        let radius = u / r;
        let mut s = settle(&p, u, wheel, 5.0);
        let start = s;
        let lap_s = std::f64::consts::TAU / r;
        for _ in 0..(lap_s * 1000.0).round() as usize {
            s = step(&p, &s, wheel, u, 1e-3);
        }
        assert!(s.yaw_rate_rad_s > 0.0);
        let gap = ((s.x_m - start.x_m).powi(2) + (s.y_m - start.y_m).powi(2)).sqrt();
        assert!(gap < 0.01 * radius, "gap {gap} m on a {radius} m circle");
    }

    #[test]
    fn validation_names_the_key() {
        let p = VehicleParams {
            steering_ratio: 0.0,
            ..VehicleParams::default()
        };
        assert_eq!(p.validate().unwrap_err().key, "steering_ratio");
        let p = VehicleParams {
            blend_low_m_s: 5.0,
            ..VehicleParams::default()
        };
        assert_eq!(p.validate().unwrap_err().key, "blend_low_m_s");
    }
}
