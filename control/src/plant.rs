//! The steering-wheel plant (spec §1) and a classical RK4 integrator for it.
//!
//! `J_eq * thdd = -B_SW * thd + external_torque`, where the external torque is the sum of the
//! human's and the automation's interaction torques (and tau_V, zero in the paper). The wheel is
//! lightly damped on purpose: it rings, and that is the physics the paper models.

use serde::{Deserialize, Serialize};

/// Mechanical constants of the wheel; defaults are the paper's values.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WheelParams {
    /// Steering-wheel inertia J_SW.
    pub j_sw_kgm2: f64,
    /// Steering-column viscous damping B_SW.
    pub b_sw_nms_per_rad: f64,
    /// Inertia the human's hands add, J_H.
    pub j_h_kgm2: f64,
    /// Inertia the automation's motor adds, J_A.
    pub j_a_kgm2: f64,
}

impl Default for WheelParams {
    fn default() -> Self {
        Self {
            j_sw_kgm2: 0.1,
            b_sw_nms_per_rad: 0.01,
            j_h_kgm2: 0.001,
            j_a_kgm2: 0.001,
        }
    }
}

impl WheelParams {
    /// Equivalent inertia J_eq = J_SW + J_H + J_A.
    pub fn j_eq(&self) -> f64 {
        self.j_sw_kgm2 + self.j_h_kgm2 + self.j_a_kgm2
    }
}

/// Wheel angle and rate.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct WheelState {
    /// Wheel angle, 0 at centre.
    pub angle_rad: f64,
    /// Angular rate.
    pub rate_rad_s: f64,
}

/// Angular acceleration: `J_eq * thdd = -B_SW * thd + external_torque_nm`.
pub fn wheel_accel(p: &WheelParams, s: &WheelState, external_torque_nm: f64) -> f64 {
    (-p.b_sw_nms_per_rad * s.rate_rad_s + external_torque_nm) / p.j_eq()
}

/// One classical RK4 step of length `h_s`.
///
/// `torque_nm(t_offset_s, &state)` gives the external torque at a stage; it is called at offsets
/// 0, h/2, h/2, h (in that order) so intents can be evaluated analytically at stage times.
pub fn rk4_step(
    p: &WheelParams,
    s: &WheelState,
    h_s: f64,
    mut torque_nm: impl FnMut(f64, &WheelState) -> f64,
) -> WheelState {
    let deriv = |st: &WheelState, tau: f64| (st.rate_rad_s, wheel_accel(p, st, tau));
    let along = |k: (f64, f64), dt: f64| WheelState {
        angle_rad: s.angle_rad + dt * k.0,
        rate_rad_s: s.rate_rad_s + dt * k.1,
    };
    let k1 = deriv(s, torque_nm(0.0, s));
    let s2 = along(k1, 0.5 * h_s);
    let k2 = deriv(&s2, torque_nm(0.5 * h_s, &s2));
    let s3 = along(k2, 0.5 * h_s);
    let k3 = deriv(&s3, torque_nm(0.5 * h_s, &s3));
    let s4 = along(k3, h_s);
    let k4 = deriv(&s4, torque_nm(h_s, &s4));
    WheelState {
        angle_rad: s.angle_rad + h_s / 6.0 * (k1.0 + 2.0 * k2.0 + 2.0 * k3.0 + k4.0),
        rate_rad_s: s.rate_rad_s + h_s / 6.0 * (k1.1 + 2.0 * k2.1 + 2.0 * k3.1 + k4.1),
    }
}

/// Interaction torque one agent applies through its impedance:
/// `K (th_i - th_S) + B (thd_i - thd_S)`.
pub fn interaction_torque_nm(
    z: &crate::Impedance,
    intent_angle_rad: f64,
    intent_rate_rad_s: f64,
    s: &WheelState,
) -> f64 {
    z.k_nm_per_rad * (intent_angle_rad - s.angle_rad)
        + z.b_nms_per_rad * (intent_rate_rad_s - s.rate_rad_s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_constants() {
        let p = WheelParams::default();
        assert!((p.j_eq() - 0.102).abs() < 1e-15);
        assert_eq!(p.b_sw_nms_per_rad, 0.01);
    }

    #[test]
    fn free_decay_matches_closed_form() {
        // No external torque: thd(t) = thd0 * exp(-B/J t), th(t) = th0 + thd0 J/B (1 - exp(..)).
        let p = WheelParams::default();
        let mut s = WheelState {
            angle_rad: 0.2,
            rate_rad_s: 1.0,
        };
        let h = 1e-3;
        for _ in 0..1000 {
            s = rk4_step(&p, &s, h, |_, _| 0.0);
        }
        let tau = p.j_eq() / p.b_sw_nms_per_rad;
        let rate = (-1.0 / tau).exp();
        let angle = 0.2 + tau * (1.0 - rate);
        assert!(
            (s.rate_rad_s - rate).abs() < 1e-12,
            "{}",
            s.rate_rad_s - rate
        );
        assert!((s.angle_rad - angle).abs() < 1e-12);
    }

    #[test]
    fn spring_oscillation_is_fourth_order() {
        // Undamped spring: J thdd = -K th. Error must fall ~16x when h halves.
        let p = WheelParams {
            b_sw_nms_per_rad: 0.0,
            ..WheelParams::default()
        };
        let k = 1.0;
        let run = |h: f64| {
            let mut s = WheelState {
                angle_rad: 1.0,
                rate_rad_s: 0.0,
            };
            let n = (1.0 / h).round() as usize;
            for _ in 0..n {
                s = rk4_step(&p, &s, h, |_, st| -k * st.angle_rad);
            }
            let w = (k / p.j_eq()).sqrt();
            (s.angle_rad - w.cos()).abs()
        };
        let ratio = run(0.02) / run(0.01);
        // 4th order: ~16 (a 2nd-order scheme would give ~4); the end point mixes phase and
        // amplitude errors, so allow a wide band.
        assert!(ratio > 12.0 && ratio < 40.0, "ratio {ratio}");
    }

    #[test]
    fn stage_offsets_are_passed() {
        let p = WheelParams::default();
        let mut seen = Vec::new();
        rk4_step(&p, &WheelState::default(), 0.002, |t, _| {
            seen.push(t);
            0.0
        });
        assert_eq!(seen, vec![0.0, 0.001, 0.001, 0.002]);
    }
}
