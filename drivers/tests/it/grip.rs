//! The simulated grip-force sensor: F = (K_H - k0) / k1 plus seeded Gaussian noise.

use hsc_control::Impedance;
use hsc_drivers::{DriverSet, GripCalibration, GripForce, SimConfig, SimRig};

fn rig_with(noise_std_n: f64, seed: u64) -> SimRig {
    let mut cfg = SimConfig::default();
    cfg.grip.noise_std_n = noise_std_n;
    cfg.grip.calibration = GripCalibration {
        k0_nm_per_rad: 0.05,
        k1_nm_per_rad_per_n: 0.02,
    };
    cfg.seed = seed;
    SimRig::new(&cfg).expect("valid sim config")
}

#[test]
fn zero_noise_force_inverts_the_calibration_line() {
    let mut rig = rig_with(0.0, 1);
    // The initial K_H (1.0) is visible before any target is set.
    assert!((rig.grip().read_n().unwrap() - (1.0 - 0.05) / 0.02).abs() < 1e-12);
    for k_h in [0.05, 0.1, 0.75, 1.0, 2.5] {
        rig.set_human_target(0.0, 0.0, Impedance::new(0.01, k_h))
            .unwrap();
        let f = rig.grip().read_n().unwrap();
        assert!((f - (k_h - 0.05) / 0.02).abs() < 1e-12, "K_H {k_h}: F {f}");
        let back = rig.grip_ref().calibration().k_h_from_force(f);
        assert!((back - k_h).abs() < 1e-12, "K_H {k_h} came back as {back}");
    }
}

#[test]
fn noise_is_gaussian_with_the_configured_sigma() {
    let mut rig = rig_with(0.5, 42);
    rig.set_human_target(0.0, 0.0, Impedance::new(0.01, 0.75))
        .unwrap();
    let truth = (0.75 - 0.05) / 0.02; // 35 N, far from both rails
    let n = 20_000;
    let xs: Vec<f64> = (0..n)
        .map(|_| rig.grip().read_n().unwrap() - truth)
        .collect();
    let mean = xs.iter().sum::<f64>() / n as f64;
    let var = xs.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    let sd = var.sqrt();
    // Standard error of the mean 0.5/sqrt(20000) = 0.0035; of the sd about 0.0025.
    assert!(mean.abs() < 0.015, "mean {mean}");
    assert!((sd - 0.5).abs() < 0.015, "sd {sd}");
    let within_1sd = xs.iter().filter(|x| x.abs() < 0.5).count() as f64 / n as f64;
    assert!(
        (within_1sd - 0.6827).abs() < 0.015,
        "P(|x|<sd) = {within_1sd}"
    );
    let skew = xs.iter().map(|x| ((x - mean) / sd).powi(3)).sum::<f64>() / n as f64;
    assert!(skew.abs() < 0.1, "skew {skew}");
}

#[test]
fn same_seed_same_noise_other_seed_other_noise() {
    let draw = |seed| {
        let mut rig = rig_with(0.5, seed);
        (0..100)
            .map(|_| rig.grip().read_n().unwrap())
            .collect::<Vec<_>>()
    };
    assert_eq!(draw(7), draw(7));
    assert_ne!(draw(7), draw(8));
}

#[test]
fn readings_saturate_to_the_sensor_range() {
    let mut rig = rig_with(0.0, 0);
    rig.set_human_target(0.0, 0.0, Impedance::new(0.0, 0.0))
        .unwrap(); // K_H below k0: a negative force a load cell cannot show
    assert_eq!(rig.grip().read_n().unwrap(), 0.0);
    rig.set_human_target(0.0, 0.0, Impedance::new(0.0, 100.0))
        .unwrap();
    assert_eq!(rig.grip().read_n().unwrap(), 200.0);
}
