//! Road feel τ_V: the torque the road puts on the steering wheel.
//!
//! The front tyres' lateral force acts behind the steering axis by the pneumatic trail (the
//! tyre's) plus the mechanical trail (the caster's): the self-aligning moment
//! `M_z = −F_f·(t_p + t_m)` turns the road wheels back toward straight ahead. Through the
//! steering ratio it reaches the wheel as `M_z / ratio`; a gain scales it to the rig (the
//! paper's wheel and impedances are light: K_H ≈ 1 N·m/rad), and an optional centring spring
//! and damper on the wheel angle add the feel of a power-steering rack. Everything fades with
//! the vehicle model's dynamic weight, so τ_V is exactly 0 at standstill. The sum is bounded.

use crate::vehicle::{VehicleParams, VehicleState};

/// Road-feel parameters.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct RoadFeelParams {
    /// Scale from the physical steering-wheel torque to the rig's.
    pub gain: f64,
    /// The tyres' pneumatic trail t_p, m.
    pub pneumatic_trail_m: f64,
    /// The caster's mechanical trail t_m, m.
    pub mechanical_trail_m: f64,
    /// Centring spring on the wheel angle, N·m/rad (before the gain; faded with speed).
    pub centring_nm_per_rad: f64,
    /// Damping on the wheel rate, N·m·s/rad (before the gain; faded with speed).
    pub damping_nms_per_rad: f64,
    /// Bound on |τ_V|, N·m.
    pub max_nm: f64,
}

impl Default for RoadFeelParams {
    fn default() -> Self {
        Self {
            // A 0.3 g turn of the default car gives ≈ 9 N·m of physical aligning torque at the
            // wheel; 0.05 makes that ≈ 0.4 N·m, the size of the paper's intent torques.
            gain: 0.05,
            pneumatic_trail_m: 0.03,
            mechanical_trail_m: 0.02,
            centring_nm_per_rad: 0.0,
            damping_nms_per_rad: 0.0,
            max_nm: 2.0,
        }
    }
}

impl RoadFeelParams {
    /// A parameter that is not finite or not physical, by name.
    pub fn invalid_key(&self) -> Option<&'static str> {
        [
            ("gain", self.gain),
            ("pneumatic_trail_m", self.pneumatic_trail_m),
            ("mechanical_trail_m", self.mechanical_trail_m),
            ("centring_nm_per_rad", self.centring_nm_per_rad),
            ("damping_nms_per_rad", self.damping_nms_per_rad),
            ("max_nm", self.max_nm),
        ]
        .into_iter()
        .find(|(_, v)| !(v.is_finite() && *v >= 0.0))
        .map(|(k, _)| k)
    }
}

/// τ_V on the steering wheel, N·m, positive counter-clockwise (the wheel-state convention):
/// from the vehicle's last step and the wheel's angle and rate.
pub fn road_torque_nm(
    feel: &RoadFeelParams,
    vehicle: &VehicleParams,
    state: &VehicleState,
    wheel_angle_rad: f64,
    wheel_rate_rad_s: f64,
) -> f64 {
    let aligning_nm = -state.front_lateral_force_n
        * (feel.pneumatic_trail_m + feel.mechanical_trail_m)
        / vehicle.steering_ratio;
    let w = vehicle.dynamic_weight(state.speed_m_s);
    let rack_nm = -w
        * (feel.centring_nm_per_rad * wheel_angle_rad
            + feel.damping_nms_per_rad * wheel_rate_rad_s);
    let tau = feel.gain * (aligning_nm + rack_nm);
    if tau.is_finite() {
        tau.clamp(-feel.max_nm, feel.max_nm)
    } else {
        0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vehicle::step;

    fn steady(u: f64, wheel: f64) -> (VehicleParams, VehicleState) {
        let p = VehicleParams::default();
        let mut s = VehicleState::at(0.0, 0.0, 0.0, u);
        for _ in 0..5000 {
            s = step(&p, &s, wheel, u, 1e-3);
        }
        (p, s)
    }

    #[test]
    fn self_centring_in_a_steady_turn() {
        let feel = RoadFeelParams::default();
        for wheel in [0.3, -0.3] {
            let (p, s) = steady(20.0, wheel);
            let tau = road_torque_nm(&feel, &p, &s, wheel, 0.0);
            assert!(
                tau * wheel < 0.0,
                "τ_V {tau} must oppose the wheel angle {wheel}"
            );
            // The closed form: front force from the steady lateral acceleration.
            let a_y = 20.0 * s.yaw_rate_rad_s;
            let f_f = p.mass_kg * p.cg_to_rear_m / p.wheelbase_m() * a_y;
            let expect = -feel.gain * f_f * 0.05 / p.steering_ratio;
            assert!(
                (tau - expect).abs() < 1e-3 * expect.abs(),
                "{tau} vs {expect}"
            );
        }
    }

    #[test]
    fn zero_at_standstill_even_with_a_centring_spring() {
        let feel = RoadFeelParams {
            centring_nm_per_rad: 3.0,
            damping_nms_per_rad: 0.5,
            ..RoadFeelParams::default()
        };
        let (p, s) = steady(0.0, 1.0);
        assert_eq!(road_torque_nm(&feel, &p, &s, 1.0, 2.0), 0.0);
        let (p, s) = steady(10.0, 0.0);
        assert!(
            road_torque_nm(&feel, &p, &s, 0.2, 0.0) < 0.0,
            "spring centres at speed"
        );
    }

    #[test]
    fn bounded() {
        let feel = RoadFeelParams {
            gain: 100.0,
            max_nm: 1.5,
            ..RoadFeelParams::default()
        };
        let (p, s) = steady(30.0, 1.0);
        assert_eq!(road_torque_nm(&feel, &p, &s, 1.0, 0.0), -1.5);
    }
}
