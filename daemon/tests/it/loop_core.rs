//! The loop core in-process, on a scripted driver set: NaN sensor input, fault latch and
//! acknowledgement, E-stop from every state, determinism of the manual clock, and the drop guard
//! on a panic. No network.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};

use hsc_control::Controller;
use hsc_daemon::config::{ClockKind, Config};
use hsc_daemon::runtime::io::{
    CommandKind, EventRecord, IntentSample, LoopCommand, MAX_PREVIEW, WheelRecord,
};
use hsc_daemon::runtime::{LoopCore, LoopParams, ManualClock, Shared, controller_config, run_loop};
use hsc_daemon::state::DaemonState;
use hsc_drivers::{
    DriverSet, Encoder, EncoderReading, Error, ErrorKind, ErrorType, GripForce, Motor,
};
use hsc_lcmtypes::hsc::{event_t, wheel_state_t};

#[derive(Debug, thiserror::Error)]
#[error("scripted device error")]
struct ScriptError(ErrorKind);

impl Error for ScriptError {
    fn kind(&self) -> ErrorKind {
        self.0
    }
}

/// What the encoder returns on one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Reading {
    Angle(f64),
    Fail(ErrorKind),
}

/// A scripted rig: the encoder follows `script` (by read count), the grip reads 10 N (or panics
/// at `panic_at`), the motor logs every command and whether it is enabled.
#[derive(Debug, Default, Clone)]
struct Log {
    commands: Arc<Mutex<Vec<f64>>>,
    enabled: Arc<AtomicBool>,
}

#[derive(Debug)]
struct ScriptMotor(Log);
#[derive(Debug)]
struct ScriptEncoder {
    reads: usize,
    script: fn(usize) -> Reading,
}
#[derive(Debug)]
struct ScriptGrip {
    reads: usize,
    panic_at: Option<usize>,
}

impl ErrorType for ScriptMotor {
    type Error = ScriptError;
}
impl ErrorType for ScriptEncoder {
    type Error = ScriptError;
}
impl ErrorType for ScriptGrip {
    type Error = ScriptError;
}

impl Motor for ScriptMotor {
    fn set_torque_nm(&mut self, t: f64) -> Result<(), ScriptError> {
        if let Ok(mut c) = self.0.commands.lock() {
            c.push(t);
        }
        Ok(())
    }
    fn enable(&mut self) -> Result<(), ScriptError> {
        self.0.enabled.store(true, Ordering::SeqCst);
        Ok(())
    }
    fn disable(&mut self) -> Result<(), ScriptError> {
        self.0.enabled.store(false, Ordering::SeqCst);
        Ok(())
    }
}

impl Encoder for ScriptEncoder {
    fn read(&mut self) -> Result<EncoderReading, ScriptError> {
        let r = (self.script)(self.reads);
        self.reads += 1;
        match r {
            Reading::Angle(a) => Ok(EncoderReading {
                counts: (a * 10_000.0 / std::f64::consts::TAU).round() as i64,
                angle_rad: a,
            }),
            Reading::Fail(k) => Err(ScriptError(k)),
        }
    }
}

impl GripForce for ScriptGrip {
    fn read_n(&mut self) -> Result<f64, ScriptError> {
        self.reads += 1;
        if self.panic_at == Some(self.reads) {
            panic!("scripted panic inside a tick");
        }
        Ok(10.0)
    }
}

#[derive(Debug)]
struct ScriptRig {
    motor: ScriptMotor,
    encoder: ScriptEncoder,
    grip: ScriptGrip,
}

impl DriverSet for ScriptRig {
    type Motor = ScriptMotor;
    type Encoder = ScriptEncoder;
    type Grip = ScriptGrip;
    fn motor(&mut self) -> &mut ScriptMotor {
        &mut self.motor
    }
    fn encoder(&mut self) -> &mut ScriptEncoder {
        &mut self.encoder
    }
    fn grip(&mut self) -> &mut ScriptGrip {
        &mut self.grip
    }
    fn name(&self) -> &'static str {
        "script"
    }
}

fn manual_config() -> Config {
    let mut raw = Config::default().into_raw();
    raw.loop_.clock = ClockKind::Manual;
    // One intent per agent at the start stays fresh for the whole test.
    raw.watchdog.intent_stale_s = 1000.0;
    Config::from_raw(raw).unwrap_or_else(|e| panic!("{e}"))
}

fn core(script: fn(usize) -> Reading, panic_at: Option<usize>) -> (LoopCore<ScriptRig>, Log) {
    let cfg = manual_config();
    let log = Log::default();
    let rig = ScriptRig {
        motor: ScriptMotor(log.clone()),
        encoder: ScriptEncoder { reads: 0, script },
        grip: ScriptGrip { reads: 0, panic_at },
    };
    let ctl = Controller::new(controller_config(&cfg)).unwrap_or_else(|e| panic!("{e}"));
    let shared = Arc::new(Shared::new(100_000));
    let intent = IntentSample {
        seq: 1,
        utime: 0,
        recv_utime: 0,
        preview_start_utime: 0,
        preview_start_sample: -1,
        ts_s: 0.1,
        n: 1,
        angles_rad: [0.0; MAX_PREVIEW],
        z_h: None,
    };
    assert!(shared.inputs.automation.push(intent).is_ok());
    let human = IntentSample {
        z_h: Some(hsc_control::Impedance::new(0.01, 1.0)),
        ..intent
    };
    assert!(shared.inputs.human.push(human).is_ok());
    let core = LoopCore::new(
        &cfg,
        LoopParams::from_config(&cfg, None),
        rig,
        ctl,
        None,
        shared,
        0,
    );
    (core, log)
}

fn cmd(seq: i64, kind: CommandKind) -> LoopCommand {
    let code = match kind {
        CommandKind::Arm => 1,
        CommandKind::Disarm => 2,
        CommandKind::StartTrial => 3,
        CommandKind::StopTrial => 4,
        CommandKind::SetCondition => 5,
        CommandKind::AckFault => 6,
        CommandKind::Ping => 7,
        CommandKind::EStop => 8,
    };
    LoopCommand {
        seq,
        command: code,
        verdict: Ok(kind),
        params: None,
        controller: None,
        recv_utime: 0,
        utime: 0,
    }
}

/// Runs ticks `from..to` on the manual timeline (1 ms each).
fn ticks(core: &mut LoopCore<ScriptRig>, shared: &Shared, from: u64, to: u64) -> Vec<WheelRecord> {
    let mut out = Vec::new();
    for t in from..to {
        core.tick(t, t * 1_000_000, t * 1_000_000);
        while let Some(w) = shared.outputs.wheel.pop() {
            out.push(w);
        }
    }
    out
}

fn events(shared: &Shared) -> Vec<EventRecord> {
    std::iter::from_fn(|| shared.outputs.events.pop()).collect()
}

fn shared_of(core: &LoopCore<ScriptRig>) -> Arc<Shared> {
    core.shared_handle()
}

fn push(shared: &Shared, c: LoopCommand) {
    assert!(shared.inputs.commands.push(c).is_ok());
}

/// A rig 0.2 rad off theta_A = 0 after arming: the safety stage renders torque.
fn at_angle(_: usize) -> Reading {
    Reading::Angle(0.2)
}

#[test]
fn nan_encoder_reading_never_reaches_the_motor_and_latches_nan_input() {
    fn script(n: usize) -> Reading {
        if n == 1500 {
            Reading::Angle(f64::NAN)
        } else {
            Reading::Angle(0.2)
        }
    }
    let (mut core, log) = core(script, None);
    let shared = shared_of(&core);
    push(&shared, cmd(1, CommandKind::Arm));
    let w = ticks(&mut core, &shared, 0, 1500);
    assert!(w[1499].torque_applied_nm.abs() > 0.05, "{:?}", w[1499]);
    let w = ticks(&mut core, &shared, 1500, 1510);
    assert_eq!(
        w[0].torque_applied_nm, 0.0,
        "the NaN tick itself commands nothing"
    );
    assert_eq!(w[0].state, DaemonState::Faulted);
    assert_ne!(w[0].fault_bits & wheel_state_t::FAULT_NAN_INPUT, 0);
    let commands = log.commands.lock().map(|c| c.clone()).unwrap_or_default();
    assert!(
        commands.iter().all(|t| t.is_finite()),
        "a non-finite command reached the motor"
    );
    assert!(
        !log.enabled.load(Ordering::SeqCst),
        "motor disabled on the fault"
    );
}

#[test]
fn faults_latch_until_acknowledged_once_cleared() {
    // The encoder is disconnected for reads 1000..1200, then fine.
    fn script(n: usize) -> Reading {
        if (1000..1200).contains(&n) {
            Reading::Fail(ErrorKind::Disconnected)
        } else {
            Reading::Angle(0.2)
        }
    }
    let (mut core, log) = core(script, None);
    let shared = shared_of(&core);
    push(&shared, cmd(1, CommandKind::Arm));
    ticks(&mut core, &shared, 0, 1000);
    let w = ticks(&mut core, &shared, 1000, 1001);
    assert_eq!(
        (w[0].state, w[0].torque_applied_nm),
        (DaemonState::Faulted, 0.0)
    );
    assert_ne!(w[0].fault_bits & wheel_state_t::FAULT_DRIVER, 0);
    assert_ne!(w[0].fault_bits & wheel_state_t::FAULT_ENCODER, 0);
    events(&shared);
    // Still failing: the ack is refused, the fault stays latched; ARM is refused too.
    push(&shared, cmd(2, CommandKind::AckFault));
    push(&shared, cmd(3, CommandKind::Arm));
    ticks(&mut core, &shared, 1001, 1100);
    let ev = events(&shared);
    let answer = |seq| ev.iter().find(|e| e.cmd_seq == seq).copied();
    let ack = answer(2).unwrap_or_else(|| panic!("no answer: {ev:?}"));
    assert_eq!(
        (ack.kind, ack.reason),
        (event_t::KIND_COMMAND_REJECTED, event_t::REASON_FAULT_ACTIVE)
    );
    let arm = answer(3).unwrap_or_else(|| panic!("no answer"));
    assert_eq!(arm.reason, event_t::REASON_FAULT_ACTIVE);
    assert_eq!(core.state(), DaemonState::Faulted);
    // Cleared (reads >= 1200), then acknowledged: Idle, no bits, torque 0 until re-armed.
    ticks(&mut core, &shared, 1100, 1300);
    push(&shared, cmd(4, CommandKind::AckFault));
    let w = ticks(&mut core, &shared, 1300, 1301);
    let ev = events(&shared);
    assert!(
        ev.iter()
            .any(|e| e.cmd_seq == 4 && e.kind == event_t::KIND_COMMAND_ACCEPTED)
    );
    assert!(ev.iter().any(|e| e.kind == event_t::KIND_TRANSITION
        && e.from == DaemonState::Faulted
        && e.to == DaemonState::Idle));
    assert_eq!(
        (w[0].state, w[0].fault_bits, w[0].torque_applied_nm),
        (DaemonState::Idle, 0, 0.0)
    );
    push(&shared, cmd(5, CommandKind::Arm));
    let w = ticks(&mut core, &shared, 1301, 2500);
    assert_eq!(w.last().map(|w| w.state), Some(DaemonState::Armed));
    assert!(log.enabled.load(Ordering::SeqCst));
}

#[test]
fn estop_zeroes_torque_on_its_tick_from_every_state() {
    // Through the flag (HSC_ESTOP), and as a CMD_ESTOP trial command that reaches the loop
    // without the flag (the bus sets both; the command alone must suffice).
    let cases = ["idle", "armed", "running", "faulted"]
        .into_iter()
        .flat_map(|t| [(t, false), (t, true)]);
    for (target, via_command) in cases {
        fn fail_late(n: usize) -> Reading {
            if n >= 1200 {
                Reading::Fail(ErrorKind::Disconnected)
            } else {
                Reading::Angle(0.2)
            }
        }
        let script: fn(usize) -> Reading = if target == "faulted" {
            fail_late
        } else {
            at_angle
        };
        let (mut core, log) = core(script, None);
        let shared = shared_of(&core);
        if target != "idle" {
            push(&shared, cmd(1, CommandKind::Arm));
        }
        if target == "running" {
            push(&shared, cmd(2, CommandKind::StartTrial));
        }
        let w = ticks(&mut core, &shared, 0, 1300);
        let last = w[w.len() - 1];
        if target == "armed" || target == "running" {
            assert!(last.torque_applied_nm.abs() > 0.05, "{target}: {last:?}");
        }
        if via_command {
            push(&shared, cmd(8, CommandKind::EStop));
        } else {
            shared.inputs.estop.store(true, Ordering::SeqCst);
        }
        let w = ticks(&mut core, &shared, 1300, 1400);
        assert_eq!(w[0].state, DaemonState::EStop, "{target}");
        assert!(w.iter().all(|w| w.torque_applied_nm == 0.0), "{target}");
        assert!(!log.enabled.load(Ordering::SeqCst));
        // A command cannot leave the E-stop.
        push(&shared, cmd(9, CommandKind::Arm));
        ticks(&mut core, &shared, 1400, 1401);
        let ev = events(&shared);
        if via_command {
            let ans = ev.iter().find(|e| e.cmd_seq == 8).copied();
            assert_eq!(
                ans.map(|e| (e.kind, e.tick, e.to)),
                Some((event_t::KIND_COMMAND_ACCEPTED, 1300, DaemonState::EStop)),
                "{target}"
            );
            let again = ev.iter().filter(|e| e.to == DaemonState::EStop);
            assert!(
                again
                    .clone()
                    .any(|e| e.kind == event_t::KIND_TRANSITION && e.tick == 1300),
                "{target}"
            );
        }
        let ans = ev.iter().find(|e| e.cmd_seq == 9).copied();
        assert_eq!(
            ans.map(|e| e.reason),
            Some(event_t::REASON_ESTOP_ACTIVE),
            "{target}"
        );
    }
}

#[test]
fn manual_clock_runs_are_bit_reproducible() {
    let run = || {
        let cfg = manual_config();
        let sc = hsc_daemon::app::sim_scenario("paper-noncoop", &cfg)
            .unwrap_or_else(|| panic!("scenario"));
        let rig = hsc_drivers::SimRig::new(&hsc_daemon::runtime::sim_config(
            &cfg,
            hsc_drivers::FaultPlan::new(),
        ))
        .unwrap_or_else(|e| panic!("{e}"));
        let ctl = Controller::new(controller_config(&cfg)).unwrap_or_else(|e| panic!("{e}"));
        let shared = Arc::new(Shared::new(10_000));
        let mut params = LoopParams::from_config(&cfg, Some(3.0));
        params.max_ticks = Some(3000);
        let mut core = LoopCore::new(&cfg, params, rig, ctl, Some(sc), shared.clone(), 0);
        core.set_world(Some(hsc_daemon::runtime::WorldHook::sim_rig()));
        let drain = std::thread::spawn({
            let shared = shared.clone();
            move || {
                let mut out = Vec::new();
                loop {
                    let done = shared.loop_done.load(Ordering::Acquire);
                    while let Some(w) = shared.outputs.wheel.pop() {
                        out.push(w);
                    }
                    if done {
                        return out;
                    }
                    std::thread::yield_now();
                }
            }
        });
        let summary = run_loop(&mut core, &mut ManualClock::new());
        shared.loop_done.store(true, Ordering::Release);
        assert_eq!(summary.ticks, 3000);
        drain.join().unwrap_or_default()
    };
    let (a, b) = (run(), run());
    assert_eq!(a.len(), 3000);
    let key = |w: &WheelRecord| {
        (
            w.tick,
            w.angle_rad.to_bits(),
            w.rate_rad_s.to_bits(),
            w.torque_applied_nm.to_bits(),
            w.grip_force_n.to_bits(),
        )
    };
    assert!(
        a.iter().map(key).eq(b.iter().map(key)),
        "two manual runs differ"
    );
    assert!(a.iter().any(|w| w.torque_applied_nm != 0.0));
}

#[test]
fn a_panic_inside_a_tick_leaves_the_motor_disabled() {
    let (core, log) = core(at_angle, Some(1200));
    let shared = shared_of(&core);
    push(&shared, cmd(1, CommandKind::Arm));
    let handle = hsc_daemon::runtime::spawn(core, ManualClock::new(), false, None)
        .unwrap_or_else(|e| panic!("{e}"));
    // Drain so the manual clock's back-pressure never stalls the loop.
    while !shared.loop_done.load(Ordering::Acquire) {
        while shared.outputs.wheel.pop().is_some() {}
        while shared.outputs.events.pop().is_some() {}
        while shared.outputs.status.pop().is_some() {}
        std::thread::yield_now();
    }
    assert!(handle.join().is_err(), "the scripted panic");
    let commands = log.commands.lock().map(|c| c.clone()).unwrap_or_default();
    assert!(
        commands.iter().any(|t| *t != 0.0),
        "torque was rendered before the panic"
    );
    assert_eq!(
        commands.last(),
        Some(&0.0),
        "torque zeroed by the drop guard"
    );
    assert!(
        !log.enabled.load(Ordering::SeqCst),
        "motor disabled by the drop guard"
    );
}

#[test]
fn overruns_latch_overrun_only_while_torque_is_enabled() {
    let (mut c, _log) = core(at_angle, None);
    let shared = shared_of(&c);
    ticks(&mut c, &shared, 0, 10);
    for _ in 0..200 {
        c.record_work(5_000_000, true);
    }
    ticks(&mut c, &shared, 10, 11);
    assert_eq!(c.state(), DaemonState::Idle, "idle: counted, not faulted");
    // Armed while still overrunning: latched on the arming tick itself, torque 0.
    push(&shared, cmd(1, CommandKind::Arm));
    let w = ticks(&mut c, &shared, 11, 12);
    assert_eq!(w[0].state, DaemonState::Faulted);
    assert_ne!(w[0].fault_bits & wheel_state_t::FAULT_OVERRUN, 0);
    assert_eq!(w[0].torque_applied_nm, 0.0);
    // One tick on time resets the run; 99 overruns in a row are not enough.
    let (mut c, _log) = core(at_angle, None);
    let shared = shared_of(&c);
    push(&shared, cmd(1, CommandKind::Arm));
    ticks(&mut c, &shared, 0, 10);
    for _ in 0..99 {
        c.record_work(5_000_000, true);
    }
    ticks(&mut c, &shared, 10, 11);
    assert_eq!(c.state(), DaemonState::Armed);
}
