//! The state machine and the safety stage driven together the way the RT loop will drive them:
//! each tick, apply pending events, step the safety stage, feed its faults back as events.

use hsc_control::Impedance;
use hsc_daemon::config::Config;
use hsc_daemon::safety::{
    FaultKind, FaultSet, LimiterFlags, SafetyInput, SafetyOutput, SafetyStage,
};
use hsc_daemon::state::{DaemonState, Event, RejectCode, StateMachine, Transition};

const DT_S: f64 = 0.001;

struct Rig {
    sm: StateMachine,
    stage: SafetyStage,
    now_s: f64,
    /// What the loop feeds in; tests edit it between ticks.
    input: SafetyInput,
    events: Vec<Transition>,
}

impl Rig {
    fn new() -> Self {
        let config = Config::default();
        let mut rig = Rig {
            sm: StateMachine::new(0.0),
            stage: SafetyStage::new(hsc_daemon::runtime::safety_limits(&config)),
            now_s: 0.0,
            input: SafetyInput {
                now_s: 0.0,
                dt_s: DT_S,
                torque_enabled: false,
                sensors_live: false,
                z_a: config.controller().fixed_z_a,
                theta_a_rad: 0.2,
                theta_a_rate_rad_s: 0.0,
                wheel_angle_rad: 0.0,
                wheel_rate_rad_s: 0.0,
                intent_age_s: 0.01,
                encoder_age_s: 0.0,
                road_torque_nm: 0.0,
            },
            events: Vec::new(),
        };
        rig.command(Event::Started)
            .unwrap_or_else(|r| panic!("{r}"));
        rig
    }

    fn command(&mut self, e: Event) -> Result<Transition, hsc_daemon::state::Rejected> {
        let t = self.sm.handle(e, self.now_s)?;
        self.events.push(t);
        Ok(t)
    }

    fn tick(&mut self) -> SafetyOutput {
        self.now_s += DT_S;
        self.input.now_s = self.now_s;
        self.input.torque_enabled = self.sm.state().torque_enabled();
        self.input.sensors_live = self.sm.state().sensors_live();
        let out = self.stage.step(&self.input);
        for kind in out.faults.iter() {
            let _ = self.command(Event::Fault(kind));
        }
        out
    }

    fn ticks(&mut self, n: usize) -> SafetyOutput {
        let mut out = self.tick();
        for _ in 1..n {
            out = self.tick();
        }
        out
    }

    fn running_with_full_torque() -> Self {
        let mut rig = Rig::new();
        rig.command(Event::Arm).unwrap_or_else(|r| panic!("{r}"));
        rig.command(Event::StartTrial)
            .unwrap_or_else(|r| panic!("{r}"));
        // 1 s fade-in, then steady: K_A * 0.2 rad = 0.2 N·m.
        let out = rig.ticks(1100);
        assert!((out.torque_nm - 0.2).abs() < 1e-9, "{out:?}");
        rig
    }
}

#[test]
fn estop_zeroes_torque_on_the_next_tick_from_every_state() {
    for target in [
        DaemonState::Idle,
        DaemonState::Armed,
        DaemonState::Running,
        DaemonState::Faulted,
    ] {
        let mut rig = Rig::running_with_full_torque();
        match target {
            DaemonState::Idle => drop(rig.command(Event::Disarm)),
            DaemonState::Armed => drop(rig.command(Event::StopTrial)),
            DaemonState::Faulted => drop(rig.command(Event::Fault(FaultKind::Driver))),
            _ => {}
        }
        assert_eq!(rig.sm.state(), target);
        rig.command(Event::EStop).unwrap_or_else(|r| panic!("{r}"));
        let out = rig.tick();
        assert_eq!(out.torque_nm, 0.0, "from {target}");
        // And it stays 0 until reset, whatever the inputs ask for.
        rig.input.z_a = Impedance::new(1.0, 10.0);
        assert_eq!(rig.ticks(100).torque_nm, 0.0);
        assert_eq!(
            rig.command(Event::Arm).map_err(|r| r.code).err(),
            Some(RejectCode::EStopActive)
        );
    }
}

#[test]
fn estop_in_running_cuts_full_torque_without_slewing() {
    let mut rig = Rig::running_with_full_torque();
    rig.input.theta_a_rad = 0.45; // 0.45 N·m: well above one slew step (0.2 N·m per tick)
    let before = rig.ticks(10);
    assert!(before.torque_nm > 0.4);
    rig.command(Event::EStop).unwrap_or_else(|r| panic!("{r}"));
    assert_eq!(rig.tick().torque_nm, 0.0);
    let t = rig
        .command(Event::ResetEStop)
        .unwrap_or_else(|r| panic!("{r}"));
    assert_eq!(
        t.to,
        DaemonState::Idle,
        "reset lands in Idle, never straight back to torque"
    );
    assert_eq!(rig.tick().torque_nm, 0.0);
}

#[test]
fn stale_intent_falls_back_to_damping_and_recovers_smoothly() {
    let mut rig = Rig::running_with_full_torque();
    rig.input.intent_age_s = 1.0;
    rig.input.wheel_rate_rad_s = 2.0;
    let first = rig.tick();
    assert!(first.flags.contains(LimiterFlags::STALE_FALLBACK));
    // After the stiffness has been rate-limited away (K 1.0 at 20/s = 50 ms), damping only.
    let out = rig.ticks(100);
    assert_eq!(out.z_a_applied, Impedance::new(0.05, 0.0));
    assert!((out.torque_nm - (-0.05 * 2.0)).abs() < 1e-12, "{out:?}");
    assert_eq!(
        rig.sm.state(),
        DaemonState::Running,
        "stale is a fallback, not a fault"
    );
    // Fresh again: the torque returns gradually.
    rig.input.intent_age_s = 0.0;
    rig.input.wheel_rate_rad_s = 0.0;
    let mut prev = rig.tick().torque_nm;
    for _ in 0..200 {
        let t = rig.tick().torque_nm;
        assert!((t - prev).abs() <= 200.0 * DT_S + 1e-12);
        prev = t;
    }
    assert!((prev - 0.2).abs() < 1e-9, "{prev}");
}

#[test]
fn nan_in_running_faults_latches_and_needs_a_clear_ack() {
    let mut rig = Rig::running_with_full_torque();
    rig.input.wheel_rate_rad_s = f64::NAN;
    let out = rig.tick();
    assert_eq!(out.torque_nm, 0.0);
    assert_eq!(rig.sm.state(), DaemonState::Faulted);
    assert!(rig.sm.latched_faults().contains(FaultKind::NanInput));
    // The condition is still there: the ack is refused.
    let active = rig.tick().faults;
    assert_eq!(active, FaultSet::only(FaultKind::NanInput));
    let r = rig.command(Event::AckFault {
        active_faults: active,
    });
    assert_eq!(
        r.map_err(|r| r.code).err(),
        Some(RejectCode::FaultStillActive)
    );
    // Cleared: ack, re-arm, and the fade-in starts from 0 again.
    rig.input.wheel_rate_rad_s = 0.0;
    let active = rig.tick().faults;
    assert!(active.is_empty());
    assert_eq!(
        rig.command(Event::AckFault {
            active_faults: active
        })
        .map(|t| t.to),
        Ok(DaemonState::Idle)
    );
    assert_eq!(rig.tick().torque_nm, 0.0);
    rig.command(Event::Arm).unwrap_or_else(|r| panic!("{r}"));
    let out = rig.ticks(500);
    assert!(out.flags.contains(LimiterFlags::FADE_IN));
    assert!((out.fade - 0.499).abs() < 1e-6, "{out:?}");
    assert!(out.torque_nm > 0.0 && out.torque_nm < 0.2);
}

#[test]
fn encoder_timeout_in_idle_faults_and_blocks_arming() {
    let mut rig = Rig::new();
    rig.input.encoder_age_s = 1.0;
    let out = rig.tick();
    assert_eq!(out.fault(), Some(FaultKind::EncoderTimeout));
    assert_eq!(rig.sm.state(), DaemonState::Faulted);
    assert_eq!(
        rig.command(Event::Arm).map_err(|r| r.code).err(),
        Some(RejectCode::FaultLatched)
    );
    // A persistent condition does not flood HSC_EVENT: one transition only.
    let n = rig.events.len();
    let _ = rig.ticks(50);
    assert_eq!(rig.events.len(), n);
}

#[test]
fn every_published_transition_is_in_the_table() {
    let mut rig = Rig::running_with_full_torque();
    rig.input.wheel_angle_rad = 10.0;
    let _ = rig.ticks(3);
    let _ = rig.command(Event::EStop);
    let _ = rig.command(Event::ResetEStop);
    for t in &rig.events {
        assert!(hsc_daemon::state::is_allowed(t.from, t.to), "{t:?}");
    }
    assert_eq!(
        rig.sm.state(),
        DaemonState::Faulted,
        "the angle fault is still latched"
    );
}
