//! The simulated motor: 72:15 belt, motor-side torque limit, enable/disable, current lag, and
//! the torque actually reaching the plant.

use hsc_control::Impedance;
use hsc_drivers::{DriverSet, Motor, SimConfig, SimRig};

/// A rig with no human on the wheel, so only the motor acts.
fn hands_off(cfg: &mut SimConfig) -> SimRig {
    cfg.human = Impedance::new(0.0, 0.0);
    SimRig::new(cfg).expect("valid sim config")
}

#[test]
fn belt_ratio_maps_wheel_torque_to_motor_torque() {
    let mut rig = hands_off(&mut SimConfig::default());
    rig.motor().enable().unwrap();
    rig.motor().set_torque_nm(10.0).unwrap();
    let m = rig.motor_ref();
    assert_eq!(m.belt_ratio(), 72.0 / 15.0);
    assert!((m.commanded_motor_torque_nm() - 10.0 * 15.0 / 72.0).abs() < 1e-15);
    assert!((m.applied_wheel_torque_nm() - 10.0).abs() < 1e-12);
    assert!(!m.is_limited());
}

#[test]
fn torque_limit_is_on_the_motor_side() {
    let mut cfg = SimConfig::default();
    let mut rig = hands_off(&mut cfg);
    rig.motor().enable().unwrap();
    // 13.75 N*m at the motor is the paper's 66 N*m at the wheel.
    for (request, applied) in [(100.0, 66.0), (-100.0, -66.0), (66.0, 66.0), (-30.0, -30.0)] {
        rig.motor().set_torque_nm(request).unwrap();
        let m = rig.motor_ref();
        assert!(
            (m.applied_wheel_torque_nm() - applied).abs() < 1e-12,
            "request {request}: applied {}",
            m.applied_wheel_torque_nm()
        );
        assert!(m.commanded_motor_torque_nm().abs() <= 13.75);
        assert_eq!(m.is_limited(), request.abs() > 66.0 + 1e-9);
        assert_eq!(m.requested_wheel_torque_nm(), request);
    }
    let mut cfg = SimConfig::default();
    cfg.motor.torque_limit_motor_nm = 1.0;
    let mut rig = hands_off(&mut cfg);
    rig.motor().enable().unwrap();
    rig.motor().set_torque_nm(10.0).unwrap();
    assert!((rig.motor_ref().applied_wheel_torque_nm() - 4.8).abs() < 1e-12);
}

#[test]
fn disabled_motor_makes_no_torque_and_enable_starts_from_zero() {
    let mut rig = hands_off(&mut SimConfig::default());
    assert!(!rig.motor_ref().is_enabled(), "motor starts disabled");
    rig.motor().set_torque_nm(5.0).unwrap();
    assert_eq!(rig.motor_ref().applied_wheel_torque_nm(), 0.0);
    rig.motor().enable().unwrap();
    assert_eq!(
        rig.motor_ref().applied_wheel_torque_nm(),
        0.0,
        "no stale torque"
    );
    rig.motor().set_torque_nm(5.0).unwrap();
    assert!((rig.motor_ref().applied_wheel_torque_nm() - 5.0).abs() < 1e-12);
    rig.motor().disable().unwrap();
    assert_eq!(rig.motor_ref().applied_wheel_torque_nm(), 0.0);
    for _ in 0..100 {
        rig.step(1e-3).unwrap();
    }
    assert_eq!(
        rig.wheel_state().rate_rad_s,
        0.0,
        "a disabled motor moved the wheel"
    );
}

#[test]
fn non_finite_command_is_rejected_and_changes_nothing() {
    let mut rig = hands_off(&mut SimConfig::default());
    rig.motor().enable().unwrap();
    rig.motor().set_torque_nm(2.0).unwrap();
    for bad in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
        let e = rig.motor().set_torque_nm(bad).unwrap_err();
        assert_eq!(
            hsc_drivers::Error::kind(&e),
            hsc_drivers::ErrorKind::OutOfRange
        );
    }
    assert!((rig.motor_ref().applied_wheel_torque_nm() - 2.0).abs() < 1e-12);
}

#[test]
fn motor_torque_reaches_the_plant() {
    // J w' = -B w + T from rest: w(t) = T/B (1 - exp(-B t / J)).
    let mut rig = hands_off(&mut SimConfig::default());
    rig.motor().enable().unwrap();
    rig.motor().set_torque_nm(0.5).unwrap();
    for _ in 0..100 {
        rig.step(1e-3).unwrap();
    }
    let (j, b, t): (f64, f64, f64) = (0.102, 0.01, 0.1);
    let expected = 0.5 / b * (1.0 - (-b * t / j).exp());
    let got = rig.wheel_state().rate_rad_s;
    assert!((got - expected).abs() < 1e-10, "{got} vs {expected}");
}

#[test]
fn current_lag_step_response_reaches_63_percent_at_tau() {
    let mut cfg = SimConfig::default();
    cfg.motor.current_lag_tau_s = 0.01;
    let mut rig = hands_off(&mut cfg);
    rig.motor().enable().unwrap();
    rig.motor().set_torque_nm(10.0).unwrap();
    assert_eq!(
        rig.motor_ref().applied_wheel_torque_nm(),
        0.0,
        "lag starts at 0"
    );
    let mut trace = Vec::new();
    for _ in 0..50 {
        rig.step(1e-3).unwrap();
        trace.push(rig.motor_ref().applied_wheel_torque_nm());
    }
    let at_tau = trace[9]; // after 10 ms
    assert!(
        (at_tau / 10.0 - (1.0 - (-1.0f64).exp())).abs() < 1e-12,
        "{at_tau}"
    );
    assert!((at_tau / 10.0 - 0.632).abs() < 1e-3);
    assert!(trace.windows(2).all(|w| w[1] > w[0]), "monotone rise");
    assert!((trace[49] / 10.0 - (1.0 - (-5.0f64).exp())).abs() < 1e-12);
    // The exponential holds whatever the substep: one 10 ms step gives the same value.
    let mut rig = hands_off(&mut cfg);
    rig.motor().enable().unwrap();
    rig.motor().set_torque_nm(10.0).unwrap();
    rig.step(0.01).unwrap();
    assert!((rig.motor_ref().applied_wheel_torque_nm() - at_tau).abs() < 1e-12);
}
