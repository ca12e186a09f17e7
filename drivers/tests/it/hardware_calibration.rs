//! The calibration file: round trip through TOML, strict parsing, validation naming the field,
//! and the conversions the driver does with it (no rig constant lives in the driver).

use hsc_drivers::GripCalibration;
use hsc_drivers::hardware::{CalibrationError, HardwareCalibration};

#[test]
fn file_round_trips_and_loads() {
    let mut c = HardwareCalibration::nominal();
    c.encoder.zero_count = -1234;
    c.grip_k_h = Some(GripCalibration {
        k0_nm_per_rad: 0.05,
        k1_nm_per_rad_per_n: 0.02,
    });
    let text = c.to_toml_string();
    assert_eq!(HardwareCalibration::from_toml_str(&text, "x").ok(), Some(c));
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let p = dir.path().join("rig.toml");
    c.save(&p).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(HardwareCalibration::load(&p).ok(), Some(c));
    assert!(matches!(
        HardwareCalibration::load(&dir.path().join("missing.toml")),
        Err(CalibrationError::Io { .. })
    ));
}

#[test]
fn unknown_keys_and_bad_values_are_refused_by_name() {
    let good = HardwareCalibration::nominal().to_toml_string();
    let typo = good.replace("counts_per_rev", "counts_per_revv");
    let e = HardwareCalibration::from_toml_str(&typo, "rig.toml")
        .err()
        .map(|e| e.to_string());
    assert!(
        e.as_deref()
            .is_some_and(|e| e.starts_with("rig.toml") && e.contains("counts_per_revv")),
        "{e:?}"
    );
    for (from, to, field) in [
        (
            "direction = 1\nzero_count",
            "direction = 2\nzero_count",
            "encoder.direction",
        ),
        (
            "torque_constant_nm_per_a = 0.1",
            "torque_constant_nm_per_a = 0.0",
            "motor.torque_constant_nm_per_a",
        ),
        (
            "counts_per_rev = 10000",
            "counts_per_rev = 2",
            "encoder.counts_per_rev",
        ),
        (
            "newtons_per_count = 0.05",
            "newtons_per_count = -0.05",
            "grip.newtons_per_count",
        ),
    ] {
        assert!(good.contains(from), "{from}");
        let e = HardwareCalibration::from_toml_str(&good.replace(from, to), "rig.toml").err();
        assert!(
            matches!(e, Some(CalibrationError::Invalid { field: f, .. }) if f == field),
            "{field}: {e:?}"
        );
    }
}

#[test]
fn conversions_follow_the_file() {
    let mut c = HardwareCalibration::nominal();
    assert!((c.belt_ratio() - 4.8).abs() < 1e-12);
    // 10,000 counts = one revolution.
    assert!((c.angle_rad(2500) - std::f64::consts::FRAC_PI_2).abs() < 1e-12);
    // 4.8 N·m at the wheel = 1 N·m at the motor = 10 A at 0.1 N·m/A.
    assert_eq!(c.current_ma(4.8), 10_000);
    assert!((c.wheel_torque_nm(10_000) - 4.8).abs() < 1e-12);
    assert_eq!(c.current_ma(1e9), 20_000, "clamped to the current limit");
    assert!((c.wheel_torque_limit_nm() - 9.6).abs() < 1e-12);
    c.encoder.direction = -1;
    c.encoder.zero_count = 100;
    c.motor.direction = -1;
    assert_eq!(c.counts(90), 10);
    assert_eq!(c.current_ma(4.8), -10_000);
    assert!((c.wheel_torque_nm(-10_000) - 4.8).abs() < 1e-12);
    c.grip.adc_zero = 100.0;
    c.grip.adc_max = 4095;
    assert_eq!(c.grip_n(300), Some(10.0));
    assert_eq!(c.grip_n(4095), None, "saturated");
}
