//! Stage 7: hard clip at ±`torque_max_nm`, the last word before the motor.

/// The clipped torque, N·m, and whether it was clipped.
pub fn hard_clip_nm(torque_nm: f64, torque_max_nm: f64) -> (f64, bool) {
    let clipped = torque_nm.clamp(-torque_max_nm, torque_max_nm);
    (clipped, clipped != torque_nm)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clips_symmetrically() {
        assert_eq!(hard_clip_nm(4.9, 5.0), (4.9, false));
        assert_eq!(hard_clip_nm(5.0, 5.0), (5.0, false));
        assert_eq!(hard_clip_nm(7.0, 5.0), (5.0, true));
        assert_eq!(hard_clip_nm(-1e300, 5.0), (-5.0, true));
    }
}
