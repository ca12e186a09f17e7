//! `--lockstep` on the manual clock, in-process on the simulated set (no network): the loop
//! does not run the tick of controller sample k until intents made for k arrive, keeps
//! applying commands while it waits, faults after the timeout, and two runs fed the same
//! intents publish the same Z_A sequence bit for bit.

use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use hsc_control::{Controller, Impedance};
use hsc_daemon::config::{ClockKind, Config};
use hsc_daemon::config::{RoadSource, SimHumanSource};
use hsc_daemon::runtime::io::{
    AuthorityRecord, CommandKind, EventRecord, IntentSample, LoopCommand, MAX_PREVIEW, RoadSample,
    SimHumanSample,
};
use hsc_daemon::runtime::{
    LoopCore, LoopParams, LoopSummary, ManualClock, Shared, controller_config, sim_config,
};
use hsc_daemon::state::DaemonState;
use hsc_drivers::{FaultPlan, SimRig};
use hsc_lcmtypes::hsc::{event_t, wheel_state_t};

const NP: usize = 20;
const TS_S: f64 = 0.1;
/// Ticks per Ts at the default 1 kHz.
const TPT: u64 = 100;

fn manual_config() -> Config {
    let mut raw = Config::default().into_raw();
    raw.loop_.clock = ClockKind::Manual;
    Config::from_raw(raw).unwrap_or_else(|e| panic!("{e}"))
}

/// Everything the loop published, drained continuously (the manual clock waits for room).
#[derive(Default)]
struct Seen {
    last_tick: Option<u64>,
    last_state: Option<DaemonState>,
    last_fault_bits: i32,
    authority: Vec<AuthorityRecord>,
    events: Vec<EventRecord>,
    /// (tick, angle bits, torque requested bits, torque applied bits) of every wheel state.
    wheel: Vec<(u64, u64, u64, u64)>,
}

struct Rig {
    shared: Arc<Shared>,
    seen: Arc<Mutex<Seen>>,
    done: Arc<AtomicBool>,
    collector: Option<JoinHandle<()>>,
    loop_thread: Option<JoinHandle<LoopSummary>>,
}

impl Rig {
    /// A loop with lockstep on; `before` are queued before its first tick (applied on tick 0).
    fn start(timeout: Duration, before: &[CommandKind]) -> Self {
        Self::start_with(manual_config(), timeout, before)
    }

    fn start_with(cfg: Config, timeout: Duration, before: &[CommandKind]) -> Self {
        Self::start_opts(cfg, timeout, before, false)
    }

    /// `hold`: `--lockstep-hold` (between trials the loop ticks only on request).
    fn start_opts(cfg: Config, timeout: Duration, before: &[CommandKind], hold: bool) -> Self {
        let rig =
            SimRig::new(&sim_config(&cfg, FaultPlan::new())).unwrap_or_else(|e| panic!("{e}"));
        let ctl = Controller::new(controller_config(&cfg)).unwrap_or_else(|e| panic!("{e}"));
        let shared = Arc::new(Shared::new(1000));
        let mut core = LoopCore::new(
            &cfg,
            LoopParams::from_config(&cfg, None),
            rig,
            ctl,
            None,
            shared.clone(),
            0,
        );
        core.set_world(Some(hsc_daemon::runtime::WorldHook::sim_rig()));
        core.set_lockstep(Some(timeout));
        core.set_hold(hold);
        for (i, &kind) in before.iter().enumerate() {
            assert!(shared.inputs.commands.push(cmd(i as i64 + 1, kind)).is_ok());
        }
        let seen = Arc::new(Mutex::new(Seen::default()));
        let done = Arc::new(AtomicBool::new(false));
        let collector = {
            let (shared, seen, done) = (shared.clone(), seen.clone(), done.clone());
            std::thread::spawn(move || {
                while !done.load(Ordering::Acquire) {
                    let o = &shared.outputs;
                    let mut s = seen.lock().unwrap_or_else(|e| e.into_inner());
                    while let Some(w) = o.wheel.pop() {
                        s.last_tick = Some(w.tick);
                        s.last_state = Some(w.state);
                        s.last_fault_bits = w.fault_bits;
                        s.wheel.push((
                            w.tick,
                            w.angle_rad.to_bits(),
                            w.torque_requested_nm.to_bits(),
                            w.torque_applied_nm.to_bits(),
                        ));
                    }
                    while let Some(a) = o.authority.pop() {
                        s.authority.push(a);
                    }
                    while let Some(e) = o.events.pop() {
                        s.events.push(e);
                    }
                    while o.status.pop().is_some() {}
                    while o.applied.pop().is_some() {}
                    drop(s);
                    std::thread::sleep(Duration::from_micros(200));
                }
            })
        };
        let loop_thread = hsc_daemon::runtime::spawn(core, ManualClock::new(), false, None)
            .unwrap_or_else(|e| panic!("{e}"));
        Self {
            shared,
            seen,
            done,
            collector: Some(collector),
            loop_thread: Some(loop_thread),
        }
    }

    /// Like the bus tasks: the input, then a wake of the loop (`Inputs::wake_loop`).
    fn command(&self, seq: i64, kind: CommandKind) {
        assert!(self.shared.inputs.commands.push(cmd(seq, kind)).is_ok());
        self.shared.inputs.wake_loop.wake();
    }

    /// A command with its `utime` (a CMD_PING's target on a held loop; epoch 0 here).
    fn command_at(&self, seq: i64, kind: CommandKind, utime: i64) {
        let c = LoopCommand {
            utime,
            ..cmd(seq, kind)
        };
        assert!(self.shared.inputs.commands.push(c).is_ok());
        self.shared.inputs.wake_loop.wake();
    }

    /// Waits for command `seq`'s answer; its tick.
    fn answered(&self, seq: i64) -> u64 {
        self.wait_for("the answer", |s| s.events.iter().any(|e| e.cmd_seq == seq));
        self.with(|s| {
            s.events
                .iter()
                .find(|e| e.cmd_seq == seq)
                .map_or(0, |e| e.tick)
        })
    }

    fn with<T>(&self, f: impl FnOnce(&Seen) -> T) -> T {
        f(&self.seen.lock().unwrap_or_else(|e| e.into_inner()))
    }

    /// Polls until `cond` holds (panics after 10 s).
    fn wait_for(&self, what: &str, cond: impl Fn(&Seen) -> bool) {
        let t0 = Instant::now();
        while !self.with(&cond) {
            assert!(
                t0.elapsed() < Duration::from_secs(10),
                "timed out: {what}; tick {:?}, {} steps, events {:?}",
                self.with(|s| s.last_tick),
                self.with(|s| s.authority.len()),
                self.with(|s| s
                    .events
                    .iter()
                    .map(|e| (e.tick, e.subject, e.detail))
                    .collect::<Vec<_>>())
            );
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    fn trial_start_tick(&self) -> u64 {
        self.wait_for("TRIAL_START", |s| {
            s.events.iter().any(|e| e.kind == event_t::KIND_TRIAL_START)
        });
        self.with(|s| {
            s.events
                .iter()
                .find(|e| e.kind == event_t::KIND_TRIAL_START)
                .map_or(0, |e| e.tick)
        })
    }

    /// Intents for sample k of the trial that started on tick `t0`, as hsc-trial sends them:
    /// preview samples k − 1 ..= k + Np + 2, aligned by time on the loop's timeline (its epoch
    /// is 0 here), `preview_start_sample` −1.
    fn send_intents(&self, t0: u64, k: i64, seq: i64) {
        self.send_intents_scaled(t0, k, seq, 1.0);
    }

    /// [`Self::send_intents`] with the paths scaled by `amp`.
    fn send_intents_scaled(&self, t0: u64, k: i64, seq: i64, amp: f64) {
        let first = k - 1;
        let n = NP + 4;
        let start_utime = (t0 as i64) * 1000 + (first as f64 * TS_S * 1e6).round() as i64;
        let mut a = [0.0; MAX_PREVIEW];
        for (i, v) in a.iter_mut().take(n).enumerate() {
            let t = (first + i as i64) as f64 * TS_S;
            *v = amp * 0.3 * (t * 0.9).sin();
        }
        let auto = IntentSample {
            seq,
            utime: 0,
            recv_utime: 0,
            preview_start_utime: start_utime,
            preview_start_sample: -1,
            ts_s: TS_S,
            n,
            angles_rad: a,
            z_h: None,
        };
        let mut h = a;
        for v in h.iter_mut().take(n) {
            *v *= -0.5;
        }
        let k_h = if k < 10 { 1.0 } else { 0.05 };
        let human = IntentSample {
            angles_rad: h,
            z_h: Some(Impedance::new(0.01, k_h)),
            ..auto
        };
        let _ = self.shared.inputs.human.force_push(human);
        let _ = self.shared.inputs.automation.force_push(auto);
        self.shared.inputs.wake_loop.wake();
    }

    fn finish(mut self) -> Seen {
        self.shared.stop.store(true, Ordering::Release);
        if let Some(t) = self.loop_thread.take() {
            assert!(t.join().is_ok(), "loop thread panicked");
        }
        self.done.store(true, Ordering::Release);
        if let Some(c) = self.collector.take() {
            let _ = c.join();
        }
        let o = &self.shared.outputs;
        let mut s = std::mem::take(&mut *self.seen.lock().unwrap_or_else(|e| e.into_inner()));
        while let Some(a) = o.authority.pop() {
            s.authority.push(a);
        }
        s
    }
}

fn cmd(seq: i64, kind: CommandKind) -> LoopCommand {
    LoopCommand {
        seq,
        command: 0,
        verdict: Ok(kind),
        params: None,
        controller: None,
        recv_utime: 0,
        utime: 0,
    }
}

#[test]
fn the_loop_does_not_pass_sample_k_until_its_intent_arrives() {
    let rig = Rig::start(Duration::from_secs(30), &[]);
    rig.command(1, CommandKind::Arm);
    // Some free-running ticks first, so the trial starts after tick 0.
    rig.wait_for("ticks", |s| s.last_tick.is_some_and(|t| t > 10));
    rig.command(2, CommandKind::StartTrial);
    let t0 = rig.trial_start_tick();
    assert!(t0 > 0);
    // Blocked inside the trial's first tick: nothing of it published, however long we wait.
    std::thread::sleep(Duration::from_millis(300));
    rig.with(|s| {
        assert!(s.authority.is_empty(), "no step before its intent");
        assert_eq!(
            s.last_tick,
            Some(t0 - 1),
            "the loop ran past the wanted sample"
        );
    });
    for k in 0..3 {
        rig.send_intents(t0, k, 10 + k);
        let k_u = k as u64;
        rig.wait_for("authority step", |s| s.authority.len() as u64 == k_u + 1);
        // The slot runs to its end and stops before the next sample's tick.
        let last = t0 + (k_u + 1) * TPT - 1;
        rig.wait_for("end of the slot", |s| s.last_tick == Some(last));
        std::thread::sleep(Duration::from_millis(200));
        rig.with(|s| {
            assert_eq!(s.last_tick, Some(last), "ran past sample {}", k + 1);
            assert_eq!(s.authority.len() as u64, k_u + 1);
            assert_eq!(s.authority[k as usize].step, k_u);
            assert_eq!(s.authority[k as usize].tick, t0 + k_u * TPT);
            assert!(!s.authority[k as usize].preview_held);
            assert_eq!(s.last_fault_bits, 0);
            assert_eq!(s.last_state, Some(DaemonState::Running));
        });
    }
    // A STOP_TRIAL while the loop waits for sample 3 is applied there: no step 3, the trial
    // ends on sample 3's tick and the loop free-runs again.
    rig.command(3, CommandKind::StopTrial);
    rig.wait_for("free-running after the stop", |s| {
        s.last_tick.is_some_and(|t| t > t0 + 10 * TPT)
    });
    let s = rig.finish();
    assert_eq!(s.authority.len(), 3);
    let end = s
        .events
        .iter()
        .find(|e| e.kind == event_t::KIND_TRIAL_END)
        .unwrap_or_else(|| panic!("no TRIAL_END"));
    assert_eq!(end.tick, t0 + 3 * TPT);
}

#[test]
fn an_intent_for_another_sample_does_not_release_the_loop() {
    let rig = Rig::start(
        Duration::from_secs(30),
        &[CommandKind::Arm, CommandKind::StartTrial],
    );
    let t0 = rig.trial_start_tick();
    rig.send_intents(t0, 0, 10);
    rig.wait_for("step 0", |s| s.authority.len() == 1);
    // Sample 0's intent again, and one made for sample 5: neither is for sample 1.
    rig.send_intents(t0, 0, 11);
    std::thread::sleep(Duration::from_millis(100));
    rig.send_intents(t0, 5, 12);
    std::thread::sleep(Duration::from_millis(300));
    rig.with(|s| {
        assert_eq!(s.authority.len(), 1);
        assert_eq!(s.last_tick, Some(t0 + TPT - 1));
    });
    rig.send_intents(t0, 1, 13);
    rig.wait_for("step 1", |s| s.authority.len() == 2);
    rig.finish();
}

#[test]
fn no_intent_within_the_timeout_faults_like_a_watchdog() {
    let rig = Rig::start(
        Duration::from_millis(300),
        &[CommandKind::Arm, CommandKind::StartTrial],
    );
    let t0 = rig.trial_start_tick();
    let started = Instant::now();
    rig.wait_for("the fault", |s| {
        s.events.iter().any(|e| e.kind == event_t::KIND_FAULT)
    });
    assert!(
        started.elapsed() >= Duration::from_millis(250),
        "faulted before the timeout"
    );
    rig.wait_for("ticks after the fault", |s| {
        s.last_tick.is_some_and(|t| t > t0 + 10)
    });
    let s = rig.finish();
    assert!(s.authority.is_empty());
    let warn = s
        .events
        .iter()
        .find(|e| e.subject == "LOCKSTEP_TIMEOUT")
        .unwrap_or_else(|| panic!("no LOCKSTEP_TIMEOUT warning: {:?}", s.events));
    assert_eq!(warn.tick, t0);
    let fault = s
        .events
        .iter()
        .find(|e| e.kind == event_t::KIND_FAULT)
        .unwrap_or_else(|| panic!("no fault"));
    assert_eq!(fault.tick, t0);
    assert_ne!(fault.fault_bits & wheel_state_t::FAULT_WATCHDOG, 0);
    assert!(s.events.iter().any(|e| e.kind == event_t::KIND_TRIAL_END));
    assert_eq!(s.last_state, Some(DaemonState::Faulted));
}

/// An intent source that answers each HSC_AUTHORITY step with the next sample's intents, with
/// a random-ish wall-clock delay so the two runs interleave differently. Armed on tick 0, the
/// trial started once the free-running loop passed `start_after` (the fade-in long over; the
/// wheel rests until the first intent).
fn lockstep_run(
    samples: u64,
    start_after: u64,
    delay_us: fn(u64) -> u64,
) -> Vec<(u64, u64, u64, u64)> {
    let rig = Rig::start(Duration::from_secs(30), &[CommandKind::Arm]);
    rig.wait_for("idle ticks", |s| {
        s.last_tick.is_some_and(|t| t >= start_after)
    });
    rig.command(2, CommandKind::StartTrial);
    let t0 = rig.trial_start_tick();
    assert!(t0 >= start_after);
    for k in 0..samples {
        std::thread::sleep(Duration::from_micros(delay_us(k)));
        rig.send_intents(t0, k as i64, 100 + k as i64);
        rig.wait_for("step", |s| s.authority.len() as u64 == k + 1);
    }
    let s = rig.finish();
    s.authority
        .iter()
        .take(samples as usize)
        .map(|a| {
            (
                a.tick - t0,
                a.step,
                a.z_a_next.b_nms_per_rad.to_bits(),
                a.z_a_next.k_nm_per_rad.to_bits(),
            )
        })
        .collect()
}

#[test]
fn two_lockstep_runs_publish_the_same_authority_sequence() {
    // Different wall-clock delays and trials starting on different ticks: bit-identical Z_A.
    let a = lockstep_run(40, 2000, |k| (k * 7919) % 3000);
    let b = lockstep_run(40, 3500, |k| ((k + 3) * 104_729) % 5000);
    assert_eq!(a.len(), 40);
    assert_eq!(a, b, "Z_A sequences differ between two lockstep runs");
    // The controller did adapt (not a constant sequence that is trivially equal).
    let distinct: std::collections::HashSet<_> = a.iter().map(|x| x.3).collect();
    assert!(distinct.len() > 5, "Z_A barely moved: {a:?}");
}

#[test]
fn hscd_accepts_lockstep_only_with_the_manual_clock() {
    let hscd = env!("CARGO_BIN_EXE_hscd");
    let out = std::process::Command::new(hscd)
        .args(["--lcm-url", "memq://", "--lockstep", "--duration", "0.1"])
        .output()
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(!out.status.success());
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("--lockstep needs the manual clock"), "{err}");
    // With the manual clock and no trial it free-runs: 1 s of loop time ends at once.
    let out = std::process::Command::new(hscd)
        .args(["--lcm-url", "memq://", "--clock", "manual", "--lockstep"])
        .args(["--lockstep-timeout", "2", "--duration", "1"])
        .output()
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("\"ticks\":1000"));
}

// --- `--lockstep-hold`: no ticks between trials, every trial from rest ---------------------

#[test]
fn a_held_loop_ticks_only_for_commands_and_up_to_a_pings_time() {
    let rig = Rig::start_opts(manual_config(), Duration::from_secs(30), &[], true);
    rig.wait_for("tick 0", |s| s.last_tick == Some(0));
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(rig.with(|s| s.last_tick), Some(0), "ticked by itself");
    // Each command runs exactly one tick of its own.
    rig.command(1, CommandKind::Ping);
    assert_eq!(rig.answered(1), 1);
    rig.command(2, CommandKind::Arm);
    assert_eq!(rig.answered(2), 2);
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(rig.with(|s| s.last_tick), Some(2), "armed, still held");
    // A PING for loop time 0.5 s (epoch 0) runs the loop there, answered on that tick.
    rig.command_at(3, CommandKind::Ping, 500_000);
    assert_eq!(rig.answered(3), 500);
    rig.wait_for("tick 500", |s| s.last_tick == Some(500));
    std::thread::sleep(Duration::from_millis(200));
    assert_eq!(
        rig.with(|s| s.last_tick),
        Some(500),
        "held again at its time"
    );
    // A time already passed: answered at once, on the next tick.
    rig.command_at(4, CommandKind::Ping, 100_000);
    assert_eq!(rig.answered(4), 501);
    let s = rig.finish();
    assert_eq!(s.last_state, Some(DaemonState::Armed));
    let ticks: Vec<u64> = s.wheel.iter().map(|w| w.0).collect();
    assert_eq!(
        ticks,
        (0..=501).collect::<Vec<u64>>(),
        "no tick twice, none skipped"
    );
}

/// One trial on a held loop as hsc-trial runs it: ARM, a PING 1.5 s ahead (the fade-in),
/// START_TRIAL, the intents of `samples` samples (`amp` scales the paths), STOP_TRIAL,
/// DISARM. Returns the trial's wheel states, ticks counted from its start.
fn held_trial(rig: &Rig, seq: &mut i64, samples: u64, amp: f64) -> Vec<(u64, u64, u64, u64)> {
    let mut next = || {
        *seq += 1;
        *seq
    };
    let arm = next();
    rig.command(arm, CommandKind::Arm);
    let a = rig.answered(arm);
    let ping = next();
    rig.command_at(ping, CommandKind::Ping, ((a + 1500) * 1000) as i64);
    assert_eq!(rig.answered(ping), a + 1500);
    let start = next();
    rig.command(start, CommandKind::StartTrial);
    let t0 = rig.answered(start);
    assert_eq!(t0, a + 1501, "START_TRIAL on the tick after the PING's");
    let steps0 = rig.with(|s| s.authority.len() as u64);
    for k in 0..samples {
        rig.send_intents_scaled(t0, k as i64, next(), amp);
        rig.wait_for("step", |s| s.authority.len() as u64 == steps0 + k + 1);
    }
    let stop = next();
    rig.command(stop, CommandKind::StopTrial);
    assert_eq!(
        rig.answered(stop),
        t0 + samples * TPT,
        "stopped at sample N's gate"
    );
    let disarm = next();
    rig.command(disarm, CommandKind::Disarm);
    assert_eq!(rig.answered(disarm), t0 + samples * TPT + 1);
    rig.with(|s| {
        s.wheel
            .iter()
            .filter(|w| (t0..t0 + samples * TPT).contains(&w.0))
            .map(|w| (w.0 - t0, w.1, w.2, w.3))
            .collect()
    })
}

#[test]
fn every_held_lockstep_trial_starts_at_rest_whatever_ran_before() {
    let rig = Rig::start_opts(manual_config(), Duration::from_secs(30), &[], true);
    let mut seq = 0;
    let first = held_trial(&rig, &mut seq, 8, 1.0);
    // A different trial in between leaves the wheel somewhere else, moving.
    let other = held_trial(&rig, &mut seq, 5, 3.0);
    let again = held_trial(&rig, &mut seq, 8, 1.0);
    rig.finish();
    assert_eq!(first.len() as u64, 8 * TPT);
    assert_eq!(
        first[0].1,
        0.0f64.to_bits(),
        "the trial's first tick sees the wheel at its initial angle"
    );
    assert_ne!(
        first[..5 * TPT as usize],
        other[..],
        "the other trial moved differently"
    );
    let moved = first.iter().filter(|w| w.1 != first[0].1).count();
    assert!(moved > 100, "the wheel barely moved: {moved} ticks");
    assert_eq!(
        first, again,
        "the same trial after another one gives other wheel states"
    );
}

// --- The driving world in lockstep ------------------------------------------------------------

/// Ticks per world block (what the world publishes at once) and per message in it.
const BLOCK: u64 = 50;
const PER_MSG: u64 = 10;
/// The trial id of the in-process START_TRIAL (no params: 0).
const TRIAL: i32 = 0;

/// Lockstep with road torque and the simulated human from the bus.
fn world_config() -> Config {
    let mut raw = manual_config().into_raw();
    raw.road.source = RoadSource::Bus;
    raw.sim_human.source = SimHumanSource::Bus;
    Config::from_raw(raw).unwrap_or_else(|e| panic!("{e}"))
}

impl Rig {
    /// One block [start, start + BLOCK) of road torque and sim-human messages, as the world
    /// computes them (functions of the trial tick only), for trial `trial_id`.
    fn send_block(&self, t0: u64, start: u64, trial_id: i32, seq: &mut i64) {
        for first in (start..start + BLOCK).step_by(PER_MSG as usize) {
            *seq += 1;
            let x = (first - t0) as f64 * 1e-3;
            let road = RoadSample {
                seq: *seq,
                recv_utime: 0,
                tick: first as i64,
                valid_ticks: PER_MSG as u32,
                trial_id,
                torque_nm: 0.4 * (x * 2.0).sin(),
            };
            assert!(self.shared.inputs.road.push(road).is_ok());
            let hands = SimHumanSample {
                seq: *seq,
                recv_utime: 0,
                tick: first as i64,
                valid_ticks: PER_MSG as u32,
                trial_id,
                target_angle_rad: -0.2 * (x * 1.3).sin(),
                target_rate_rad_s: -0.26 * (x * 1.3).cos(),
                z_h: Impedance::new(0.05, 2.0),
            };
            assert!(self.shared.inputs.sim_human.push(hands).is_ok());
        }
        self.shared.inputs.wake_loop.wake();
    }
}

/// A world in lockstep: on the trial start, block [t0, t0 + BLOCK) and the intents of sample
/// 0; each later block once the wheel states up to its first tick − 1 are out; each sample's
/// intents once the previous step is out. With random-ish wall-clock delays. Returns every
/// wheel state of the trial's first `ticks` ticks, relative to t0, as bits.
fn world_run(ticks: u64, start_after: u64, delay_us: fn(u64) -> u64) -> Vec<(u64, u64, u64, u64)> {
    let rig = Rig::start_with(world_config(), Duration::from_secs(30), &[CommandKind::Arm]);
    rig.wait_for("idle ticks", |s| {
        s.last_tick.is_some_and(|t| t >= start_after)
    });
    rig.command(2, CommandKind::StartTrial);
    let t0 = rig.trial_start_tick();
    let mut seq = 0;
    let (mut next_block, mut next_sample) = (t0, 0u64);
    loop {
        let (last, steps) = rig.with(|s| (s.last_tick.unwrap_or(0), s.authority.len() as u64));
        if last >= t0 + ticks {
            break;
        }
        if next_block <= t0 + ticks && last + 1 >= next_block {
            std::thread::sleep(Duration::from_micros(delay_us(next_block)));
            rig.send_block(t0, next_block, TRIAL, &mut seq);
            next_block += BLOCK;
        }
        if steps >= next_sample {
            rig.send_intents(t0, next_sample as i64, 100 + next_sample as i64);
            next_sample += 1;
        }
        std::thread::sleep(Duration::from_micros(100));
    }
    let s = rig.finish();
    assert_eq!(s.last_fault_bits, 0);
    s.wheel
        .iter()
        .filter(|w| w.0 >= t0 && w.0 < t0 + ticks)
        .map(|w| (w.0 - t0, w.1, w.2, w.3))
        .collect()
}

#[test]
fn two_lockstep_runs_with_the_driving_world_publish_identical_wheel_states() {
    let ticks = 600;
    let a = world_run(ticks, 2000, |t| (t * 7919) % 2000);
    let b = world_run(ticks, 3300, |t| ((t + 3) * 104_729) % 4000);
    assert_eq!(a.len() as u64, ticks, "a wheel state per tick");
    assert!(a == b, "wheel states differ between two lockstep runs");
    // The road torque and the hands did something (not a wheel at rest, trivially equal).
    let angles: std::collections::HashSet<u64> = a.iter().map(|w| w.1).collect();
    assert!(angles.len() > 100, "the wheel barely moved");
    assert!(a.iter().any(|w| f64::from_bits(w.2).abs() > 0.1));
}

#[test]
fn a_missing_world_block_times_out_into_a_watchdog_fault() {
    let rig = Rig::start_with(
        world_config(),
        Duration::from_millis(300),
        &[CommandKind::Arm, CommandKind::StartTrial],
    );
    let t0 = rig.trial_start_tick();
    let mut seq = 0;
    rig.send_intents(t0, 0, 10);
    rig.send_block(t0, t0, TRIAL, &mut seq);
    // The next block, but made for another trial: never used inside this one.
    rig.send_block(t0, t0 + BLOCK, 7, &mut seq);
    rig.wait_for("the fault", |s| {
        s.events.iter().any(|e| e.kind == event_t::KIND_FAULT)
    });
    let s = rig.finish();
    let warn = s
        .events
        .iter()
        .find(|e| e.subject == "LOCKSTEP_TIMEOUT")
        .unwrap_or_else(|| panic!("no LOCKSTEP_TIMEOUT: {:?}", s.events));
    assert_eq!(
        warn.tick,
        t0 + BLOCK,
        "waited at the first tick not covered"
    );
    assert!(warn.detail.contains("HSC_ROAD_TORQUE"), "{}", warn.detail);
    let fault = s
        .events
        .iter()
        .find(|e| e.kind == event_t::KIND_FAULT)
        .unwrap_or_else(|| panic!("no fault"));
    assert_eq!(fault.tick, t0 + BLOCK);
    assert_ne!(fault.fault_bits & wheel_state_t::FAULT_WATCHDOG, 0);
    // Every tick of the first block ran, none after it before the fault.
    let ran: Vec<u64> = s.wheel.iter().map(|w| w.0).filter(|&t| t >= t0).collect();
    assert_eq!(ran.first(), Some(&t0));
    assert!(ran.contains(&(t0 + BLOCK - 1)));
    assert_eq!(s.last_state, Some(DaemonState::Faulted));
}

#[test]
fn without_the_sim_human_block_the_loop_waits_too() {
    let rig = Rig::start_with(
        world_config(),
        Duration::from_millis(300),
        &[CommandKind::Arm, CommandKind::StartTrial],
    );
    let t0 = rig.trial_start_tick();
    rig.send_intents(t0, 0, 10);
    // Road torque only.
    let road = RoadSample {
        seq: 1,
        recv_utime: 0,
        tick: t0 as i64,
        valid_ticks: 100,
        trial_id: TRIAL,
        torque_nm: 0.1,
    };
    assert!(rig.shared.inputs.road.push(road).is_ok());
    rig.wait_for("the fault", |s| {
        s.events.iter().any(|e| e.kind == event_t::KIND_FAULT)
    });
    let s = rig.finish();
    let warn = s
        .events
        .iter()
        .find(|e| e.subject == "LOCKSTEP_TIMEOUT")
        .unwrap_or_else(|| panic!("no LOCKSTEP_TIMEOUT"));
    assert_eq!(warn.tick, t0);
    assert!(warn.detail.contains("HSC_SIM_HUMAN"), "{}", warn.detail);
}
