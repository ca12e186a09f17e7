//! SimConfig: serde with defaults and deny_unknown_fields, and validation.

use hsc_drivers::{Fault, FaultPlan, SimConfig, SimRig};

#[test]
fn empty_toml_is_the_default_rig() {
    let cfg: SimConfig = toml::from_str("").unwrap();
    assert_eq!(cfg, SimConfig::default());
    assert_eq!(cfg.encoder.counts_per_rev, 10_000);
    assert_eq!(cfg.motor.belt_ratio(), 4.8);
    assert_eq!(cfg.motor.torque_limit_motor_nm, 13.75);
    assert!((cfg.wheel.j_eq() - 0.102).abs() < 1e-15);
}

#[test]
fn full_toml_round_trips() {
    let text = r#"
        substep_s = 0.0005
        seed = 99
        human = { b_nms_per_rad = 0.01, k_nm_per_rad = 0.05 }
        [wheel]
        j_sw_kgm2 = 0.12
        [motor]
        torque_limit_motor_nm = 5.0
        current_lag_tau_s = 0.002
        [grip]
        noise_std_n = 0.0
        calibration = { k0_nm_per_rad = 0.0, k1_nm_per_rad_per_n = 0.01 }
        [[faults]]
        fault = "encoder_stuck"
        at_tick = 10
        duration_ticks = 5
    "#;
    let cfg: SimConfig = toml::from_str(text).unwrap();
    assert_eq!(cfg.substep_s, 0.0005);
    assert_eq!(cfg.wheel.j_sw_kgm2, 0.12);
    assert_eq!(
        cfg.wheel.b_sw_nms_per_rad, 0.01,
        "unset fields keep defaults"
    );
    assert_eq!(cfg.motor.motor_pulley_teeth, 15);
    assert_eq!(
        cfg.faults,
        FaultPlan::new().with(Fault::EncoderStuck, 10, Some(5))
    );
    let again: SimConfig = toml::from_str(&toml::to_string(&cfg).unwrap()).unwrap();
    assert_eq!(again, cfg);
    SimRig::new(&cfg).unwrap();
}

#[test]
fn unknown_keys_are_rejected_at_every_level() {
    for text in [
        "sede = 1",
        "[motor]\ntorque_limit_nm = 1.0",
        "[grip.calibration]\nk0 = 1.0",
        "[encoder]\ncpr = 4096",
    ] {
        assert!(
            toml::from_str::<SimConfig>(text).is_err(),
            "{text:?} accepted"
        );
    }
}

#[test]
fn validation_names_the_bad_field() {
    type Spoil = fn(&mut SimConfig);
    let cases: [(&str, Spoil); 8] = [
        ("substep_s", |c| c.substep_s = 0.0),
        ("wheel.j_sw_kgm2", |c| c.wheel.j_sw_kgm2 = f64::NAN),
        ("encoder.counts_per_rev", |c| c.encoder.counts_per_rev = 0),
        ("motor pulley teeth", |c| c.motor.motor_pulley_teeth = 0),
        ("motor.torque_limit_motor_nm", |c| {
            c.motor.torque_limit_motor_nm = -1.0
        }),
        ("motor.current_lag_tau_s", |c| {
            c.motor.current_lag_tau_s = -0.1
        }),
        ("grip.calibration", |c| {
            c.grip.calibration.k1_nm_per_rad_per_n = 0.0
        }),
        ("grip.noise_std_n", |c| c.grip.noise_std_n = f64::INFINITY),
    ];
    for (field, spoil) in cases {
        let mut cfg = SimConfig::default();
        spoil(&mut cfg);
        let e = SimRig::new(&cfg).unwrap_err();
        assert_eq!(e.field, field);
    }
}
