//! Scheduled fault injection: every fault starts at its tick, lasts its duration, and the
//! device recovers (or, for the motor, waits for `enable`) afterwards.

use hsc_control::Impedance;
use hsc_drivers::{
    DriverSet, Encoder, Error, ErrorKind, Fault, FaultPlan, GripForce, Motor, SimConfig, SimRig,
};

fn rig(plan: FaultPlan) -> SimRig {
    let cfg = SimConfig {
        faults: plan,
        ..SimConfig::default()
    };
    SimRig::new(&cfg).expect("valid sim config")
}

#[test]
fn encoder_dropout_times_out_exactly_in_its_window() {
    let mut rig = rig(FaultPlan::new().with(Fault::EncoderDropout, 5, Some(3)));
    for tick in 0..12 {
        assert_eq!(rig.tick(), tick);
        let r = rig.encoder().read();
        if (5..8).contains(&tick) {
            assert_eq!(r.unwrap_err().kind(), ErrorKind::Timeout, "tick {tick}");
        } else {
            assert!(r.is_ok(), "tick {tick}: {r:?}");
        }
        rig.step(1e-3).unwrap();
    }
}

#[test]
fn fault_at_tick_zero_is_active_from_construction() {
    let mut rig = rig(FaultPlan::new().with(Fault::EncoderDropout, 0, None));
    assert!(rig.encoder().read().is_err());
    rig.step(1e-3).unwrap();
    assert!(rig.encoder().read().is_err(), "no duration: for ever");
}

#[test]
fn stuck_encoder_holds_the_counts_of_its_first_tick() {
    let mut rig = rig(FaultPlan::new().with(Fault::EncoderStuck, 50, Some(20)));
    // The human pulls the wheel to 0.5 rad, so it moves during the whole window.
    rig.set_human_target(0.5, 0.0, Impedance::new(0.01, 1.0))
        .unwrap();
    let mut stuck_at = None;
    for tick in 0..100 {
        let live = (rig.wheel_state().angle_rad / std::f64::consts::TAU * 10_000.0).round() as i64;
        let counts = rig.encoder().read().unwrap().counts;
        if (50..70).contains(&tick) {
            let first = *stuck_at.get_or_insert(live);
            assert_eq!(counts, first, "tick {tick}");
        } else {
            assert_eq!(counts, live, "tick {tick}");
        }
        rig.step(1e-3).unwrap();
    }
    let first = stuck_at.unwrap();
    let now = rig.encoder().read().unwrap().counts;
    assert!(now > first + 10, "the wheel moved on ({first} -> {now})");
}

#[test]
fn motor_fault_trips_cuts_torque_and_needs_enable_after_the_window() {
    let mut rig = rig(FaultPlan::new().with(Fault::MotorFault, 10, Some(5)));
    rig.motor().enable().unwrap();
    for tick in 0..25u64 {
        assert_eq!(rig.tick(), tick);
        let r = rig.motor().set_torque_nm(1.0);
        match tick {
            0..10 => {
                r.unwrap();
                assert!((rig.motor_ref().applied_wheel_torque_nm() - 1.0).abs() < 1e-12);
            }
            10..15 => {
                assert_eq!(r.unwrap_err().kind(), ErrorKind::Fault, "tick {tick}");
                assert_eq!(rig.motor_ref().applied_wheel_torque_nm(), 0.0);
                assert!(rig.motor_ref().is_faulted());
                assert_eq!(rig.motor().enable().unwrap_err().kind(), ErrorKind::Fault);
                rig.motor()
                    .disable()
                    .expect("disable works even while faulted");
            }
            15..20 => {
                // The drive tripped: commands are accepted but nothing moves until enable.
                r.unwrap();
                assert!(!rig.motor_ref().is_enabled());
                assert_eq!(rig.motor_ref().applied_wheel_torque_nm(), 0.0);
            }
            20 => {
                r.unwrap();
                rig.motor().enable().unwrap();
                rig.motor().set_torque_nm(1.0).unwrap();
                assert!((rig.motor_ref().applied_wheel_torque_nm() - 1.0).abs() < 1e-12);
            }
            _ => r.unwrap(),
        }
        rig.step(1e-3).unwrap();
    }
}

#[test]
fn grip_out_of_range_in_its_window_only() {
    let mut rig = rig(FaultPlan::new().with(Fault::GripOutOfRange, 3, Some(2)));
    let kinds: Vec<Option<ErrorKind>> = (0..7)
        .map(|_| {
            let k = rig.grip().read_n().err().map(|e| e.kind());
            rig.step(1e-3).unwrap();
            k
        })
        .collect();
    let oor = Some(ErrorKind::OutOfRange);
    assert_eq!(kinds, vec![None, None, None, oor, oor, None, None]);
}

#[test]
fn fault_plan_reads_from_toml() {
    #[derive(serde::Deserialize)]
    struct Doc {
        faults: FaultPlan,
    }
    let doc: Doc = toml::from_str(
        r#"
        [[faults]]
        fault = "encoder_dropout"
        at_tick = 500
        duration_ticks = 3

        [[faults]]
        fault = "motor_fault"
        at_tick = 900
        "#,
    )
    .unwrap();
    assert_eq!(
        doc.faults,
        FaultPlan::new()
            .with(Fault::EncoderDropout, 500, Some(3))
            .with(Fault::MotorFault, 900, None)
    );
    let typo = toml::from_str::<Doc>("[[faults]]\nfault = \"motor_fault\"\nat_tik = 1\n");
    assert!(typo.is_err(), "unknown keys are rejected");
    let unknown = toml::from_str::<Doc>("[[faults]]\nfault = \"gremlin\"\nat_tick = 1\n");
    assert!(unknown.is_err(), "unknown fault kinds are rejected");
}
