//! [`LoopCore`]: everything the loop thread owns and the tick pipeline of design.md §3. Time
//! is passed in: the core never reads a clock except to time the controller step for the
//! HSC_AUTHORITY diagnostic.
//!
//! The core is composed of parts that own their fields, each with a small API in its file:
//! - `dev: Devices` (`devices.rs`): the driver set, the simulated world's hook, the last sensor
//!   samples, the motor's enable state and device fault bits; its drop guard disables the motor.
//! - `trial: TrialSlot` (`trial.rs`): the scenario (if one drives the run), the running trial,
//!   the controller state (condition, ε, solver, Z_A now and next, previews held) and the
//!   loop's timeline, whose trial start it keeps in step with the trial.
//! - `mpc: MpcSlot` (`mpc.rs`): the controller and its preview buffers (with `trial` the trial
//!   and MPC state).
//! - `intents: Intents` (`intent.rs`): each agent's intent in use and when it was taken in.
//! - `world_in: WorldInputs` (`road.rs`): the driving world's road torque and sim-human tracks.
//! - `out: Telemetry` (`telemetry.rs`): the output queues in the clock's mode, the input
//!   journal, the decimation grid, the HSC_EVENT / HSC_STATUS seqs.
//! - `ls: Lockstep` (`lockstep.rs`): `--lockstep` / `--lockstep-hold` state.
//! - `estop: EStopLatch` (`estop.rs`): the E-stop flag, acted on once.
//! - `now: Now` (here): the tick running and its loop time.
//! - and the pure cores it drives: the state machine `sm`, the safety stage `safety`, the
//!   velocity estimate, the timing statistics.
//!
//! A mid-session replay (`crate::replay`) sets what it carries over through `resume_*`
//! methods here, not the parts' fields.
//!
//! One tick ([`LoopCore::tick`]), in order, one method each:
//! 1. `take_inputs`: E-stop flag, then queued trial commands, then the newest intents and world
//!    inputs (road torque, simulated human; inside a lockstep trial: the ones covering this
//!    tick, waited for).
//! 2. `intents_now`: intent angles and rates at the tick time.
//! 3. `controller_slot_if_due`: at the first tick of each Ts slot of a trial, Z_A(k) takes
//!    effect and the controller computes Z_A(k+1) (adaptive) or keeps it (fixed) — `mpc.rs`.
//! 4. `sense`: encoder and grip force; velocity estimate; the simulated human's target;
//!    loop-detected faults (driver errors, grip timeout, overruns) are applied to the state
//!    machine before the safety stage runs.
//! 5. `run_safety`: the safety stage (tau_A = K_A (theta_A − theta) + B_A (thetadot_A −
//!    thetadot), plus the road torque tau_V, and the limiters on the sum) on the two facts of
//!    the state it needs; its faults go to the state machine; torque is 0 unless the state
//!    allows it.
//! 6. `act_and_publish`: motor; simulated world advanced by one period through its hook;
//!    telemetry pushed.
//!
//! Commands and events (typed [`super::events::LoopEvent`]s) live in `commands.rs`.

use std::sync::Arc;

use hsc_control::{Condition, Controller, Impedance, Scenario};
use hsc_drivers::DriverSet;
use hsc_lcmtypes::channels::names;

use super::clock::ClockMode;
use super::devices::Devices;
use super::estop::{EStopLatch, Raised};
use super::events::LoopEvent;
use super::intent::{IntentValue, Intents, value_at};
use super::io::{
    COMMANDS_PER_TICK, InputChannel, IntentSample, Shared, StatusRecord, TrialParams, WheelRecord,
};
use super::lockstep::Lockstep;
use super::mpc::MpcSlot;
use super::params::LoopParams;
use super::realtime::RealtimeReport;
use super::road::WorldInputs;
use super::sim_hook::WorldHook;
use super::stats::TimingStats;
use super::telemetry::Telemetry;
use super::trial::TrialSlot;
use crate::bus::codes;
use crate::config::{Config, HumanSource};
use crate::fault::{FaultKind, FaultSet};
use crate::safety::{SafetyCounters, SafetyInput, SafetyOutput, SafetyStage};
use crate::state::{DaemonState, Event, StateMachine};
use crate::velocity::VelocityEstimator;

/// The tick running and its loop time: when it was due (the control law's time).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Now {
    /// The tick.
    pub tick: u64,
    /// Loop time, ns since tick 0 was due.
    pub ns: u64,
    /// The same in s.
    pub s: f64,
}

impl Now {
    /// Tick `tick`, due at loop time `scheduled_ns`.
    fn at(tick: u64, scheduled_ns: u64) -> Self {
        Self {
            tick,
            ns: scheduled_ns,
            s: scheduled_ns as f64 * 1e-9,
        }
    }
}

/// What step 4 of a tick hands on to the safety stage.
#[derive(Debug, Clone, Copy)]
struct Sensed {
    rate_rad_s: f64,
    /// Faults the loop itself detected this tick.
    loop_faults: FaultSet,
}

/// What the loop reports when it stops.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LoopSummary {
    /// Ticks run.
    pub ticks: u64,
    /// State-machine state at the end.
    pub final_state: DaemonState,
    /// Wake-up lateness over the run.
    pub lateness: super::stats::Percentiles,
    /// Ticks whose work ran past the next deadline.
    pub overruns: u64,
    /// Ticks that woke later than the late limit.
    pub late_ticks: u64,
    /// Longest tick's work, µs.
    pub max_compute_us: f64,
    /// Longest controller step, µs.
    pub max_mpc_us: f64,
    /// Output records dropped on full queues (real-time clock).
    pub telemetry_dropped: u64,
    /// The same drops per output (their sum is `telemetry_dropped`).
    pub dropped: super::io::DropCounts,
    /// Ticks on which the hard clip acted.
    pub clip_count: u64,
    /// What `--realtime` obtained.
    pub realtime: RealtimeReport,
}

/// The loop thread's state. Generic over the driver set (static dispatch, no allocation).
#[derive(Debug)]
pub struct LoopCore<S: DriverSet> {
    pub(super) p: LoopParams,
    pub(super) shared: Arc<Shared>,
    /// The driver set, the sensors' last samples, the motor (`devices.rs`; its drop guard
    /// leaves the motor disabled whatever happened).
    pub(super) dev: Devices<S>,
    /// The controller and its previews (`mpc.rs`).
    pub(super) mpc: MpcSlot,
    pub(super) sm: StateMachine,
    safety: SafetyStage,
    pub(super) velocity: VelocityEstimator,
    pub(super) timing: TimingStats,
    /// The scenario, the running trial, its controller state, the timeline (`trial.rs`).
    pub(super) trial: TrialSlot,
    /// The intents in use (`intent.rs`).
    pub(super) intents: Intents,
    /// The outputs toward the publisher, in the clock's mode (`telemetry.rs`).
    pub(super) out: Telemetry,
    /// The tick running and its loop time.
    pub(super) now: Now,
    /// Fault conditions present on the last tick (safety stage and loop), for AckFault.
    pub(super) active_faults: FaultSet,
    /// Whether the loop acted on the E-stop flag; a replay's deferred raise (`estop.rs`).
    estop: EStopLatch,
    realtime: RealtimeReport,
    shut_down: bool,
    /// `--lockstep` and `--lockstep-hold` (`lockstep.rs`).
    pub(super) ls: Lockstep,
    /// The driving world's inputs (`world.rs`, `road.rs`).
    pub(super) world_in: WorldInputs,
}

impl<S: DriverSet> LoopCore<S> {
    /// A core ready for tick 0. `scenario`: drive the simulated human and the automation intent
    /// from it (its trial starts at tick 0); `epoch_utime`: wall-clock µs at loop time 0. It
    /// runs in `params.clock` until [`run_loop`](super::run_loop) sets its clock's mode, and
    /// with no simulated world until [`Self::set_world`] gives it one.
    pub fn new(
        cfg: &Config,
        params: LoopParams,
        drivers: S,
        controller: Controller,
        scenario: Option<Scenario>,
        shared: Arc<Shared>,
        epoch_utime: i64,
    ) -> Self {
        let np = params.np;
        let window = (params.status_every_ticks as usize).max(1);
        let trial = TrialSlot::new(&params, scenario, epoch_utime);
        let out = Telemetry::new(
            shared.clone(),
            params.clock,
            params.wheel_decimation,
            params.status_every_ticks,
        );
        Self {
            timing: TimingStats::new(window, params.late_limit_ns),
            velocity: VelocityEstimator::new(params.velocity_cutoff_hz),
            safety: SafetyStage::new(super::params::safety_limits(cfg)),
            sm: StateMachine::new(0.0),
            p: params,
            shared,
            dev: Devices::new(drivers),
            mpc: MpcSlot::new(controller, np),
            trial,
            intents: Intents::default(),
            out,
            now: Now::at(0, 0),
            active_faults: FaultSet::EMPTY,
            estop: EStopLatch::default(),
            realtime: RealtimeReport::default(),
            shut_down: false,
            ls: Lockstep::default(),
            world_in: WorldInputs::default(),
        }
    }

    /// The simulated world the loop steps (None: hardware, whose world advances itself).
    pub fn set_world(&mut self, world: Option<WorldHook<S>>) {
        self.dev.set_world(world);
    }

    /// The clock the loop runs on is of `mode` (set by `run_loop` from its clock).
    pub fn set_clock_mode(&mut self, mode: ClockMode) {
        self.out.set_mode(mode);
    }

    /// Records what `--realtime` obtained (published in HSC_STATUS).
    pub fn set_realtime(&mut self, r: RealtimeReport) {
        self.realtime = r;
    }

    /// The queues and flags this core exchanges with the bus.
    pub fn shared_handle(&self) -> Arc<Shared> {
        self.shared.clone()
    }

    /// The parameters the loop runs with.
    pub fn params(&self) -> &LoopParams {
        &self.p
    }

    /// The state machine's state.
    pub fn state(&self) -> DaemonState {
        self.sm.state()
    }

    /// The driver set the loop runs on.
    pub fn drivers(&mut self) -> &mut S {
        self.dev.drivers_mut()
    }

    /// Lateness, overrun and compute-time statistics so far.
    pub fn timing(&self) -> &TimingStats {
        &self.timing
    }

    /// Records a tick's work time and whether it overran the next deadline.
    pub fn record_work(&mut self, compute_ns: u64, overran: bool) {
        self.timing.record_work(compute_ns, overran);
    }

    /// Latched FAULT_* bits as published.
    pub fn fault_bits(&self) -> i32 {
        codes::fault_bits(self.sm.latched_faults()) | self.dev.bits()
    }

    /// One tick: `scheduled_ns` is when it was due (the control law's time), `actual_ns` when
    /// it started (lateness statistics and the telemetry timestamp). The six steps of the
    /// module docs, one method each.
    pub fn tick(&mut self, tick: u64, scheduled_ns: u64, actual_ns: u64) {
        self.now = Now::at(tick, scheduled_ns);
        self.timing
            .record_lateness(actual_ns.saturating_sub(scheduled_ns));
        if tick == 0 {
            self.start_up();
        }
        self.take_inputs();
        let (human, automation) = self.intents_now();
        self.controller_slot_if_due();
        let sensed = self.sense(human);
        let (input, out) = self.run_safety(automation, sensed);
        self.act_and_publish(scheduled_ns, actual_ns, human, automation, &input, &out);
    }

    /// Step 1: the E-stop flag, the trial commands due this tick, the newest intents and world
    /// inputs (inside a lockstep trial: the ones covering this tick, waited for).
    fn take_inputs(&mut self) {
        self.take_estop();
        if self.holding() {
            // Held between trials: the one command that released this tick (`lockstep.rs`).
            if let Some(cmd) = self.ls.take_held_command() {
                self.apply_command(cmd);
            }
        } else if !self.lockstep_in_trial() || self.lockstep_slot() {
            // Inside a lockstep trial commands, like intents, act only at sample gates.
            for _ in 0..COMMANDS_PER_TICK {
                let Some(cmd) = self.shared.inputs.commands.pop() else {
                    break;
                };
                self.apply_command(cmd);
            }
        }
        self.finish_advance();
        self.estop.commands_applied(&self.shared.inputs);
        if self.lockstep_in_trial() {
            // Intents at the slot tick, world inputs every tick (`lockstep.rs`).
            self.lockstep_wait();
        } else {
            self.take_intents();
            self.take_world();
        }
    }

    /// Step 3: at the first tick of each Ts slot of a trial, the controller slot (`mpc.rs`).
    fn controller_slot_if_due(&mut self) {
        if let Some(trial) = self.trial.running() {
            let since = self.now.tick - trial.start_tick;
            if since % self.p.ticks_per_ts == 0 {
                self.controller_slot(since / self.p.ticks_per_ts);
            }
        }
    }

    /// Step 4: sensors, the velocity estimate and the simulated human's target; the loop's own
    /// faults (overrun, driver errors, grip timeout) latched before the safety stage runs.
    fn sense(&mut self, human: IntentValue) -> Sensed {
        let mut loop_faults = FaultSet::EMPTY;
        // Only while rendering torque: an idle loop that falls behind (start-up, a loaded
        // machine) harms nobody, and latching then would only block arming.
        if self.sm.state().torque_enabled()
            && self.timing.consecutive_overruns >= self.p.overrun_fault_ticks
        {
            loop_faults.insert(FaultKind::Overrun);
        }
        self.read_sensors(&mut loop_faults);
        let rate_rad_s = self
            .velocity
            .update(self.dev.encoder().angle_rad, self.p.period_s());
        self.feed_simulated_human(human, &mut loop_faults);
        self.apply_faults(loop_faults);
        Sensed {
            rate_rad_s,
            loop_faults,
        }
    }

    /// Step 5: the safety stage on tau_A plus the road torque; its faults latch.
    fn run_safety(
        &mut self,
        automation: IntentValue,
        sensed: Sensed,
    ) -> (SafetyInput, SafetyOutput) {
        let road_torque_nm = self.road_torque_now();
        let state = self.sm.state();
        let input = SafetyInput {
            now_s: self.now.s,
            dt_s: self.p.period_s(),
            torque_enabled: state.torque_enabled(),
            sensors_live: state.sensors_live(),
            z_a: self.trial.ctl().z_a,
            theta_a_rad: automation.angle_rad,
            theta_a_rate_rad_s: automation.rate_rad_s,
            wheel_angle_rad: self.dev.encoder().angle_rad,
            wheel_rate_rad_s: sensed.rate_rad_s,
            intent_age_s: self.intent_age_s(),
            encoder_age_s: self.dev.encoder_age_s(self.now.s),
            road_torque_nm,
        };
        let out = self.safety.step(&input);
        self.apply_faults(out.faults);
        self.active_faults = out.faults.union(sensed.loop_faults);
        (input, out)
    }

    /// Step 6: the motor, the simulated world one period on, telemetry.
    fn act_and_publish(
        &mut self,
        scheduled_ns: u64,
        actual_ns: u64,
        human: IntentValue,
        automation: IntentValue,
        input: &SafetyInput,
        out: &SafetyOutput,
    ) {
        let applied_nm = self.drive_motor(out);
        self.step_world();
        let tick = self.now.tick;
        if self.out.wheel_due(tick) {
            let encoder = self.dev.encoder();
            let rec = WheelRecord {
                tick,
                scheduled_ns,
                actual_ns,
                angle_rad: encoder.angle_rad,
                rate_rad_s: input.wheel_rate_rad_s,
                encoder_counts: encoder.counts,
                theta_h_rad: human.angle_rad,
                theta_a_rad: automation.angle_rad,
                torque_requested_nm: out.requested_torque_nm,
                torque_applied_nm: applied_nm,
                grip_force_n: self.dev.grip_n(),
                state: self.sm.state(),
                fault_bits: self.fault_bits(),
                limiter_bits: codes::limiter_bits(out.flags),
            };
            self.out.wheel(rec);
        }
        if self.out.status_due(tick) {
            self.push_status(actual_ns);
        }
    }

    /// Init → Idle; with a scenario, arm and start its trial at once.
    fn start_up(&mut self) {
        self.handle_event(Event::Started, "loop started");
        if self.trial.scripted() {
            self.handle_event(Event::Arm, "sim scenario");
            self.enable_motor_if_needed();
            if self.handle_event(Event::StartTrial, "sim scenario") {
                self.trial.use_configured(&self.p);
                self.begin_trial(0);
            }
        }
    }

    /// The E-stop flag is set and the loop has not acted on it yet.
    pub(super) fn estop_pending(&self) -> bool {
        self.estop.pending(&self.shared.inputs)
    }

    /// Acts on the E-stop flag once (set by HSC_ESTOP or a CMD_ESTOP trial command).
    pub(super) fn take_estop(&mut self) {
        let Some(Raised { seq, via_command }) = self.estop.take(&self.shared.inputs) else {
            return;
        };
        // A CMD_ESTOP is journalled as the trial command it is, when the loop answers it; the
        // flag's own record says when it acted (a replay raises it at that tick).
        let why = if via_command {
            self.out
                .journal(self.now.tick, InputChannel::EStopFlag, seq, 0);
            names::TRIAL_CMD
        } else {
            self.out.journal(self.now.tick, InputChannel::EStop, seq, 0);
            names::ESTOP
        };
        self.handle_event(Event::EStop, why);
    }

    /// Newest intent of each agent, if a new one arrived (latest-value slots: one wait-free
    /// swap each; an intent displaced before the loop took it was counted dropped by the bus).
    pub(super) fn take_intents(&mut self) {
        let newest_h = self.shared.inputs.human.pop();
        let newest_a = self.shared.inputs.automation.pop();
        // With a scenario the intents come from it; bus intents are counted but not used.
        if self.trial.scripted() {
            return;
        }
        if let Some(m) = newest_h {
            self.out.journal(
                self.now.tick,
                InputChannel::HumanIntent,
                m.seq,
                m.recv_utime,
            );
            self.intents.take_human(m, self.now.s);
        }
        if let Some(m) = newest_a {
            self.out.journal(
                self.now.tick,
                InputChannel::AutomationIntent,
                m.seq,
                m.recv_utime,
            );
            self.intents.take_automation(m, self.now.s);
        }
    }

    /// Scenario time of loop time `t_s` (the trial's clock, or the loop's outside a trial).
    fn scenario_time_s(&self, t_s: f64) -> f64 {
        t_s - self.trial.running().map_or(0.0, |t| t.start_s)
    }

    /// Human and automation intent at the current tick.
    fn intents_now(&self) -> (IntentValue, IntentValue) {
        let t = self.now.s;
        if let Some(sc) = self.trial.scenario() {
            let ts = self.scenario_time_s(t);
            let v = |angle_rad, rate_rad_s| IntentValue {
                angle_rad,
                rate_rad_s,
                held: false,
            };
            return (
                v(sc.human_intent_rad(ts), sc.human_intent_rate_rad_s(ts)),
                v(
                    sc.automation_intent_rad(ts),
                    sc.automation_intent_rate_rad_s(ts),
                ),
            );
        }
        let frame = self.trial_frame();
        let at = |m: &Option<IntentSample>| match m {
            // Lockstep trial: in trial time (bit-exact whatever tick the trial started on).
            Some(m) if let Some(f) = frame => value_at(m, f.origin_s(m), f.time_s(self.now.ns)),
            Some(m) => value_at(m, self.trial.timeline().preview_origin_s(m), t),
            None => IntentValue {
                angle_rad: 0.0,
                rate_rad_s: 0.0,
                held: false,
            },
        };
        (at(self.intents.human()), at(self.intents.automation()))
    }

    /// Z_H at controller sample `k` (or now, outside a trial).
    pub(super) fn z_h(&self, k: u64) -> Impedance {
        if let Some(sc) = self.trial.scenario() {
            return sc.z_h_at(k as usize);
        }
        match self.p.human_source {
            HumanSource::Grip => Impedance::new(
                self.p.grip_b_nms_per_rad,
                self.p.grip.k_h_from_force(self.dev.grip_n()).max(0.0),
            ),
            HumanSource::Intent => self.intents.z_h().unwrap_or_default(),
        }
    }

    /// Age of the oldest intent the torque depends on ([`Intents::age_s`]): with the human's
    /// under the adaptive condition inside a trial; 0 with a scenario (it is the intent).
    fn intent_age_s(&self) -> f64 {
        if self.trial.scripted() {
            return 0.0;
        }
        let with_human =
            self.trial.ctl().condition == Condition::Adaptive && self.trial.running().is_some();
        let timeline = self.trial.timeline();
        self.intents
            .age_s(self.now.s, self.out.manual(), &timeline, with_human)
    }

    /// Controller sample the current tick belongs to (0 outside a trial).
    pub(super) fn current_sample(&self) -> u64 {
        self.trial.sample_of(self.now.tick, self.p.ticks_per_ts)
    }

    pub(super) fn push_status(&mut self, actual_ns: u64) {
        let c = self.safety.counters();
        let (road_age_s, sim_human_age_s) = self.world_in.ages_s(self.p.road_from_bus, self.now.s);
        let world = self.world_in.status();
        // Numbered whether or not the queue takes it: a dropped status is a gap in seq.
        let seq = self.out.next_status_seq();
        let rec = StatusRecord {
            seq,
            tick: self.now.tick,
            actual_ns,
            state: self.sm.state(),
            fault_bits: self.fault_bits(),
            condition: self.trial.ctl().condition,
            trial_id: self.trial.wire_id(),
            period_us: self.p.period_ns as f64 / 1000.0,
            window: self.timing.take_window(),
            overruns: self.timing.overruns,
            late_ticks: self.timing.late_ticks,
            clip_count: c.clip_count,
            clip_peak_nm: c.peak_abs_torque_nm,
            human_preview_held: self.trial.ctl().human_preview_held,
            automation_preview_held: self.trial.ctl().automation_preview_held,
            realtime_flags: self.realtime.flags(),
            road_torque_nm: world.road_torque_nm,
            road_age_s,
            road_stale: world.road_stale,
            sim_human_active: world.sim_human_active,
            sim_human_stale: world.sim_human_stale,
            sim_human_age_s,
        };
        self.out.status(rec);
    }

    /// A mid-session replay (`crate::replay::Resume`): the seqs of the next HSC_EVENT and
    /// HSC_STATUS records.
    pub(crate) fn resume_seqs(&mut self, event_seq: i64, status_seq: i64) {
        self.out.resume_seqs(event_seq, status_seq);
    }

    /// A mid-session replay: the hard clip's cumulative counters (status_t.clip_count,
    /// clip_peak_nm) so far.
    pub(crate) fn resume_clip_counters(&mut self, clip_count: u64, clip_peak_nm: f64) {
        let c = self.safety.counters();
        self.safety.set_counters(SafetyCounters {
            clip_count,
            peak_abs_torque_nm: clip_peak_nm,
            ..c
        });
    }

    /// A replay only: the recorded loop saw the flag of CMD_ESTOP `seq` after this tick's
    /// commands (while it waited inside a lockstep trial), so it is raised there.
    pub(crate) fn raise_estop_after_commands(&mut self, seq: i64) {
        self.estop.raise_after_commands(seq);
    }

    /// A mid-session replay (`crate::replay::Resume`): whether the previews in use before its
    /// first tick held their last sample.
    pub(crate) fn resume_previews_held(&mut self, human: bool, automation: bool) {
        self.trial.set_previews_held(human, automation);
    }

    /// A mid-session replay: the condition fields in force before its first tick (no trial
    /// runs yet, so they also set the impedance rendered).
    pub(crate) fn resume_trial_params(&mut self, p: &TrialParams) {
        self.trial.take_params(p);
    }

    /// Zero torque, motor disabled, a last status. Idempotent; also run on drop.
    pub fn shutdown(&mut self) -> LoopSummary {
        if !self.shut_down {
            self.shut_down = true;
            self.dev.force_disable();
            self.emit(LoopEvent::Shutdown);
            self.push_status(self.now.ns);
        }
        let c = self.safety.counters();
        LoopSummary {
            ticks: self.now.tick + 1,
            final_state: self.sm.state(),
            lateness: self.timing.run_percentiles(),
            overruns: self.timing.overruns,
            late_ticks: self.timing.late_ticks,
            max_compute_us: self.timing.max_compute_ns as f64 / 1000.0,
            max_mpc_us: self.timing.max_mpc_ns as f64 / 1000.0,
            telemetry_dropped: self.shared.outputs.dropped_total(),
            dropped: self.shared.outputs.drops.snapshot(),
            clip_count: c.clip_count,
            realtime: self.realtime,
        }
    }
}
