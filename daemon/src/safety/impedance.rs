//! Stage 2: impedance range and rate limits, then the impedance law.
//!
//! Z_A is clamped to [0, z_max] per component, then its change from the previously rendered
//! Z_A is limited to `z_rate_max_per_s * dt`. The torque is computed here, from the limited
//! impedance: tau_A = K_A (theta_A - theta_S) + B_A (thetadot_A - thetadot_S).

use hsc_control::Impedance;

/// Holds the last rendered Z_A for the rate limit.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ImpedanceLimiter {
    prev: Option<Impedance>,
}

/// What the limiter did.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Limited {
    /// Z_A to render.
    pub z: Impedance,
    /// The request was outside [0, z_max].
    pub clamped: bool,
    /// The change was rate-limited.
    pub rate_limited: bool,
}

impl ImpedanceLimiter {
    /// Forgets the previous impedance: the next request is taken (clamped) without rate limit.
    /// Called whenever torque is disabled, since the fade-in then ramps the torque anyway.
    pub fn reset(&mut self) {
        self.prev = None;
    }

    /// Limits one request. Inputs must be finite.
    pub fn limit(
        &mut self,
        request: Impedance,
        z_max: Impedance,
        rate_per_s: Impedance,
        dt_s: f64,
    ) -> Limited {
        let b = request.b_nms_per_rad.clamp(0.0, z_max.b_nms_per_rad);
        let k = request.k_nm_per_rad.clamp(0.0, z_max.k_nm_per_rad);
        let clamped = b != request.b_nms_per_rad || k != request.k_nm_per_rad;
        let (z, rate_limited) = match self.prev {
            None => (Impedance::new(b, k), false),
            Some(p) => {
                let db = rate_per_s.b_nms_per_rad * dt_s;
                let dk = rate_per_s.k_nm_per_rad * dt_s;
                let lb = b.clamp(p.b_nms_per_rad - db, p.b_nms_per_rad + db);
                let lk = k.clamp(p.k_nm_per_rad - dk, p.k_nm_per_rad + dk);
                (Impedance::new(lb, lk), lb != b || lk != k)
            }
        };
        self.prev = Some(z);
        Limited {
            z,
            clamped,
            rate_limited,
        }
    }
}

/// tau = K (theta_ref - theta) + B (thetadot_ref - thetadot), N·m.
pub fn impedance_torque_nm(
    z: Impedance,
    theta_ref_rad: f64,
    theta_ref_rate_rad_s: f64,
    theta_rad: f64,
    rate_rad_s: f64,
) -> f64 {
    z.k_nm_per_rad * (theta_ref_rad - theta_rad)
        + z.b_nms_per_rad * (theta_ref_rate_rad_s - rate_rad_s)
}

#[cfg(test)]
mod tests {
    use super::*;

    const ZMAX: Impedance = Impedance::new(1.0, 10.0);
    const RATE: Impedance = Impedance::new(2.0, 20.0);

    #[test]
    fn range_is_clamped_to_zero_and_max() {
        let mut l = ImpedanceLimiter::default();
        let r = l.limit(Impedance::new(-0.5, 50.0), ZMAX, RATE, 0.001);
        assert_eq!(
            r,
            Limited {
                z: Impedance::new(0.0, 10.0),
                clamped: true,
                rate_limited: false
            }
        );
    }

    #[test]
    fn change_per_second_is_bounded_both_ways() {
        let mut l = ImpedanceLimiter::default();
        let _ = l.limit(Impedance::new(0.0, 0.0), ZMAX, RATE, 0.001);
        let r = l.limit(Impedance::new(1.0, 10.0), ZMAX, RATE, 0.001);
        assert!(r.rate_limited && !r.clamped);
        assert!(
            (r.z.b_nms_per_rad - 0.002).abs() < 1e-15 && (r.z.k_nm_per_rad - 0.02).abs() < 1e-15
        );
        // Ramping for 0.5 s at 20 N·m/rad/s reaches exactly 10.
        let mut z = r.z;
        for _ in 0..499 {
            z = l.limit(Impedance::new(1.0, 10.0), ZMAX, RATE, 0.001).z;
        }
        assert!((z.k_nm_per_rad - 10.0).abs() < 1e-9, "{z:?}");
        let down = l.limit(Impedance::ZERO, ZMAX, RATE, 0.001);
        assert!(down.rate_limited && (down.z.k_nm_per_rad - (z.k_nm_per_rad - 0.02)).abs() < 1e-12);
    }

    #[test]
    fn small_change_passes_and_reset_forgets() {
        let mut l = ImpedanceLimiter::default();
        let _ = l.limit(Impedance::new(0.01, 1.0), ZMAX, RATE, 0.001);
        let r = l.limit(Impedance::new(0.011, 1.01), ZMAX, RATE, 0.001);
        assert_eq!(r.z, Impedance::new(0.011, 1.01));
        assert!(!r.rate_limited);
        l.reset();
        let r = l.limit(Impedance::new(1.0, 10.0), ZMAX, RATE, 0.001);
        assert_eq!(r.z, Impedance::new(1.0, 10.0));
    }

    #[test]
    fn torque_law_matches_the_spec() {
        let z = Impedance::new(0.5, 2.0);
        // 2 (0.3 - 0.1) + 0.5 (1.0 - (-1.0)) = 0.4 + 1.0
        assert!((impedance_torque_nm(z, 0.3, 1.0, 0.1, -1.0) - 1.4).abs() < 1e-12);
    }
}
