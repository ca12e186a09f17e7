//! The grip-force calibration line: the human's stiffness estimated from grip force,
//! K_H = k0 + k1 * F (spec/algorithm.md section 8). The daemon uses `k_h_from_force`; the
//! simulated sensor uses the inverse to produce the force a given K_H implies.

use serde::{Deserialize, Serialize};

/// K_H = k0 + k1 * F.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GripCalibration {
    /// Stiffness at zero grip force, N*m/rad.
    pub k0_nm_per_rad: f64,
    /// Stiffness gained per newton of grip, N*m/rad per N.
    pub k1_nm_per_rad_per_n: f64,
}

impl Default for GripCalibration {
    /// 0.05 N*m/rad with a relaxed hand (the paper's low K_H) up to 1 N*m/rad at 47.5 N.
    fn default() -> Self {
        Self {
            k0_nm_per_rad: 0.05,
            k1_nm_per_rad_per_n: 0.02,
        }
    }
}

impl GripCalibration {
    /// K_H for a grip force, N*m/rad.
    pub fn k_h_from_force(&self, force_n: f64) -> f64 {
        self.k0_nm_per_rad + self.k1_nm_per_rad_per_n * force_n
    }

    /// The grip force that the line maps to `k_h_nm_per_rad`, N. Undefined (non-finite) when
    /// k1 is zero; `is_valid` rules that out.
    pub fn force_from_k_h(&self, k_h_nm_per_rad: f64) -> f64 {
        (k_h_nm_per_rad - self.k0_nm_per_rad) / self.k1_nm_per_rad_per_n
    }

    /// Both coefficients finite and the slope non-zero (so the line can be inverted).
    pub fn is_valid(&self) -> bool {
        self.k0_nm_per_rad.is_finite()
            && self.k1_nm_per_rad_per_n.is_finite()
            && self.k1_nm_per_rad_per_n != 0.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inverse_round_trips() {
        let c = GripCalibration {
            k0_nm_per_rad: 0.1,
            k1_nm_per_rad_per_n: 0.04,
        };
        assert_eq!(c.k_h_from_force(10.0), 0.1 + 0.4);
        for k in [0.05, 0.1, 0.75, 1.0, 3.0] {
            assert!((c.k_h_from_force(c.force_from_k_h(k)) - k).abs() < 1e-12);
        }
        assert!(
            !GripCalibration {
                k1_nm_per_rad_per_n: 0.0,
                ..c
            }
            .is_valid()
        );
    }
}
