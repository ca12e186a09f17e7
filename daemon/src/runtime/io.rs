//! What crosses between the bus tasks and the loop thread: plain records in bounded wait-free
//! single-producer single-consumer queues ([`Spsc`], preallocated at start) and latest-value
//! slots for the intents ([`Latest`]); see `spsc.rs` for why the loop can never wait for another
//! thread's progress on them. The loop only ever takes inputs and pushes outputs (see
//! [`push_counted`] for the one exception, the manual clock's back-pressure). A full output
//! queue drops the record and counts it per queue ([`OutputDrops`]); events and statuses carry
//! the seq the loop gave them, so a drop is also a gap on the bus.
//!
//! Under lockstep the two sides also wake each other ([`ThreadWaker`]): the loop wakes the
//! publisher when it starts waiting for the bus, the bus tasks wake the loop when they hand it
//! an input. On the real-time clock neither waker is registered and nothing changes.

use std::sync::atomic::{AtomicBool, AtomicI64, AtomicU64, Ordering};
use std::sync::{Arc, OnceLock};
use std::thread::Thread;
use std::time::{Duration, Instant};

use hsc_control::{Condition, Controller, CostTerms, Impedance, Solver};
use hsc_lcmtypes::channels::names;

pub use super::spsc::{Latest, Spsc};
use crate::state::DaemonState;

/// Longest intent preview accepted (human_intent_t.n is 1..1000).
pub const MAX_PREVIEW: usize = 1000;
/// FIFO of trial commands.
pub const COMMAND_QUEUE: usize = 64;
/// Commands applied per tick at most (the rest wait for the next tick).
pub const COMMANDS_PER_TICK: usize = 8;
/// FIFO of road-torque and of sim-human messages: a lockstep world may send a block of many
/// messages at once (e.g. 100 ticks at valid_ticks = 1), which the loop takes tick by tick.
pub const WORLD_QUEUE: usize = 1024;
/// Messages of each world input the loop takes at most per tick outside a lockstep trial
/// (keeping the newest); the rest wait for the next tick.
pub const WORLD_PER_TICK: usize = 64;

/// A thread that waits in a timed `std::thread::park_timeout` and that another thread may wake
/// early. Empty until that thread registers itself ([`Self::register_current`]); waking an
/// empty one does nothing (one atomic load). Waking a registered one is `Thread::unpark`: an
/// atomic swap of its park token, plus a futex wake only when it is parked — it never blocks
/// and never allocates, so the loop thread may call it. A wake is never lost: one that comes
/// before the park makes the park return at once. The woken thread always re-checks what it
/// waits for (a park may also end by its timeout or spuriously).
#[derive(Debug, Default)]
pub struct ThreadWaker(OnceLock<Thread>);

impl ThreadWaker {
    /// Registers the calling thread (once; a later call from any thread is ignored).
    pub fn register_current(&self) {
        let _ = self.0.set(std::thread::current());
    }

    /// A thread is registered.
    pub fn is_registered(&self) -> bool {
        self.0.get().is_some()
    }

    /// Wakes the registered thread from its park (or makes its next park return at once).
    pub fn wake(&self) {
        if let Some(t) = self.0.get() {
            t.unpark();
        }
    }
}

/// A validated HSC_ROAD_TORQUE as the loop consumes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoadSample {
    /// Sender's message seq (increasing per source; the bus rejects a repeat or a step back).
    pub seq: i64,
    /// When the bus accepted it, µs since the Unix epoch.
    pub recv_utime: i64,
    /// First tick it is for, -1 = apply on arrival.
    pub tick: i64,
    /// Ticks from `tick` it covers, >= 1.
    pub valid_ticks: u32,
    /// Trial the message belongs to, -1 = none.
    pub trial_id: i32,
    /// `[road] gain` × torque_nm, clipped to ±`[road] max_nm`, N·m.
    pub torque_nm: f64,
}

/// A validated HSC_SIM_HUMAN as the loop consumes it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SimHumanSample {
    /// Sender's message seq (increasing per source).
    pub seq: i64,
    /// When the bus accepted it, µs since the Unix epoch.
    pub recv_utime: i64,
    /// First tick it is for, -1 = apply on arrival.
    pub tick: i64,
    /// Ticks from `tick` it covers, >= 1.
    pub valid_ticks: u32,
    /// Trial the message belongs to, -1 = none.
    pub trial_id: i32,
    /// Wheel angle the simulated human steers toward, rad (positive counter-clockwise).
    pub target_angle_rad: f64,
    /// Rate of the target at `tick`, rad/s (extrapolates the target over the ticks covered).
    pub target_rate_rad_s: f64,
    /// The Z_H the hands act through, [B_H, K_H].
    pub z_h: Impedance,
}

/// A validated intent as the loop consumes it.
#[derive(Debug, Clone, Copy)]
pub struct IntentSample {
    /// Sender's message seq.
    pub seq: i64,
    /// Sender's build time, µs since the Unix epoch.
    pub utime: i64,
    /// When the bus accepted it, µs since the Unix epoch.
    pub recv_utime: i64,
    /// Sender's time of `preview[0]`, µs since the Unix epoch (used when `preview_start_sample` is
    /// -1).
    pub preview_start_utime: i64,
    /// Controller sample of `preview[0]`, or -1 (align by time).
    pub preview_start_sample: i64,
    /// Spacing of the preview samples, s (> 0).
    pub ts_s: f64,
    /// Valid samples in `angles_rad`, 1..=MAX_PREVIEW.
    pub n: usize,
    /// The preview: intended wheel angles, rad, one per `ts_s`; only the first `n` are valid.
    pub angles_rad: [f64; MAX_PREVIEW],
    /// Human intents: the scripted Z_H = [B_H, K_H].
    pub z_h: Option<Impedance>,
}

impl IntentSample {
    /// The valid part of the preview.
    pub fn preview(&self) -> &[f64] {
        &self.angles_rad[..self.n.min(MAX_PREVIEW)]
    }
}

/// Trial-command codes (trial_cmd_t.CMD_*).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum CommandKind {
    /// Enable torque (IDLE → ARMED).
    Arm,
    /// Disable torque (back to IDLE).
    Disarm,
    /// Start a trial with the command's [`TrialParams`].
    StartTrial,
    /// End the running trial.
    StopTrial,
    /// Change the running trial's condition ([`TrialParams`]).
    SetCondition,
    /// Clear a latched fault (FAULTED → IDLE) once its cause is gone.
    AckFault,
    /// No state change; answered with an event (a liveness check, and the lockstep hold's target
    /// time).
    Ping,
    /// E-stop: handled like HSC_ESTOP (the bus also sets [`Inputs::estop`]), never refused.
    EStop,
}

impl CommandKind {
    /// The kind of a trial_cmd_t.command code; None for an unknown code (the bus rejects it).
    pub fn from_wire(code: i8) -> Option<Self> {
        use hsc_lcmtypes::hsc::trial_cmd_t as T;
        Some(match code {
            T::CMD_ARM => Self::Arm,
            T::CMD_DISARM => Self::Disarm,
            T::CMD_START_TRIAL => Self::StartTrial,
            T::CMD_STOP_TRIAL => Self::StopTrial,
            T::CMD_SET_CONDITION => Self::SetCondition,
            T::CMD_ACK_FAULT => Self::AckFault,
            T::CMD_PING => Self::Ping,
            T::CMD_ESTOP => Self::EStop,
            _ => return None,
        })
    }

    /// The code's name as in trial_cmd_t.lcm (`CMD_` dropped), for events and logs.
    pub const fn name(self) -> &'static str {
        match self {
            Self::Arm => "ARM",
            Self::Disarm => "DISARM",
            Self::StartTrial => "START_TRIAL",
            Self::StopTrial => "STOP_TRIAL",
            Self::SetCondition => "SET_CONDITION",
            Self::AckFault => "ACK_FAULT",
            Self::Ping => "PING",
            Self::EStop => "ESTOP",
        }
    }
}

/// Condition fields of START_TRIAL / SET_CONDITION, validated by the bus.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrialParams {
    /// Which Z_A the trial uses (fixed or the MPC's).
    pub condition: Condition,
    /// Safety floor ε: the least total torque along the human's direction, N·m.
    pub eps_nm: f64,
    /// The MPC solver the trial's controller uses.
    pub solver: Solver,
    /// Z_A of the fixed condition and Z_A(0) of the adaptive one.
    pub fixed_z_a: Impedance,
    /// Trial id the command names; it goes into every record of the trial.
    pub trial_id: i32,
}

/// A trial command for the loop. Commands the bus refused are forwarded too (with `verdict`
/// an error) so that the loop, the single source of HSC_EVENT numbering, answers every one.
#[derive(Debug)]
pub struct LoopCommand {
    /// trial_cmd_t.seq as received (event_t.cmd_seq of the answer).
    pub seq: i64,
    /// trial_cmd_t.command as received.
    pub command: i8,
    /// Accepted by validation, or (event_t.REASON_*, why).
    pub verdict: Result<CommandKind, (i16, &'static str)>,
    /// Condition fields, for accepted START_TRIAL / SET_CONDITION only.
    pub params: Option<TrialParams>,
    /// For START_TRIAL / SET_CONDITION: a controller built off the RT thread with the
    /// command's eps and solver (building allocates; swapping a Box does not).
    pub controller: Option<Box<Controller>>,
    /// When the bus accepted it, µs since the Unix epoch.
    pub recv_utime: i64,
    /// trial_cmd_t.utime as sent (a CMD_PING's target time with `--lockstep-hold`).
    pub utime: i64,
}

/// Bus → loop.
#[derive(Debug)]
pub struct Inputs {
    /// Latest value: the bus `force_push`es (a displaced unread intent is counted in
    /// `*_intent_dropped`), the loop takes the newest once per tick.
    pub human: Latest<IntentSample>,
    /// Latest value, like `human` (HSC_AUTOMATION_INTENT).
    pub automation: Latest<IntentSample>,
    /// Trial commands in arrival order, [`COMMAND_QUEUE`] deep; the loop applies at most
    /// [`COMMANDS_PER_TICK`] per tick.
    pub commands: Spsc<LoopCommand>,
    /// FIFOs (not latest-value slots: a lockstep block is many messages, each needed at its own
    /// ticks). Outside a lockstep trial the loop drains them and keeps the newest.
    pub road: Spsc<RoadSample>,
    /// HSC_SIM_HUMAN targets, a FIFO like `road`.
    pub sim_human: Spsc<SimHumanSample>,
    /// Set by the bus on any valid estop_t; never cleared (leaving E-stop needs a restart).
    /// A flag rather than a queue entry so that no queue state can delay or lose it.
    pub estop: AtomicBool,
    /// seq of the estop_t (or CMD_ESTOP trial command) that set the flag (for the event).
    pub estop_seq: AtomicI64,
    /// The flag was set by a CMD_ESTOP on HSC_TRIAL_CMD rather than by HSC_ESTOP (the
    /// transition names its channel; the command itself is journalled and answered).
    pub estop_via_command: AtomicBool,
    /// Controllers the loop swapped out, dropped by the publisher thread (freeing is not
    /// RT-safe). Loop → publisher, like the outputs.
    pub retired: Spsc<Box<Controller>>,
    /// The loop thread while lockstep is on (registered by `run_loop`; empty on the real-time
    /// clock): the bus tasks wake it after every input they hand over, so a lockstep wait ends
    /// when its input arrives rather than at its next poll (`lockstep.rs`).
    pub wake_loop: ThreadWaker,
}

impl Default for Inputs {
    fn default() -> Self {
        Self {
            human: Latest::new(),
            automation: Latest::new(),
            commands: Spsc::to_loop(COMMAND_QUEUE),
            road: Spsc::to_loop(WORLD_QUEUE),
            sim_human: Spsc::to_loop(WORLD_QUEUE),
            estop: AtomicBool::new(false),
            estop_seq: AtomicI64::new(-1),
            estop_via_command: AtomicBool::new(false),
            retired: Spsc::from_loop(COMMAND_QUEUE),
            wake_loop: ThreadWaker::default(),
        }
    }
}

impl Inputs {
    /// Raises the E-stop flag for estop_t or trial command `seq` (`via_command`: a CMD_ESTOP
    /// on HSC_TRIAL_CMD) unless it is up already (the first one is the one the event names).
    /// Returns whether this call raised it.
    pub fn raise_estop(&self, seq: i64, via_command: bool) -> bool {
        if self.estop_raised() {
            return false;
        }
        self.estop_seq.store(seq, Ordering::Release);
        if via_command {
            self.estop_via_command.store(true, Ordering::Release);
        }
        self.estop.store(true, Ordering::Release);
        true
    }

    /// The E-stop flag is up.
    pub fn estop_raised(&self) -> bool {
        self.estop.load(Ordering::Acquire)
    }

    /// Times the loop found one of its input ends held by another thread (0 unless misused).
    pub fn loop_busy(&self) -> u64 {
        self.human.loop_busy()
            + self.automation.loop_busy()
            + self.commands.loop_busy()
            + self.road.loop_busy()
            + self.sim_human.loop_busy()
            + self.retired.loop_busy()
    }
}

/// One HSC_WHEEL_STATE.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct WheelRecord {
    /// Control-loop tick, 0 at loop start.
    pub tick: u64,
    /// When the tick was due, ns of loop time.
    pub scheduled_ns: u64,
    /// When the tick started, ns of loop time (minus `scheduled_ns`: its lateness).
    pub actual_ns: u64,
    /// Wheel angle from the encoder, rad.
    pub angle_rad: f64,
    /// Filtered wheel rate, rad/s.
    pub rate_rad_s: f64,
    /// Raw encoder counts, 0 at the start angle.
    pub encoder_counts: i64,
    /// Human intent angle θ_H used this tick, rad.
    pub theta_h_rad: f64,
    /// Automation intent angle θ_A used this tick, rad.
    pub theta_a_rad: f64,
    /// Torque asked for before the safety stage (τ_A plus the road torque), N·m.
    pub torque_requested_nm: f64,
    /// Torque written to the motor after the safety stage, N·m.
    pub torque_applied_nm: f64,
    /// Grip-force sensor reading, N.
    pub grip_force_n: f64,
    /// Daemon state at the tick.
    pub state: DaemonState,
    /// wheel_state_t.FAULT_* bits latched.
    pub fault_bits: i32,
    /// wheel_state_t.LIMIT_* bits of the limiters that changed the torque this tick.
    pub limiter_bits: i32,
}

/// One HSC_AUTHORITY (one controller step).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AuthorityRecord {
    /// Tick of the step.
    pub tick: u64,
    /// Loop time of the tick, ns.
    pub loop_ns: u64,
    /// Controller step number, +1 per step (authority_t.step; a dropped record is a gap).
    pub step: u64,
    /// Z_H = [B_H, K_H] the step assumed.
    pub z_h: Impedance,
    /// Z_A(k+1).
    pub z_a_next: Impedance,
    /// Diagnostic Γ_A(k+1) (`hsc_control::StepOutput::gamma`).
    pub gamma: Impedance,
    /// Human torque τ_H, N·m.
    pub tau_h_nm: f64,
    /// Automation torque τ_A, N·m.
    pub tau_a_nm: f64,
    /// Safety floor ε of the trial, N·m.
    pub eps_nm: f64,
    /// The cost J at the chosen horizon vector, by term.
    pub cost: CostTerms,
    /// Solver active-set size (`hsc_control::StepOutput::active_set_size`).
    pub active_set_size: usize,
    /// Solver iterations (`hsc_control::StepOutput::iterations`).
    pub iterations: usize,
    /// Time the step's solve took, ns (monotonic clock).
    pub solver_time_ns: u64,
    /// An intent preview was shorter than the horizon (or missing) and its last value was held.
    pub preview_held: bool,
    /// Condition of the trial.
    pub condition: Condition,
    /// Solver that made the step.
    pub solver: Solver,
    /// Trial of the step, -1 = none.
    pub trial_id: i32,
}

/// One HSC_EVENT.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EventRecord {
    /// event_t.seq, given by the loop when it emits the event (before the queue), so an event
    /// dropped on a full queue is a gap a listener sees.
    pub seq: i64,
    /// Tick the event happened at.
    pub tick: u64,
    /// Loop time of the tick, ns.
    pub loop_ns: u64,
    /// event_t.KIND_*.
    pub kind: i8,
    /// State before the event.
    pub from: DaemonState,
    /// State after it (= `from` when the state did not change).
    pub to: DaemonState,
    /// wheel_state_t.FAULT_* bits latched at the event.
    pub fault_bits: i32,
    /// seq of the trial command the event answers, -1 if none.
    pub cmd_seq: i64,
    /// trial_cmd_t.command of that command, 0 if none.
    pub command: i8,
    /// event_t.REASON_*.
    pub reason: i16,
    /// What the event is about (an Event or command name), for the text.
    pub subject: &'static str,
    /// Detail (a reject code, fault name, ...), for the text.
    pub detail: &'static str,
    /// Trial at the event, -1 = none.
    pub trial_id: i32,
    /// Condition at the event.
    pub condition: Condition,
}

/// The loop's half of one HSC_STATUS; the publisher adds the bus counters.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StatusRecord {
    /// status_t.seq, given by the loop when it makes the record (a dropped status is a gap).
    pub seq: i64,
    /// Tick the status is for.
    pub tick: u64,
    /// Loop time of the tick, ns (utime = epoch + this).
    pub actual_ns: u64,
    /// Daemon state.
    pub state: DaemonState,
    /// wheel_state_t.FAULT_* bits latched.
    pub fault_bits: i32,
    /// Condition of the trial in use.
    pub condition: Condition,
    /// Trial running, -1 = none.
    pub trial_id: i32,
    /// Configured loop period, µs.
    pub period_us: f64,
    /// Wake-up lateness over the ticks since the previous status.
    pub window: crate::runtime::stats::Percentiles,
    /// Ticks whose work overran the next deadline, cumulative.
    pub overruns: u64,
    /// Ticks that woke later than the lateness limit, cumulative.
    pub late_ticks: u64,
    /// Ticks on which the hard torque clip was active, cumulative.
    pub clip_count: u64,
    /// Largest torque magnitude requested at the hard clip, N·m (before clipping).
    pub clip_peak_nm: f64,
    /// The newest human preview was shorter than the horizon (last sample held).
    pub human_preview_held: bool,
    /// The same for the automation preview.
    pub automation_preview_held: bool,
    /// status_t.RT_* bits.
    pub realtime_flags: i32,
    /// The road torque added this tick, N·m (status_t.road_torque_nm).
    pub road_torque_nm: f64,
    /// Loop time since the road value in use became valid, s; None if none.
    pub road_age_s: Option<f64>,
    /// `[road] source = bus` and no fresh value is in use (none yet, or fading after the stale
    /// timeout).
    pub road_stale: bool,
    /// The simulated human follows HSC_SIM_HUMAN this tick.
    pub sim_human_active: bool,
    /// HSC_SIM_HUMAN targets came in but the newest is stale: the intent-driven human acts.
    pub sim_human_stale: bool,
    /// Loop time since the sim-human target in use became valid, s; None if none.
    pub sim_human_age_s: Option<f64>,
}

/// Which input an [`AppliedRecord`] is about.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum InputChannel {
    /// HSC_HUMAN_INTENT.
    HumanIntent,
    /// HSC_AUTOMATION_INTENT.
    AutomationIntent,
    /// HSC_TRIAL_CMD.
    TrialCmd,
    /// HSC_ESTOP.
    EStop,
    /// HSC_ROAD_TORQUE, journalled when the loop takes it off its queue (the tick it was taken
    /// at, whatever it then did with it: held, set aside for a later tick, skipped).
    RoadTorque,
    /// HSC_SIM_HUMAN, journalled like [`Self::RoadTorque`].
    SimHuman,
    /// The E-stop flag of a CMD_ESTOP acted on (the bus sets it on receipt, before the loop
    /// answers the command; inside a lockstep trial that is ticks before the command's own
    /// record). Its `seq` is the command's; it has no payload of its own.
    EStopFlag,
}

/// The journal's pseudo-channel of [`InputChannel::EStopFlag`].
pub const ESTOP_FLAG: &str = "estop_flag";

impl InputChannel {
    /// The bus channel name the journal writes (or [`ESTOP_FLAG`]).
    pub const fn channel(self) -> &'static str {
        match self {
            Self::HumanIntent => names::HUMAN_INTENT,
            Self::AutomationIntent => names::AUTOMATION_INTENT,
            Self::TrialCmd => names::TRIAL_CMD,
            Self::EStop => names::ESTOP,
            Self::RoadTorque => names::ROAD_TORQUE,
            Self::SimHuman => names::SIM_HUMAN,
            Self::EStopFlag => ESTOP_FLAG,
        }
    }
}

/// "This input took effect at this tick": the replay journal.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct AppliedRecord {
    /// Tick the input took effect at.
    pub tick: u64,
    /// Its channel.
    pub channel: InputChannel,
    /// The message's seq (for [`InputChannel::EStopFlag`], the command's).
    pub seq: i64,
    /// When the bus accepted it, µs since the Unix epoch.
    pub recv_utime: i64,
}

/// Output records dropped on a full loop → publisher queue, per queue, cumulative
/// (status_t.*_dropped; their sum is status_t.telemetry_dropped). Written by the loop only.
#[derive(Debug, Default)]
pub struct OutputDrops {
    /// HSC_WHEEL_STATE records.
    pub wheel: AtomicU64,
    /// HSC_AUTHORITY records.
    pub authority: AtomicU64,
    /// HSC_EVENT records.
    pub events: AtomicU64,
    /// HSC_STATUS records.
    pub status: AtomicU64,
    /// Replay-journal records ([`AppliedRecord`]).
    pub applied: AtomicU64,
}

/// A snapshot of [`OutputDrops`].
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct DropCounts {
    /// status_t.wheel_state_dropped.
    pub wheel: u64,
    /// status_t.authority_dropped.
    pub authority: u64,
    /// status_t.event_dropped.
    pub events: u64,
    /// status_t.status_dropped.
    pub status: u64,
    /// status_t.journal_dropped.
    pub applied: u64,
}

impl DropCounts {
    /// Every drop (status_t.telemetry_dropped).
    pub fn total(&self) -> u64 {
        self.wheel + self.authority + self.events + self.status + self.applied
    }
}

impl OutputDrops {
    /// Reads every counter (relaxed: each is exact, the set is not one instant).
    pub fn snapshot(&self) -> DropCounts {
        let ld = |a: &AtomicU64| a.load(Ordering::Relaxed);
        DropCounts {
            wheel: ld(&self.wheel),
            authority: ld(&self.authority),
            events: ld(&self.events),
            status: ld(&self.status),
            applied: ld(&self.applied),
        }
    }
}

/// Loop → publisher. The loop pushes with the `push_*` methods (which count drops per queue);
/// the publisher pops the queues directly.
#[derive(Debug)]
pub struct Outputs {
    /// Wheel states, `wheel_capacity` deep (at least 16).
    pub wheel: Spsc<WheelRecord>,
    /// One record per controller step.
    pub authority: Spsc<AuthorityRecord>,
    /// Events, seq given by the loop.
    pub events: Spsc<EventRecord>,
    /// The loop's halves of the statuses.
    pub status: Spsc<StatusRecord>,
    /// Replay-journal records.
    pub applied: Spsc<AppliedRecord>,
    /// Records dropped because their queue was full.
    pub drops: OutputDrops,
    /// The publisher thread on the manual clock (registered by `publish::run`; empty on the
    /// real-time clock, whose publisher only ever sleeps): the loop wakes it when it starts a
    /// lockstep wait, so the records the bus side waits for go out at once.
    pub wake_publisher: ThreadWaker,
}

impl Outputs {
    /// Queues sized for about half a second of 1 kHz telemetry.
    pub fn new(wheel_capacity: usize) -> Self {
        Self {
            wheel: Spsc::from_loop(wheel_capacity.max(16)),
            authority: Spsc::from_loop(256),
            events: Spsc::from_loop(1024),
            status: Spsc::from_loop(64),
            applied: Spsc::from_loop(1024),
            drops: OutputDrops::default(),
            wake_publisher: ThreadWaker::default(),
        }
    }

    /// Every record dropped so far, all queues (status_t.telemetry_dropped).
    pub fn dropped_total(&self) -> u64 {
        self.drops.snapshot().total()
    }

    /// Times the loop found one of its output ends held by another thread (0 unless misused;
    /// each such record is also a counted drop).
    pub fn loop_busy(&self) -> u64 {
        self.wheel.loop_busy()
            + self.authority.loop_busy()
            + self.events.loop_busy()
            + self.status.loop_busy()
            + self.applied.loop_busy()
    }

    /// Queues a wheel state; see [`push_counted`] for `wait`.
    pub fn push_wheel(&self, rec: WheelRecord, wait: bool) {
        push_counted(&self.wheel, &self.drops.wheel, rec, wait);
    }

    /// Queues an authority record; see [`push_counted`] for `wait`.
    pub fn push_authority(&self, rec: AuthorityRecord, wait: bool) {
        push_counted(&self.authority, &self.drops.authority, rec, wait);
    }

    /// Queues an event; see [`push_counted`] for `wait`.
    pub fn push_event(&self, rec: EventRecord, wait: bool) {
        push_counted(&self.events, &self.drops.events, rec, wait);
    }

    /// Queues a status; see [`push_counted`] for `wait`.
    pub fn push_status(&self, rec: StatusRecord, wait: bool) {
        push_counted(&self.status, &self.drops.status, rec, wait);
    }

    /// Queues a journal record; see [`push_counted`] for `wait`.
    pub fn push_applied(&self, rec: AppliedRecord, wait: bool) {
        push_counted(&self.applied, &self.drops.applied, rec, wait);
    }
}

/// Pushes a record. Real time (`wait` false): a full queue drops the record and counts it in
/// `dropped`; the loop never blocks. Manual clock (`wait` true): nobody waits on the deadlines,
/// so the loop yields until the publisher made room (up to a second, then drops and counts): a
/// simulated run loses nothing however fast it runs. This is the one place the loop waits for
/// another thread, and only on the manual clock (no deadline to miss). It does not wake the
/// publisher ([`Outputs::wake_publisher`]): a free-running manual clock (outside a lockstep
/// trial, without `--lockstep-hold`) is paced by the publisher's idle wait, and waking it here
/// made that free run flood the bus with wheel states (≈ 130 k/s) until listeners lost messages.
pub fn push_counted<T>(q: &Spsc<T>, dropped: &AtomicU64, item: T, wait: bool) {
    let mut item = item;
    let mut started: Option<Instant> = None;
    loop {
        match q.push(item) {
            Ok(()) => return,
            Err(back) => item = back,
        }
        if !wait || started.get_or_insert_with(Instant::now).elapsed() > Duration::from_secs(1) {
            dropped.fetch_add(1, Ordering::Relaxed);
            return;
        }
        std::thread::yield_now();
    }
}

/// Counters of one input channel, written by its bus task, read by the publisher.
#[derive(Debug)]
pub struct ChannelCounters {
    /// Messages received, accepted or not (status_t.*_received).
    pub received: AtomicU64,
    /// Messages refused by validation: fingerprint, non-finite, range, seq (status_t.*_rejected).
    pub rejected: AtomicU64,
    /// Valid messages lost to a full queue to the loop, or intents displaced unread
    /// (status_t.*_dropped).
    pub dropped: AtomicU64,
    /// recv_utime of the newest accepted message, -1 if none yet.
    pub last_accepted_utime: AtomicI64,
}

impl Default for ChannelCounters {
    fn default() -> Self {
        Self {
            received: AtomicU64::new(0),
            rejected: AtomicU64::new(0),
            dropped: AtomicU64::new(0),
            last_accepted_utime: AtomicI64::new(-1),
        }
    }
}

/// All input counters.
#[derive(Debug, Default)]
pub struct BusCounters {
    /// HSC_HUMAN_INTENT.
    pub human_intent: ChannelCounters,
    /// HSC_AUTOMATION_INTENT.
    pub automation_intent: ChannelCounters,
    /// HSC_TRIAL_CMD.
    pub trial_cmd: ChannelCounters,
    /// HSC_ESTOP.
    pub estop: ChannelCounters,
    /// HSC_ROAD_TORQUE.
    pub road_torque: ChannelCounters,
    /// HSC_SIM_HUMAN.
    pub sim_human: ChannelCounters,
    /// Accepted road torques whose gain × torque was clipped to `[road] max_nm`.
    pub road_torque_clipped: AtomicU64,
    /// Road torques received with `[road] source = none`.
    pub road_torque_ignored: AtomicU64,
    /// Sim-human messages received on the hardware set or with `[sim_human] source = intent`.
    pub sim_human_ignored: AtomicU64,
}

/// Everything the loop thread and the bus side share.
#[derive(Debug)]
pub struct Shared {
    /// Bus → loop.
    pub inputs: Inputs,
    /// Loop → publisher.
    pub outputs: Outputs,
    /// Input counters, bus tasks → publisher.
    pub counters: BusCounters,
    /// Set by SIGINT/SIGTERM (or the app); the loop shuts down cleanly at its next tick.
    pub stop: Arc<AtomicBool>,
    /// Set by the loop thread once it has stopped (motor disabled).
    pub loop_done: AtomicBool,
}

impl Shared {
    /// Times the loop found one of its queue ends held by another thread (0 unless something
    /// misuses the loop's ends; see `spsc.rs`).
    pub fn loop_busy(&self) -> u64 {
        self.inputs.loop_busy() + self.outputs.loop_busy()
    }

    /// Preallocates every queue; `wheel_capacity` sizes the wheel-state queue ([`Outputs::new`]).
    pub fn new(wheel_capacity: usize) -> Self {
        Self {
            inputs: Inputs::default(),
            outputs: Outputs::new(wheel_capacity),
            counters: BusCounters::default(),
            stop: Arc::new(AtomicBool::new(false)),
            loop_done: AtomicBool::new(false),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn realtime_push_drops_and_counts_when_full() {
        let dropped = AtomicU64::new(0);
        let q: Spsc<u32> = Spsc::from_loop(2);
        push_counted(&q, &dropped, 1, false);
        push_counted(&q, &dropped, 2, false);
        push_counted(&q, &dropped, 3, false);
        assert_eq!(dropped.load(Ordering::Relaxed), 1);
        assert_eq!((q.pop(), q.pop(), q.pop()), (Some(1), Some(2), None));
    }

    #[test]
    fn manual_push_waits_for_room() {
        let dropped = Arc::new(AtomicU64::new(0));
        let q = Arc::new(Spsc::<u32>::from_loop(1));
        push_counted(&q, &dropped, 1, true);
        let (d2, q2) = (dropped.clone(), q.clone());
        let t = std::thread::spawn(move || push_counted(&q2, &d2, 2, true));
        std::thread::sleep(Duration::from_millis(20));
        assert_eq!(q.pop(), Some(1));
        t.join().ok();
        assert_eq!(q.pop(), Some(2));
        assert_eq!(dropped.load(Ordering::Relaxed), 0);
    }

    #[test]
    fn each_output_counts_its_own_drops_and_the_total_is_their_sum() {
        let out = Outputs::new(16);
        for _ in 0..out.status.capacity() + 3 {
            out.push_status(status(), false);
        }
        let applied = AppliedRecord {
            tick: 0,
            channel: InputChannel::EStop,
            seq: 0,
            recv_utime: 0,
        };
        for _ in 0..out.applied.capacity() + 2 {
            out.push_applied(applied, false);
        }
        let d = out.drops.snapshot();
        assert_eq!((d.status, d.applied), (3, 2));
        assert_eq!((d.wheel, d.authority, d.events), (0, 0, 0));
        assert_eq!(out.dropped_total(), 5);
        assert_eq!(d.total(), 5);
    }

    fn status() -> StatusRecord {
        StatusRecord {
            seq: 0,
            tick: 0,
            actual_ns: 0,
            state: DaemonState::Idle,
            fault_bits: 0,
            condition: hsc_control::Condition::Fixed,
            trial_id: -1,
            period_us: 1000.0,
            window: crate::runtime::stats::Percentiles::default(),
            overruns: 0,
            late_ticks: 0,
            clip_count: 0,
            clip_peak_nm: 0.0,
            human_preview_held: false,
            automation_preview_held: false,
            realtime_flags: 0,
            road_torque_nm: 0.0,
            road_age_s: None,
            road_stale: false,
            sim_human_active: false,
            sim_human_stale: false,
            sim_human_age_s: None,
        }
    }

    /// A wake that comes before the park is kept (the park returns at once); one from another
    /// thread ends a long park early; an unregistered waker wakes nobody.
    #[test]
    fn a_thread_waker_is_never_lost_and_ends_a_park_early() {
        ThreadWaker::default().wake();
        let w = Arc::new(ThreadWaker::default());
        w.register_current();
        assert!(w.is_registered());
        w.wake();
        let t = Instant::now();
        std::thread::park_timeout(Duration::from_secs(10));
        assert!(
            t.elapsed() < Duration::from_secs(5),
            "the early wake was lost"
        );
        let w2 = w.clone();
        let waker = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(20));
            w2.wake();
        });
        let t = Instant::now();
        // Spurious returns are allowed: park until the wake or the (long) timeout.
        while t.elapsed() < Duration::from_millis(15) {
            std::thread::park_timeout(Duration::from_secs(10));
        }
        assert!(
            t.elapsed() < Duration::from_secs(5),
            "the wake did not end the park"
        );
        waker.join().ok();
    }

    #[test]
    fn command_codes_round_trip() {
        for code in 1..=8 {
            assert!(CommandKind::from_wire(code).is_some());
        }
        assert_eq!(CommandKind::from_wire(0), None);
        assert_eq!(CommandKind::from_wire(9), None);
    }
}
