//! Lockstep (`--clock manual --lockstep`): daemon time waits for the intent source (and the
//! driving world, below), so a
//! simulated trial runs as fast as the machine allows and still gets every intent at the
//! sample it was made for (deterministic: the same protocol gives the same Z_A sequence).
//!
//! The rule: before the controller step of sample k of a trial (the slot's first tick, after
//! that tick's commands), the loop takes in the newest intents and runs the tick only once the
//! automation intent — and the human one when the condition is adaptive or a human intent has
//! been received — *covers* sample k ([`covers`]). While it waits it keeps applying trial
//! commands (a STOP_TRIAL ends the wait and the trial before step k) and watches the E-stop and
//! stop flags; it never holds anything the bus side needs (its own ends of the wait-free queues only). Inside a
//! trial intents are taken in only at these slot ticks, so which tick an intent takes effect at
//! never depends on the wall clock. After `timeout` of wall time without a covering intent it
//! latches INVALID_INPUT (FAULT_WATCHDOG) after a WARNING `LOCKSTEP_TIMEOUT` event, which ends
//! the trial like any fault. Outside a trial the manual clock free-runs as without lockstep.
//!
//! Waking, not polling: when a wait starts the loop wakes the publisher (the records the bus
//! side waits for, e.g. the wheel state that releases the world's next block, go out at once
//! instead of after the publisher's idle wait), then parks; the bus side (its tasks, and the
//! world inputs' handlers on the receive thread, `bus/inputs.rs`) wakes it after every input it
//! hands over (`Inputs::wake_loop`), so a wait ends when its input arrives. The park
//! still times out after `POLL`, so the stop flag (set by a signal handler, which wakes
//! nobody) and the timeout are seen as before. Both wakes are `Thread::unpark` (an atomic swap,
//! a futex wake if the thread is parked): never blocking, never allocating, and a wake that
//! comes before the park is not lost. None of this runs on the real-time clock (no lockstep).
//!
//! Bit-exact runs: inside a lockstep trial, intents are read in trial time (integer ticks and
//! µs from the trial's start, `TrialFrame`) rather than absolute loop time, so the rounding
//! does not depend on which tick the trial happened to start on (the idle loop free-runs).
//!
//! The intent source learns which sample is wanted from HSC_AUTHORITY (published at step k
//! once sample k's intent was taken in: the next wanted sample is k + 1) and from the
//! START_TRIAL answer (sample 0 is wanted from then on).
//!
//! The driving world, every tick. Inside a lockstep trial the loop also waits, before every
//! tick t, for the world inputs the trial runs on: HSC_ROAD_TORQUE when `[road] source =
//! "bus"`, HSC_SIM_HUMAN when `[sim_human] source = "bus"` (or `"auto"` once the trial has
//! taken one in). Each must be a message of the running trial (`trial_id`) whose range covers
//! t, `tick <= t < tick + valid_ticks` (`world.rs`, [`crate::runtime::world::fit`]); exactly that
//! message's value is applied at t (no stale fade), so the applied values depend only on the
//! messages, never on when they arrived. Same timeout and fault as for the intents; the
//! warning's text names the missing input.
//!
//! The world's protocol (lcmtypes/README.md, "Driving simulator integration"):
//! 1. HSC_EVENT `KIND_TRIAL_START` (then the START_TRIAL's `COMMAND_ACCEPTED`) carries the trial's
//!    first tick t0 (`event_t.tick`) and its id (`event_t.trial_id`); the loop is then waiting
//!    at t0.
//! 2. The world resets its vehicle and publishes block [t0, t0 + B): road torque and sim-human
//!    messages with that `trial_id` covering every tick of it (any split into messages), plus
//!    the intents of sample 0.
//! 3. Once it has received HSC_WHEEL_STATE up to t0 + B − 1 (the loop is then waiting at
//!    t0 + B) it computes and publishes [t0 + B, t0 + 2B), and so on; intents for sample k + 1
//!    after HSC_AUTHORITY step k. A block must not need a wheel state of its own ticks.

use std::time::{Duration, Instant};

use hsc_control::Condition;
use hsc_drivers::DriverSet;

use super::core::LoopCore;
use super::events::LoopEvent;
use super::intent::Timeline;
use super::io::{IntentSample, LoopCommand};
use crate::safety::{FaultKind, FaultSet};

/// Default wall-clock wait for a covering intent before the loop faults.
pub const DEFAULT_TIMEOUT: Duration = Duration::from_secs(5);
/// Slack on sample times (k·Ts rounding).
const SLACK_S: f64 = 1e-9;
/// Longest park between looks at the input queues while waiting. The bus tasks end it early
/// when they hand over an input, so this bounds only how late the stop flag (a signal, which
/// wakes nobody) and the timeout are seen, and how many idle wake-ups a wait costs (the 50 µs
/// poll this replaced woke the loop ~5 times per world block on the 2-CPU machine).
const POLL: Duration = Duration::from_millis(1);

/// Whether `msg` was made for controller sample `k` of the running trial and reaches its
/// horizon: preview sample 0 lies at sample k − 1 or k (an older one was made for an earlier
/// sample, a later one for a future one), and the last preview sample reaches
/// t_k + Np·Ts, so the controller reads no held value. `t_k_s`: loop time of sample k.
pub fn covers(msg: &IntentSample, timeline: &Timeline, t_k_s: f64, np: usize) -> bool {
    let origin_s = timeline.preview_origin_s(msg);
    let ts = timeline.ts_s;
    let last_s = origin_s + (msg.n.saturating_sub(1)) as f64 * msg.ts_s;
    origin_s >= t_k_s - ts - SLACK_S
        && origin_s <= t_k_s + SLACK_S
        && last_s >= t_k_s + np as f64 * ts - SLACK_S
}

/// Where a lockstep trial sits on the loop's timeline, for reading intents in trial time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct TrialFrame {
    epoch_utime: i64,
    /// Loop time of the trial's sample 0, ns.
    start_ns: u64,
    ts_s: f64,
}

impl TrialFrame {
    /// Trial time of `msg`'s preview sample 0, s (as `Timeline::preview_origin_s`, minus the
    /// trial start, from integers).
    pub(super) fn origin_s(&self, msg: &IntentSample) -> f64 {
        if msg.preview_start_sample >= 0 {
            return msg.preview_start_sample as f64 * self.ts_s;
        }
        let ns = (i128::from(msg.preview_start_utime) - i128::from(self.epoch_utime)) * 1000
            - i128::from(self.start_ns);
        ns as f64 * 1e-9
    }

    /// Trial time of loop time `now_ns`, s.
    pub(super) fn time_s(&self, now_ns: u64) -> f64 {
        (i128::from(now_ns) - i128::from(self.start_ns)) as f64 * 1e-9
    }
}

/// The loop's lockstep state: whether it is on, `--lockstep-hold`, and what a held loop
/// carries from its wait to the tick it releases. A part of `LoopCore`.
#[derive(Debug, Default)]
pub(super) struct Lockstep {
    /// `--lockstep`: the wall-clock wait for a covering input (None: off).
    timeout: Option<Duration>,
    /// `--lockstep-hold`: outside a trial the loop does not tick by itself.
    hold: bool,
    /// The command a held loop took off the queue, applied on the tick it released.
    held_command: Option<LoopCommand>,
    /// A held loop running to a CMD_PING's time: (target loop ns, the PING's seq and code),
    /// answered on the tick that reaches it.
    advance: Option<(u64, i64, i8)>,
}

impl Lockstep {
    /// Lockstep is on.
    pub(super) fn on(&self) -> bool {
        self.timeout.is_some()
    }

    /// The command that released this held tick, if any (taken: applied once).
    pub(super) fn take_held_command(&mut self) -> Option<LoopCommand> {
        self.held_command.take()
    }
}

impl<S: DriverSet> LoopCore<S> {
    /// Inside a lockstep trial driven by bus intents: its frame (intents read in trial time).
    pub(super) fn trial_frame(&self) -> Option<TrialFrame> {
        if !self.ls.on() || self.trial.scripted() {
            return None;
        }
        self.trial.running().map(|t| TrialFrame {
            epoch_utime: self.trial.timeline().epoch_utime,
            start_ns: t.start_tick * self.p.period_ns,
            ts_s: self.p.ts_s,
        })
    }

    /// Turns lockstep on (`Some(timeout)`) or off. Only meaningful on the manual clock.
    pub fn set_lockstep(&mut self, timeout: Option<Duration>) {
        self.ls.timeout = timeout;
    }

    /// `--lockstep-hold`: outside a trial the loop does not tick by itself (see [`Self::hold_wait`]).
    /// Only meaningful with lockstep on.
    pub fn set_hold(&mut self, hold: bool) {
        self.ls.hold = hold;
    }

    /// Held between trials: lockstep with `--lockstep-hold`, no trial running, no scenario.
    pub(super) fn holding(&self) -> bool {
        self.ls.hold && self.ls.on() && !self.trial.scripted() && self.trial.running().is_none()
    }

    /// Called by the loop thread before each tick after tick 0 (`next_ns`: that tick's loop
    /// time). While held, returns only once the tick has a reason to run: a trial command
    /// (taken off the queue here and applied on that tick, one per tick), or a CMD_PING's time
    /// not yet reached (`start_advance`), or the E-stop or stop flag. So between
    /// lockstep trials loop time passes only on request and every command acts on a tick
    /// fixed by the commands before it, never by the wall clock.
    pub fn hold_wait(&mut self, next_ns: u64) {
        if !self.holding() || self.ls.held_command.is_some() {
            return;
        }
        if self
            .ls
            .advance
            .is_some_and(|(target, _, _)| next_ns <= target)
        {
            return;
        }
        use std::sync::atomic::Ordering::Acquire;
        // The answer of the command that released the last tick goes out now.
        self.shared.outputs.wake_publisher.wake();
        loop {
            if self.shared.stop.load(Acquire) || self.estop_pending() {
                return;
            }
            if let Some(cmd) = self.shared.inputs.commands.pop() {
                self.ls.held_command = Some(cmd);
                return;
            }
            std::thread::park_timeout(POLL);
        }
    }

    /// A CMD_PING on a held loop whose `utime` lies ahead on the loop's timeline: the loop
    /// runs to that time (no command taken meanwhile) and answers it on the tick that reaches
    /// it. Returns false (answer at once) otherwise.
    pub(super) fn start_advance(&mut self, seq: i64, command: i8, utime: i64) -> bool {
        if !self.holding() {
            return false;
        }
        let ahead_us = i128::from(utime) - i128::from(self.trial.timeline().epoch_utime);
        let Ok(target_ns) = u64::try_from(ahead_us * 1000) else {
            return false;
        };
        if target_ns <= self.now.ns {
            return false;
        }
        self.ls.advance = Some((target_ns, seq, command));
        true
    }

    /// Answers a CMD_PING whose time this tick reached (or a trial that began meanwhile).
    pub(super) fn finish_advance(&mut self) {
        if let Some((target, seq, command)) = self.ls.advance
            && (self.now.ns >= target || !self.holding())
        {
            self.ls.advance = None;
            self.answer_parts(seq, command, Ok(()));
        }
    }

    /// Lockstep on the simulated set: ARM and START_TRIAL put the simulated world back to
    /// rest ([`super::sim_hook::SimWorld::reset_to_rest`]), restart the velocity filter and forget
    /// the intents and the world's held messages of the trial before (the controller is new with every START_TRIAL). So the
    /// wheel rests through the fade-in (stale intents: damping only, against a wheel at rest)
    /// and every trial starts from the same state, whatever ran before it. Telemetry
    /// decimation counts from this tick on (a trial's wheel states and statuses fall on the
    /// same ticks of the trial whatever tick it started on).
    pub(super) fn reset_world(&mut self) {
        if !self.ls.on() || self.trial.scripted() {
            return;
        }
        let Some(rig) = self.dev.world() else {
            return;
        };
        rig.reset_to_rest();
        self.velocity.reset();
        self.out.restart_decimation(self.now.tick);
        self.intents.forget();
        // ... and the driving world's messages held from the trial before (its last road torque
        // was still applied, fading, while the next trial armed): a replay of a later trial
        // starts from this state without the run before it.
        self.world_in.forget();
    }

    /// Lockstep is on and this tick starts a controller sample of a trial driven by bus intents.
    pub(super) fn lockstep_slot(&self) -> bool {
        self.ls.on()
            && !self.trial.scripted()
            && self
                .trial
                .running()
                .is_some_and(|t| (self.now.tick - t.start_tick) % self.p.ticks_per_ts == 0)
    }

    /// Lockstep is on and a trial runs: intents are taken in only at slot ticks.
    pub(super) fn lockstep_in_trial(&self) -> bool {
        self.ls.on() && !self.trial.scripted() && self.trial.running().is_some()
    }

    /// The newest intents cover the current sample.
    fn intents_cover_sample(&self) -> bool {
        let Some(trial) = self.trial.running() else {
            return true;
        };
        let k = self.current_sample();
        let t_k = trial.start_s + k as f64 * self.p.ts_s;
        let timeline = self.trial.timeline();
        let ok = |m: &Option<IntentSample>| {
            m.as_ref()
                .is_some_and(|m| covers(m, &timeline, t_k, self.p.np))
        };
        let need_human =
            self.trial.ctl().condition == Condition::Adaptive || self.intents.human_seen();
        ok(self.intents.automation()) && (!need_human || ok(self.intents.human()))
    }

    /// Waits (polling, wall clock bounded by the timeout) until this tick's inputs are there —
    /// at a slot tick the intents covering the current sample, at every tick the world inputs
    /// covering the tick ([`LoopCore::world_missing`]) — or the trial ends, the E-stop or stop
    /// flag is set, or the timeout faults the loop. Returns at once when nothing is missing.
    pub(super) fn lockstep_wait(&mut self) {
        let timeout = self.ls.timeout.unwrap_or(DEFAULT_TIMEOUT);
        let mut started: Option<Instant> = None;
        loop {
            if !self.lockstep_in_trial() {
                // A command ended the trial while we waited: this tick runs outside it.
                self.take_intents();
                self.take_world();
                return;
            }
            let slot = self.lockstep_slot();
            if slot {
                self.take_intents();
            }
            let missing = if slot && !self.intents_cover_sample() {
                Some("no intent for the wanted sample")
            } else {
                self.world_missing()
            };
            let Some(missing) = missing else {
                return;
            };
            if started.is_none() {
                // What the bus side needs to send this input (the wheel states so far, the
                // authority step) goes out now, not at the publisher's next idle poll.
                self.shared.outputs.wake_publisher.wake();
            }
            let started = *started.get_or_insert_with(Instant::now);
            let inputs = &self.shared.inputs;
            if self.shared.stop.load(std::sync::atomic::Ordering::Acquire) {
                return;
            }
            if inputs.estop_raised() {
                self.take_estop();
                return;
            }
            // Commands act at sample gates only (a STOP_TRIAL sent while the loop waits for a
            // world block inside a sample is applied at the next gate): never at a tick that
            // depends on wall-clock timing.
            if slot && let Some(cmd) = self.shared.inputs.commands.pop() {
                self.apply_command(cmd);
                continue;
            }
            if started.elapsed() > timeout {
                self.emit(LoopEvent::LockstepTimeout { missing });
                self.apply_faults(FaultSet::only(FaultKind::InvalidInput));
                return;
            }
            std::thread::park_timeout(POLL);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runtime::io::MAX_PREVIEW;

    fn msg(start_sample: i64, n: usize) -> IntentSample {
        IntentSample {
            seq: 1,
            utime: 0,
            recv_utime: 0,
            preview_start_utime: 0,
            preview_start_sample: start_sample,
            ts_s: 0.1,
            n,
            angles_rad: [0.0; MAX_PREVIEW],
            z_h: None,
        }
    }

    #[test]
    fn covers_only_the_sample_it_was_made_for() {
        let tl = Timeline {
            epoch_utime: 0,
            trial_start_s: Some(2.0),
            ts_s: 0.1,
        };
        let np = 20;
        let t = |k: f64| 2.0 + k * 0.1;
        // hsc-intent's layout: sample k − 1 .. k + Np + 2.
        let m = msg(4, np + 4);
        assert!(covers(&m, &tl, t(5.0), np));
        assert!(!covers(&m, &tl, t(6.0), np), "made for an earlier sample");
        assert!(
            covers(&m, &tl, t(4.0), np),
            "a preview may also start at sample k"
        );
        assert!(!covers(&m, &tl, t(3.0), np), "made for a future sample");
        // Too short to reach the horizon.
        assert!(!covers(&msg(5, np), &tl, t(5.0), np));
        assert!(covers(&msg(5, np + 1), &tl, t(5.0), np));
    }
}
