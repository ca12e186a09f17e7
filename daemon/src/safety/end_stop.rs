//! Stage 3: soft end-stops. Beyond ±`end_stop_angle_rad` a spring pushes the wheel back,
//! with damping inside that region so the wheel does not bounce off the stop.

/// The end-stop torque to add, N·m, and whether the wheel is beyond the stop.
pub fn end_stop_torque_nm(
    angle_rad: f64,
    rate_rad_s: f64,
    stop_angle_rad: f64,
    stiffness_nm_per_rad: f64,
    damping_nms_per_rad: f64,
) -> (f64, bool) {
    let excess_rad = angle_rad.abs() - stop_angle_rad;
    if excess_rad > 0.0 {
        let spring_nm = -angle_rad.signum() * stiffness_nm_per_rad * excess_rad;
        (spring_nm - damping_nms_per_rad * rate_rad_s, true)
    } else {
        (0.0, false)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn inside_the_range_nothing_happens() {
        assert_eq!(end_stop_torque_nm(2.5, 3.0, 2.5, 10.0, 0.2), (0.0, false));
        assert_eq!(end_stop_torque_nm(-1.0, -3.0, 2.5, 10.0, 0.2), (0.0, false));
    }

    #[test]
    fn beyond_the_stop_a_spring_pushes_back_both_sides() {
        let (t, on) = end_stop_torque_nm(2.6, 0.0, 2.5, 10.0, 0.2);
        assert!(on && (t + 1.0).abs() < 1e-12, "{t}");
        let (t, on) = end_stop_torque_nm(-2.7, 0.0, 2.5, 10.0, 0.2);
        assert!(on && (t - 2.0).abs() < 1e-12, "{t}");
    }

    #[test]
    fn damping_acts_only_inside_the_region() {
        let (t, _) = end_stop_torque_nm(2.6, 1.0, 2.5, 10.0, 0.2);
        assert!((t - (-1.0 - 0.2)).abs() < 1e-12, "{t}");
    }
}
