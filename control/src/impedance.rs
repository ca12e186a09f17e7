//! The impedance vector Z = [B, K] and the discretised impedance dynamics (spec §2).

use serde::{Deserialize, Serialize};

/// An impedance Z = [B, K], damping first.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Impedance {
    /// Damping B in N·m·s/rad.
    pub b_nms_per_rad: f64,
    /// Stiffness K in N·m/rad.
    pub k_nm_per_rad: f64,
}

impl Impedance {
    /// Zero impedance (no torque at all).
    pub const ZERO: Impedance = Impedance::new(0.0, 0.0);

    /// Z = [B, K], damping first (the order of the paper's vector).
    pub const fn new(b_nms_per_rad: f64, k_nm_per_rad: f64) -> Self {
        Self {
            b_nms_per_rad,
            k_nm_per_rad,
        }
    }

    /// Torque from a regressor Theta = [dth, th]: `B*dth + K*th`.
    pub fn torque_nm(&self, rate_rad_s: f64, angle_rad: f64) -> f64 {
        self.b_nms_per_rad * rate_rad_s + self.k_nm_per_rad * angle_rad
    }

    /// Both entries are finite (neither NaN nor infinite).
    pub fn is_finite(&self) -> bool {
        self.b_nms_per_rad.is_finite() && self.k_nm_per_rad.is_finite()
    }
}

/// Discretised impedance dynamics Z(k+1) = a~ Z(k) + b~ Gamma(k+1) (paper's backward-Euler form).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImpedanceDynamics {
    /// a~ = 1 / (1 - Ts alpha)
    pub a_tilde: f64,
    /// b~ = a~ Ts beta
    pub b_tilde: f64,
}

impl ImpedanceDynamics {
    /// Discretise Zdot = alpha Z + beta Gamma at step `ts_s`.
    /// Returns `None` when `1 - Ts alpha` or `beta` is zero (a~ or 1/b~ undefined).
    pub fn new(ts_s: f64, alpha: f64, beta: f64) -> Option<Self> {
        let den = 1.0 - ts_s * alpha;
        let a_tilde = 1.0 / den;
        let b_tilde = a_tilde * ts_s * beta;
        (den != 0.0 && b_tilde != 0.0 && a_tilde.is_finite() && b_tilde.is_finite())
            .then_some(Self { a_tilde, b_tilde })
    }

    /// Z(k+1) from Z(k) and Gamma(k+1).
    pub fn advance(&self, z: Impedance, gamma: Impedance) -> Impedance {
        Impedance::new(
            self.a_tilde * z.b_nms_per_rad + self.b_tilde * gamma.b_nms_per_rad,
            self.a_tilde * z.k_nm_per_rad + self.b_tilde * gamma.k_nm_per_rad,
        )
    }

    /// The Gamma diagnostic: Gamma(k+1) = (Z(k+1) - a~ Z(k)) / b~.
    pub fn gamma(&self, z_now: Impedance, z_next: Impedance) -> Impedance {
        Impedance::new(
            (z_next.b_nms_per_rad - self.a_tilde * z_now.b_nms_per_rad) / self.b_tilde,
            (z_next.k_nm_per_rad - self.a_tilde * z_now.k_nm_per_rad) / self.b_tilde,
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_discretisation() {
        let d = ImpedanceDynamics::new(0.1, 1.0, 1.0).unwrap();
        assert!((d.a_tilde - 1.0 / 0.9).abs() < 1e-15);
        assert!((d.b_tilde - 0.1 / 0.9).abs() < 1e-15);
    }

    #[test]
    fn gamma_inverts_advance() {
        let d = ImpedanceDynamics::new(0.1, 1.0, 1.0).unwrap();
        let z = Impedance::new(0.3, -1.2);
        let g = Impedance::new(0.7, 2.5);
        let back = d.gamma(z, d.advance(z, g));
        assert!((back.b_nms_per_rad - 0.7).abs() < 1e-12);
        assert!((back.k_nm_per_rad - 2.5).abs() < 1e-12);
    }

    #[test]
    fn singular_discretisation_rejected() {
        assert!(ImpedanceDynamics::new(0.1, 10.0, 1.0).is_none());
        assert!(ImpedanceDynamics::new(0.1, 1.0, 0.0).is_none());
    }
}
