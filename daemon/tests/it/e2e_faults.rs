//! Fault injection end to end: `hscd --clock manual --sim-scenario paper-coop --sim-fault ...`
//! (deterministic: the fault starts at a known rig tick). Each fault gives its documented
//! state, event and zero or bounded torque (daemon/README.md, "Faults"). In process on a
//! named `memq://` bus.

use std::time::Duration;

use crate::common::{Bus, InProcess, Seen, memq};
use hsc_lcmtypes::hsc::{event_t, status_t, wheel_state_t};

const FAULT_TICK: i64 = 1500;

fn run(port: u16, fault: &str) -> Seen {
    let u = memq(&format!("e2e-faults-{}", port));
    let mut bus = Bus::new(&u);
    let d = InProcess::start(
        &u,
        &[
            "--clock",
            "manual",
            "--sim-scenario",
            "paper-coop",
            "--duration",
            "2.5",
            "--sim-fault",
            fault,
        ],
    );
    bus.pump_until(Duration::from_secs(60), |s| s.wheel.len() >= 2500);
    let done = d.wait(Duration::from_secs(60));
    assert!(done.status.success(), "{}", done.stderr);
    bus.drain(Duration::from_millis(300));
    bus.seen.wheel.sort_by_key(|w| w.tick);
    assert_eq!(bus.seen.wheel.len(), 2500, "wheel states lost");
    bus.seen
}

fn wheel(s: &Seen, tick: i64) -> &wheel_state_t {
    &s.wheel[tick as usize]
}

/// The tick of the FAULT event with `bit`, checking the transition to FAULTED there and zero
/// torque from that tick on (the trial ends with it).
fn faulted_at(s: &Seen, bit: i32) -> i64 {
    let ev = s
        .events
        .iter()
        .find(|e| e.kind == event_t::KIND_FAULT)
        .unwrap_or_else(|| panic!("no FAULT event: {:?}", s.events));
    assert_ne!(ev.fault_flags & bit, 0, "{ev:?}");
    assert_eq!(ev.to_state, status_t::STATE_FAULTED);
    let t = ev.tick;
    assert!(s.events.iter().any(|e| e.kind == event_t::KIND_TRANSITION
        && e.tick == t
        && e.from_state == status_t::STATE_RUNNING
        && e.to_state == status_t::STATE_FAULTED));
    assert!(
        s.events
            .iter()
            .any(|e| e.kind == event_t::KIND_TRIAL_END && e.tick == t)
    );
    let before = wheel(s, t - 1);
    assert_eq!(before.state, status_t::STATE_RUNNING);
    assert!(before.torque_applied_nm.abs() > 1e-3, "{before:?}");
    for w in &s.wheel[t as usize..] {
        assert_eq!(w.torque_applied_nm, 0.0, "tick {}", w.tick);
        assert_eq!(
            w.state,
            status_t::STATE_FAULTED,
            "latched until acknowledged"
        );
        assert_ne!(w.fault_flags & bit, 0);
    }
    // Only one FAULT event for a persisting condition (no flood).
    let n = s
        .events
        .iter()
        .filter(|e| e.kind == event_t::KIND_FAULT)
        .count();
    assert_eq!(n, 1, "{:?}", s.events);
    t
}

fn bounded_until(s: &Seen, end: i64) {
    for w in &s.wheel[..end as usize] {
        assert!(w.torque_applied_nm.is_finite() && w.torque_applied_nm.abs() <= 5.0);
    }
}

#[test]
fn motor_fault_latches_driver_and_motor_on_its_tick() {
    let _bus = crate::common::bus_shared();
    let s = run(17721, "motor_fault@1500");
    let t = faulted_at(&s, wheel_state_t::FAULT_MOTOR | wheel_state_t::FAULT_DRIVER);
    assert_eq!(t, FAULT_TICK, "the motor's first refused command");
    bounded_until(&s, t);
}

#[test]
fn encoder_dropout_latches_encoder_timeout_after_the_watchdog() {
    let _bus = crate::common::bus_shared();
    let s = run(17722, "encoder_dropout@1500");
    let t = faulted_at(&s, wheel_state_t::FAULT_ENCODER);
    // watchdog.encoder_timeout_s = 10 ms: the 10th or 11th tick without a sample.
    assert!(
        (FAULT_TICK + 9..=FAULT_TICK + 11).contains(&t),
        "fault at {t}"
    );
    // Until then the last angle is held and the torque stays within the clip.
    bounded_until(&s, t);
    let held = wheel(&s, FAULT_TICK - 1).encoder_counts;
    for tick in FAULT_TICK..t {
        assert_eq!(wheel(&s, tick).encoder_counts, held);
    }
}

#[test]
fn short_encoder_dropout_is_ridden_through() {
    let _bus = crate::common::bus_shared();
    let s = run(17723, "encoder_dropout@1500+3");
    assert!(
        s.events.iter().all(|e| e.kind != event_t::KIND_FAULT),
        "{:?}",
        s.events
    );
    assert!(
        s.wheel
            .iter()
            .skip(1)
            .all(|w| w.state == status_t::STATE_RUNNING)
    );
    bounded_until(&s, 2500);
}

#[test]
fn grip_out_of_range_latches_grip_timeout() {
    let _bus = crate::common::bus_shared();
    let s = run(17724, "grip_out_of_range@1500");
    let t = faulted_at(&s, wheel_state_t::FAULT_GRIP);
    // watchdog.grip_timeout_s = 50 ms.
    assert!(
        (FAULT_TICK + 49..=FAULT_TICK + 51).contains(&t),
        "fault at {t}"
    );
    bounded_until(&s, t);
}

#[test]
fn stuck_encoder_is_not_detectable_but_torque_stays_bounded() {
    let _bus = crate::common::bus_shared();
    let s = run(17725, "encoder_stuck@1500");
    assert!(s.events.iter().all(|e| e.kind != event_t::KIND_FAULT));
    let stuck = wheel(&s, FAULT_TICK).encoder_counts;
    assert!(
        s.wheel[FAULT_TICK as usize..]
            .iter()
            .all(|w| w.encoder_counts == stuck)
    );
    bounded_until(&s, 2500);
}
