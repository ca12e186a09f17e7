//! Property: whatever the inputs (NaN, inf, huge, ordinary), the motor torque is finite, within
//! ±torque_max, and exactly 0 unless the state is Armed/Running with no fault present.

use hsc_control::Impedance;
use hsc_daemon::config::Config;
use hsc_daemon::runtime::safety_limits;
use hsc_daemon::safety::{SafetyInput, SafetyLimits, SafetyStage};
use hsc_daemon::state::DaemonState;
use proptest::prelude::*;

/// Mostly ordinary values (so the limiters, not only the fault path, are exercised), plus every
/// kind of f64 proptest can make and the classic edge cases.
fn value(ordinary: f64) -> impl Strategy<Value = f64> {
    prop_oneof![
        6 => -ordinary..ordinary,
        2 => proptest::num::f64::ANY,
        1 => prop_oneof![
            Just(f64::NAN),
            Just(f64::INFINITY),
            Just(f64::NEG_INFINITY),
            Just(f64::MAX),
            Just(f64::MIN),
            Just(f64::MIN_POSITIVE),
            Just(0.0),
            Just(-0.0),
            Just(1e300),
        ],
    ]
}

fn age() -> impl Strategy<Value = f64> {
    prop_oneof![4 => 0.0..0.5f64, 1 => proptest::num::f64::ANY, 1 => Just(f64::INFINITY)]
}

fn state() -> impl Strategy<Value = DaemonState> {
    prop_oneof![
        1 => Just(DaemonState::Init),
        1 => Just(DaemonState::Idle),
        3 => Just(DaemonState::Armed),
        3 => Just(DaemonState::Running),
        1 => Just(DaemonState::Faulted),
        1 => Just(DaemonState::EStop),
    ]
}

/// (state, dt, B, K, theta_A, thetadot_A, theta, thetadot, intent age, encoder age, road
/// torque tau_V: the bound holds for the sum, whatever the driving world sends)
type Tick = (
    DaemonState,
    f64,
    f64,
    f64,
    f64,
    f64,
    f64,
    f64,
    f64,
    f64,
    f64,
);

fn tick() -> impl Strategy<Value = Tick> {
    (
        state(),
        prop_oneof![4 => Just(0.001), 1 => value(0.01)],
        value(2.0),
        value(20.0),
        value(5.0),
        value(20.0),
        value(5.0),
        value(20.0),
        age(),
        prop_oneof![4 => 0.0..0.005f64, 1 => age()],
        prop_oneof![3 => Just(0.0), 2 => value(100.0)],
    )
}

fn check(limits: SafetyLimits, ticks: Vec<Tick>) -> Result<(), TestCaseError> {
    let mut stage = SafetyStage::new(limits);
    let mut now_s = 0.0;
    for (state, dt_s, b, k, th_a, thd_a, th, thd, intent_age_s, encoder_age_s, road_torque_nm) in
        ticks
    {
        if dt_s.is_finite() && dt_s > 0.0 {
            now_s += dt_s;
        }
        let input = SafetyInput {
            now_s,
            dt_s,
            torque_enabled: state.torque_enabled(),
            sensors_live: state.sensors_live(),
            z_a: Impedance::new(b, k),
            theta_a_rad: th_a,
            theta_a_rate_rad_s: thd_a,
            wheel_angle_rad: th,
            wheel_rate_rad_s: thd,
            intent_age_s,
            encoder_age_s,
            road_torque_nm,
        };
        let out = stage.step(&input);
        prop_assert!(out.torque_nm.is_finite(), "{:?} -> {:?}", input, out);
        prop_assert!(
            out.torque_nm.abs() <= limits.torque_max_nm,
            "{:?} -> {:?}",
            input,
            out
        );
        if !state.torque_enabled() || !out.faults.is_empty() {
            prop_assert_eq!(out.torque_nm, 0.0, "{:?} -> {:?}", input, out);
        }
        prop_assert!(out.requested_torque_nm.is_finite());
        prop_assert!((0.0..=1.0).contains(&out.fade));
        let c = stage.counters();
        prop_assert!(c.peak_abs_torque_nm.is_finite());
    }
    Ok(())
}

proptest! {
    // New failing cases are saved beside this file (`safety_props.proptest-regressions`) and
    // replayed from there; proptest's default would put them under `tests/proptest-regressions/`
    // (the first directory up from here that has a main.rs is `tests/it/`).
    #![proptest_config(ProptestConfig {
        cases: 512,
        failure_persistence: Some(Box::new(
            proptest::test_runner::FileFailurePersistence::WithSource("proptest-regressions"),
        )),
        ..ProptestConfig::default()
    })]

    #[test]
    fn torque_is_finite_bounded_and_gated_default_limits(ticks in proptest::collection::vec(tick(), 1..64)) {
        check(safety_limits(&Config::default()), ticks)?;
    }

    #[test]
    fn torque_is_finite_bounded_and_gated_tight_limits(ticks in proptest::collection::vec(tick(), 1..64)) {
        let l = SafetyLimits {
            torque_max_nm: 0.5,
            slew_max_nm_per_s: 1e6,
            fade_in_s: 0.0,
            z_max: Impedance::new(1e6, 1e6),
            z_rate_max_per_s: Impedance::new(1e12, 1e12),
            ..safety_limits(&Config::default())
        };
        check(l, ticks)?;
    }
}
