//! Stage 6: torque slew limit, |tau - tau_prev| <= slew_max * dt, where tau_prev is the torque
//! commanded on the previous tick (0 after torque was disabled). Zeroing on a fault or an
//! E-stop bypasses this stage: stopping is never slowed down.

/// The slew-limited torque, N·m, and whether the limit acted.
pub fn slew_limit_nm(
    torque_nm: f64,
    prev_torque_nm: f64,
    slew_max_nm_per_s: f64,
    dt_s: f64,
) -> (f64, bool) {
    let max_step = slew_max_nm_per_s * dt_s;
    let limited = torque_nm.clamp(prev_torque_nm - max_step, prev_torque_nm + max_step);
    (limited, limited != torque_nm)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn small_steps_pass_large_steps_are_bounded() {
        assert_eq!(slew_limit_nm(1.1, 1.0, 200.0, 0.001), (1.1, false));
        let (t, on) = slew_limit_nm(5.0, 1.0, 200.0, 0.001);
        assert!(on && (t - 1.2).abs() < 1e-12);
        let (t, on) = slew_limit_nm(-5.0, 1.0, 200.0, 0.001);
        assert!(on && (t - 0.8).abs() < 1e-12);
    }
}
