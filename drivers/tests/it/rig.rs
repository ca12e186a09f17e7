//! The shared plant: the simulated human's free response equals hsc-control's RK4 directly,
//! the run is deterministic for a seed, and the set is Send and boxable.

use hsc_control::Impedance;
use hsc_control::plant::{WheelParams, WheelState, interaction_torque_nm, rk4_step};
use hsc_drivers::{
    Device, DriverSet, DynDriverSet, Encoder, Error, ErrorKind, Fault, FaultPlan, GripForce, Motor,
    SimConfig, SimError, SimRig,
};

#[test]
fn free_response_under_the_sim_human_matches_rk4_step() {
    let z_h = Impedance::new(0.01, 1.0);
    let mut rig = SimRig::new(&SimConfig::default()).unwrap();
    rig.set_human_target(0.3, 0.0, z_h).unwrap();
    let p = WheelParams::default();
    let mut s = WheelState::default();
    let mut peak: f64 = 0.0;
    for _ in 0..5_000 {
        rig.step(1e-3).unwrap();
        s = rk4_step(&p, &s, 1e-3, |_, st| {
            interaction_torque_nm(&z_h, 0.3, 0.0, st)
        });
        let got = rig.wheel_state();
        // Same operations in the same order: bit-for-bit, not just close.
        assert_eq!(got, s);
        peak = peak.max(got.angle_rad);
    }
    // Lightly damped (zeta ~ 0.03): it overshoots the 0.3 rad target well past it.
    assert!(peak > 0.5, "peak {peak}");
    assert!((rig.time_s() - 5.0).abs() < 1e-9);
    assert_eq!(rig.tick(), 5_000);
}

#[test]
fn moving_human_target_and_substeps_match_rk4_step() {
    // theta_H ramps at 0.2 rad/s; 4 substeps of 0.25 ms per 1 ms tick; motor torque on top.
    let z_h = Impedance::new(0.05, 2.0);
    let cfg = SimConfig {
        substep_s: 0.25e-3,
        ..SimConfig::default()
    };
    let mut rig = SimRig::new(&cfg).unwrap();
    rig.motor().enable().unwrap();
    rig.motor().set_torque_nm(-0.1).unwrap();
    rig.set_human_target(0.1, 0.2, z_h).unwrap();
    let p = WheelParams::default();
    let mut s = WheelState::default();
    let h = 0.25e-3;
    for _ in 0..4_000 {
        rig.step(1e-3).unwrap();
    }
    for n in 0..16_000 {
        let t0 = n as f64 * h;
        s = rk4_step(&p, &s, h, |off, st| {
            -0.1 + interaction_torque_nm(&z_h, 0.1 + 0.2 * (t0 + off), 0.2, st)
        });
    }
    let got = rig.wheel_state();
    assert!(
        (got.angle_rad - s.angle_rad).abs() < 1e-9,
        "{got:?} vs {s:?}"
    );
    assert!((got.rate_rad_s - s.rate_rad_s).abs() < 1e-9);
    assert!((rig.human_angle_rad() - (0.1 + 0.2 * 4.0)).abs() < 1e-9);
}

#[test]
fn human_torque_is_the_impedance_law() {
    let mut rig = SimRig::new(&SimConfig::default()).unwrap();
    rig.set_wheel_state(WheelState {
        angle_rad: 0.1,
        rate_rad_s: -0.5,
    });
    rig.set_human_target(0.4, 0.3, Impedance::new(0.2, 3.0))
        .unwrap();
    let expected = 3.0 * (0.4 - 0.1) + 0.2 * (0.3 - -0.5);
    assert!((rig.human_torque_nm() - expected).abs() < 1e-15);
}

/// A run that exercises every random and stateful part: noise, human targets, motor, faults.
fn run(seed: u64) -> Vec<(i64, u64, Option<ErrorKind>)> {
    let cfg = SimConfig {
        seed,
        faults: FaultPlan::new().with(Fault::EncoderDropout, 700, Some(4)),
        ..SimConfig::default()
    };
    let mut rig = SimRig::new(&cfg).expect("sim run");
    rig.motor().enable().expect("sim run");
    let mut out = Vec::new();
    for tick in 0..2_000u64 {
        let t = tick as f64 * 1e-3;
        if tick % 100 == 0 {
            let k_h = if tick < 1_000 { 1.0 } else { 0.05 };
            let th = 0.3 * (std::f64::consts::TAU * t / 14.0).sin();
            rig.set_human_target(th, 0.0, Impedance::new(0.01, k_h))
                .expect("sim run");
        }
        let enc = rig.encoder().read();
        let grip = rig.grip().read_n().expect("sim run");
        let counts = enc.as_ref().map(|r| r.counts).unwrap_or(i64::MIN);
        let torque = enc.map(|r| -0.5 * r.angle_rad).unwrap_or(0.0);
        rig.motor().set_torque_nm(torque).expect("sim run");
        rig.step(1e-3).expect("sim run");
        let err = rig.encoder().read().err().map(|e| e.kind());
        out.push((counts, grip.to_bits(), err));
    }
    out
}

#[test]
fn same_seed_same_run() {
    let a = run(3);
    assert_eq!(a, run(3));
    assert_ne!(a, run(4), "the seed reaches the noise");
    assert_eq!(
        a.iter().filter(|x| x.0 == i64::MIN).count(),
        4,
        "dropout ticks"
    );
}

#[test]
fn set_is_send_and_boxable() {
    fn assert_send<T: Send + 'static>() {}
    assert_send::<SimRig>();
    let cfg = SimConfig {
        faults: FaultPlan::new().with(Fault::GripOutOfRange, 0, None),
        ..SimConfig::default()
    };
    let mut rig = SimRig::new(&cfg).unwrap();
    {
        let set: &mut dyn DynDriverSet = &mut rig;
        assert_eq!(set.name(), "sim");
        set.enable_motor().unwrap();
        set.set_torque_nm(2.0).unwrap();
        assert_eq!(set.read_encoder().unwrap().counts, 0);
        let e = set.read_grip_n().unwrap_err();
        assert_eq!((e.device, e.kind()), (Device::Grip, ErrorKind::OutOfRange));
        assert!(e.to_string().contains("grip"), "{e}");
    }
    rig.step(1e-3).unwrap();
    assert!(
        rig.wheel_state().rate_rad_s > 0.0,
        "the motor commanded through the object-safe set drove the plant"
    );
    let mut set: Box<dyn DynDriverSet> = Box::new(rig);
    set.disable_motor().unwrap();
    // The same set moves onto another thread, as the RT loop does.
    let handle = std::thread::spawn(move || set.read_encoder().map(|r| r.counts).ok());
    assert!(handle.join().unwrap().is_some());
}

/// Generic code written against the traits only, as the daemon's loop is; the simulated world
/// is stepped by the caller (`world`), as the daemon's loop does through its world hook.
fn one_tick<S: DriverSet>(
    set: &mut S,
    gain: f64,
    world: impl FnOnce(&mut S) -> Result<(), SimError>,
) -> Result<f64, String> {
    let angle = set.encoder().read().map_err(|e| e.to_string())?.angle_rad;
    let _f = set.grip().read_n().map_err(|e| e.to_string())?;
    set.motor()
        .set_torque_nm(-gain * angle)
        .map_err(|e| e.to_string())?;
    world(set).map_err(|e| e.to_string())?;
    Ok(angle)
}

#[test]
fn generic_loop_runs_on_the_sim_set() {
    let cfg = SimConfig {
        initial_angle_rad: 0.5,
        human: Impedance::new(0.0, 0.0),
        ..SimConfig::default()
    };
    let mut rig = SimRig::new(&cfg).unwrap();
    rig.motor().enable().unwrap();
    for _ in 0..200 {
        one_tick(&mut rig, 2.0, |r| r.step(1e-3)).unwrap();
    }
    assert!(
        rig.wheel_state().angle_rad < 0.5,
        "the P loop pulled the wheel back"
    );
}

#[test]
fn invalid_inputs_are_errors_not_panics() {
    let mut rig = SimRig::new(&SimConfig::default()).unwrap();
    for dt in [0.0, -1e-3, f64::NAN, f64::INFINITY] {
        assert!(matches!(rig.step(dt), Err(SimError::InvalidStep(_))));
    }
    assert_eq!(rig.tick(), 0, "a rejected step does not tick");
    let bad = [
        (f64::NAN, 0.0, Impedance::new(0.0, 1.0)),
        (0.0, f64::INFINITY, Impedance::new(0.0, 1.0)),
        (0.0, 0.0, Impedance::new(-0.1, 1.0)),
        (0.0, 0.0, Impedance::new(0.0, f64::NAN)),
    ];
    for (th, rate, z) in bad {
        let e = rig.set_human_target(th, rate, z).unwrap_err();
        assert_eq!(e.kind(), ErrorKind::OutOfRange);
    }
}
