//! The simulated steering-shaft encoder: 10,000 counts per revolution, exact counts at known
//! angles, symmetric for negative angles, half-count rounding.

use std::f64::consts::{PI, TAU};

use hsc_control::Impedance;
use hsc_control::plant::WheelState;
use hsc_drivers::{DriverSet, Encoder, SimConfig, SimRig};

fn reading_at(rig: &mut SimRig, angle_rad: f64) -> (i64, f64) {
    rig.set_wheel_state(WheelState {
        angle_rad,
        rate_rad_s: 0.0,
    });
    let r = rig.encoder().read().expect("encoder read");
    (r.counts, r.angle_rad)
}

#[test]
fn exact_counts_at_known_angles() {
    let mut rig = SimRig::new(&SimConfig::default()).unwrap();
    let count_rad = TAU / 10_000.0;
    let cases = [
        (0.0, 0),
        (TAU, 10_000),
        (PI, 5_000),
        (PI / 2.0, 2_500),
        (3.0 * TAU, 30_000),
        (-PI / 2.0, -2_500),
        (-TAU, -10_000),
        (-7.0 * TAU, -70_000),
        (1.0, 1_592), // 10000 / 2 pi = 1591.549...
        (-1.0, -1_592),
        (1.4 * count_rad, 1),
        (1.6 * count_rad, 2),
        (-1.4 * count_rad, -1),
        (-1.6 * count_rad, -2),
        (0.49 * count_rad, 0),
        (-0.49 * count_rad, 0),
    ];
    for (angle, counts) in cases {
        let (c, a) = reading_at(&mut rig, angle);
        assert_eq!(c, counts, "counts at {angle} rad");
        assert_eq!(a, counts as f64 * count_rad, "angle of {counts} counts");
    }
}

#[test]
fn exact_multiples_of_a_count_never_slip_to_the_count_below() {
    let mut rig = SimRig::new(&SimConfig::default()).unwrap();
    for k in (-20_000..=20_000).step_by(7) {
        let angle = k as f64 * TAU / 10_000.0;
        assert_eq!(reading_at(&mut rig, angle).0, k, "count {k}");
    }
}

#[test]
fn quantisation_error_is_at_most_half_a_count_and_odd_symmetric() {
    let mut rig = SimRig::new(&SimConfig::default()).unwrap();
    let half = TAU / 10_000.0 / 2.0;
    for i in 0..5_000 {
        let angle = -4.0 + 8.0 * (i as f64) / 5_000.0 + 1e-7;
        let (c, a) = reading_at(&mut rig, angle);
        assert!((a - angle).abs() <= half + 1e-15, "error at {angle}");
        let (c_neg, _) = reading_at(&mut rig, -angle);
        assert_eq!(c_neg, -c, "sign symmetry at {angle}");
    }
}

#[test]
fn counts_per_rev_is_configurable_and_follows_the_moving_wheel() {
    let mut cfg = SimConfig::default();
    cfg.encoder.counts_per_rev = 2_048;
    cfg.initial_angle_rad = PI;
    let mut rig = SimRig::new(&cfg).unwrap();
    assert_eq!(rig.encoder().read().unwrap().counts, 1_024);
    // The human pulls the wheel toward 0: the counts follow the true angle after each step.
    rig.set_human_target(0.0, 0.0, Impedance::new(0.01, 1.0))
        .unwrap();
    for _ in 0..200 {
        rig.step(1e-3).unwrap();
        let truth = rig.wheel_state().angle_rad;
        let r = rig.encoder().read().unwrap();
        assert_eq!(r.counts, (truth / TAU * 2_048.0).round() as i64);
    }
    assert!(rig.wheel_state().angle_rad < PI - 0.01, "the wheel moved");
}
