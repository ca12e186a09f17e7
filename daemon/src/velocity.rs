//! Wheel rate from the quantised encoder angle: the backward difference through a first-order
//! low-pass. Pure: the tick interval is passed in.
//!
//! The filter is discretised exactly (a = 1 - exp(-dt/tau), tau = 1/(2π f_c)) so a late tick
//! (larger dt) weighs its difference correctly. At the default 30 Hz the time constant is
//! 5.3 ms: the estimate lags the true rate by about tau, and one encoder count at 1 kHz (a raw
//! step of 0.63 rad/s with 10,000 counts/rev) moves it by a·0.63 ≈ 0.11 rad/s.

use std::f64::consts::TAU;

/// First-order filtered difference.
#[derive(Debug, Clone, PartialEq)]
pub struct VelocityEstimator {
    time_constant_s: f64,
    prev_angle_rad: Option<f64>,
    rate_rad_s: f64,
}

impl VelocityEstimator {
    /// An estimator with the given cut-off, Hz (validated > 0 by the config).
    pub fn new(cutoff_hz: f64) -> Self {
        VelocityEstimator {
            time_constant_s: 1.0 / (TAU * cutoff_hz),
            prev_angle_rad: None,
            rate_rad_s: 0.0,
        }
    }

    /// Filter time constant tau, s (≈ the lag of the estimate).
    pub fn time_constant_s(&self) -> f64 {
        self.time_constant_s
    }

    /// Latest estimate, rad/s.
    pub fn rate_rad_s(&self) -> f64 {
        self.rate_rad_s
    }

    /// Forgets the history; the next sample starts again from rest.
    pub fn reset(&mut self) {
        self.prev_angle_rad = None;
        self.rate_rad_s = 0.0;
    }

    /// Feeds one angle sample taken `dt_s` after the previous one and returns the rate, rad/s.
    /// The first sample returns 0. A non-finite angle or a dt that is not positive and finite
    /// returns NaN (which the safety stage turns into a fault) and leaves the state untouched,
    /// so one bad sample does not poison the filter.
    pub fn update(&mut self, angle_rad: f64, dt_s: f64) -> f64 {
        if !angle_rad.is_finite() || !dt_s.is_finite() || dt_s <= 0.0 {
            return f64::NAN;
        }
        let Some(prev) = self.prev_angle_rad.replace(angle_rad) else {
            return self.rate_rad_s;
        };
        let raw_rad_s = (angle_rad - prev) / dt_s;
        let a = 1.0 - (-dt_s / self.time_constant_s).exp();
        self.rate_rad_s += a * (raw_rad_s - self.rate_rad_s);
        self.rate_rad_s
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const COUNTS_PER_REV: f64 = 10_000.0;
    const DT_S: f64 = 0.001;

    fn quantise(angle_rad: f64) -> f64 {
        let q = TAU / COUNTS_PER_REV;
        (angle_rad / q).floor() * q
    }

    #[test]
    fn ramp_is_tracked_after_settling() {
        // 1 rad/s ramp: 1.59 counts per tick, so the raw difference jumps between 1 and 2 counts.
        let mut est = VelocityEstimator::new(30.0);
        let mut worst: f64 = 0.0;
        let mut sum = 0.0;
        let n = 2000;
        for i in 0..n {
            let t = i as f64 * DT_S;
            let v = est.update(quantise(0.01 + 1.0 * t), DT_S);
            // After 0.1 s (≈ 19 time constants) the start-up transient is gone.
            if t >= 0.1 {
                worst = worst.max((v - 1.0).abs());
                sum += v - 1.0;
            }
        }
        let mean = sum / (n - 100) as f64;
        assert!(worst < 0.08, "ripple {worst}");
        assert!(mean.abs() < 0.005, "bias {mean}");
    }

    #[test]
    fn sine_is_tracked_within_bound_after_one_time_constant_of_lag() {
        // 0.3 rad at 1 Hz (the paper's intent scale, faster): peak rate 1.88 rad/s.
        let mut est = VelocityEstimator::new(30.0);
        let tau = est.time_constant_s();
        let w = TAU * 1.0;
        let mut worst_lagged: f64 = 0.0;
        let mut worst_unlagged: f64 = 0.0;
        for i in 0..3000 {
            let t = i as f64 * DT_S;
            let v = est.update(quantise(0.3 * (w * t).sin()), DT_S);
            if t >= 0.1 {
                // The backward difference itself lags half a tick; the low-pass lags tau.
                let lag = tau + DT_S / 2.0;
                worst_lagged = worst_lagged.max((v - 0.3 * w * (w * (t - lag)).cos()).abs());
                worst_unlagged = worst_unlagged.max((v - 0.3 * w * (w * t).cos()).abs());
            }
        }
        assert!(worst_lagged < 0.12, "error vs lagged truth {worst_lagged}");
        // Without accounting for the lag the error is larger (0.3 w^2 tau ≈ 0.06 on top).
        assert!(
            worst_unlagged > worst_lagged,
            "{worst_unlagged} vs {worst_lagged}"
        );
        assert!(worst_unlagged < 0.2, "error vs truth {worst_unlagged}");
    }

    #[test]
    fn steady_state_rate_is_exact_without_quantisation() {
        let mut est = VelocityEstimator::new(30.0);
        let mut v = 0.0;
        for i in 0..1000 {
            v = est.update(-2.0 * i as f64 * DT_S, DT_S);
        }
        assert!((v + 2.0).abs() < 1e-9, "{v}");
    }

    #[test]
    fn step_response_reaches_63_percent_after_one_time_constant() {
        let mut est = VelocityEstimator::new(30.0);
        let tau = est.time_constant_s();
        let _ = est.update(0.0, DT_S);
        // A rate step from 0 to 1 rad/s, sampled with a dt that is not a divisor of tau.
        let dt = tau / 4.0;
        let mut v = 0.0;
        for i in 1..=4 {
            v = est.update(i as f64 * dt, dt);
        }
        assert!((v - (1.0 - (-1.0f64).exp())).abs() < 1e-9, "{v}");
    }

    #[test]
    fn bad_samples_return_nan_and_do_not_poison_the_filter() {
        let mut est = VelocityEstimator::new(30.0);
        for i in 0..500 {
            let _ = est.update(i as f64 * DT_S, DT_S);
        }
        let before = est.clone();
        assert!(est.update(f64::NAN, DT_S).is_nan());
        assert!(est.update(1.0, 0.0).is_nan());
        assert!(est.update(1.0, f64::INFINITY).is_nan());
        assert_eq!(est, before);
        let v = est.update(0.5, DT_S);
        assert!((v - 1.0).abs() < 1e-9, "{v}");
        est.reset();
        assert_eq!(est.update(3.0, DT_S), 0.0);
    }
}
