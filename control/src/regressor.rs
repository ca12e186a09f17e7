//! Regressors from sampled intents (spec §3): Theta(j) = [(th(j) - th(j-1))/Ts, th(j)].

use crate::Impedance;

/// A 1×2 regressor row [dth, th]: backward-difference rate and angle of a sampled intent.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Regressor {
    /// (th(j) - th(j-1)) / Ts.
    pub rate_rad_s: f64,
    /// th(j).
    pub angle_rad: f64,
}

impl Regressor {
    /// Theta(j) from th(j-1) and th(j).
    pub fn from_samples(prev_rad: f64, now_rad: f64, ts_s: f64) -> Self {
        Self {
            rate_rad_s: (now_rad - prev_rad) / ts_s,
            angle_rad: now_rad,
        }
    }

    /// Agent torque tau = Theta · Z = B*dth + K*th.
    pub fn torque_nm(&self, z: &Impedance) -> f64 {
        z.torque_nm(self.rate_rad_s, self.angle_rad)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn backward_difference_and_torque() {
        let r = Regressor::from_samples(0.1, 0.3, 0.1);
        assert!((r.rate_rad_s - 2.0).abs() < 1e-12);
        assert_eq!(r.angle_rad, 0.3);
        let tau = r.torque_nm(&Impedance::new(0.5, 2.0));
        assert!((tau - (0.5 * 2.0 + 2.0 * 0.3)).abs() < 1e-12);
    }
}
