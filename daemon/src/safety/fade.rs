//! Stage 4: fade-in. The torque is scaled by a factor rising linearly from 0 to 1 over
//! `fade_in_s`, starting on the first tick torque is enabled after having been disabled (arming
//! from Idle, which is also the only way back after a fault ack or an E-stop reset).

/// Tracks when torque was last enabled.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct FadeIn {
    start_s: Option<f64>,
}

impl FadeIn {
    /// Torque disabled: the next enabled tick starts a new fade.
    pub fn reset(&mut self) {
        self.start_s = None;
    }

    /// Factor in 0..=1 for an enabled tick at `now_s`.
    pub fn factor(&mut self, now_s: f64, fade_in_s: f64) -> f64 {
        let start = *self.start_s.get_or_insert(now_s);
        if fade_in_s <= 0.0 {
            return 1.0;
        }
        ((now_s - start) / fade_in_s).clamp(0.0, 1.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ramps_linearly_from_zero_to_one() {
        let mut f = FadeIn::default();
        assert_eq!(f.factor(5.0, 2.0), 0.0);
        assert!((f.factor(5.5, 2.0) - 0.25).abs() < 1e-12);
        assert!((f.factor(6.0, 2.0) - 0.5).abs() < 1e-12);
        assert_eq!(f.factor(7.0, 2.0), 1.0);
        assert_eq!(f.factor(100.0, 2.0), 1.0);
    }

    #[test]
    fn reset_restarts_and_zero_duration_is_immediate() {
        let mut f = FadeIn::default();
        let _ = f.factor(0.0, 1.0);
        assert_eq!(f.factor(2.0, 1.0), 1.0);
        f.reset();
        assert_eq!(f.factor(3.0, 1.0), 0.0);
        let mut g = FadeIn::default();
        assert_eq!(g.factor(3.0, 0.0), 1.0);
    }
}
