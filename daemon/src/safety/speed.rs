//! Stage 5: speed limiter. Above `speed_max_rad_s` any torque pushing the wheel further along
//! its motion is dropped and a damping torque proportional to the excess speed is added, so the
//! motor can only brake an over-speeding wheel.

/// The limited torque, N·m, and whether the limiter acted.
pub fn speed_limit_nm(
    torque_nm: f64,
    rate_rad_s: f64,
    speed_max_rad_s: f64,
    damping_nms_per_rad: f64,
) -> (f64, bool) {
    let excess = rate_rad_s.abs() - speed_max_rad_s;
    if excess <= 0.0 {
        return (torque_nm, false);
    }
    let braking_only = if torque_nm * rate_rad_s > 0.0 {
        0.0
    } else {
        torque_nm
    };
    (
        braking_only - rate_rad_s.signum() * damping_nms_per_rad * excess,
        true,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn below_the_limit_torque_passes() {
        assert_eq!(speed_limit_nm(1.5, 9.9, 10.0, 0.5), (1.5, false));
        assert_eq!(speed_limit_nm(-1.5, -10.0, 10.0, 0.5), (-1.5, false));
    }

    #[test]
    fn above_the_limit_only_braking_remains_plus_damping() {
        // Pushing along +motion: dropped, damping -0.5*2.
        assert_eq!(speed_limit_nm(1.5, 12.0, 10.0, 0.5), (-1.0, true));
        // Already braking: kept, damping added.
        assert_eq!(speed_limit_nm(-1.5, 12.0, 10.0, 0.5), (-2.5, true));
        // Negative direction mirrors.
        assert_eq!(speed_limit_nm(-1.5, -12.0, 10.0, 0.5), (1.0, true));
    }
}
