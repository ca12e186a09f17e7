//! Offline re-execution of the control loop, for `hsc-replay` (issue 14): a [`LoopCore`] built
//! from a [`Config`] exactly as `hscd` builds it, stepped tick by tick by the caller, fed the
//! recorded inputs at the ticks the input journal gives, and returning what the publisher would
//! have sent, as the same LCM messages (`bus::publish`'s record → message conversion).
//!
//! How an input is fed: [`Replay::feed`] takes the raw payload of a journalled input (decoded,
//! validated and numbered exactly as the bus tasks do: `bus::validate`, `bus::inputs`), and puts
//! it in the loop's queue; the next [`Replay::tick`] takes it, as the live loop took it at that
//! tick. Everything runs on the calling thread; nothing sleeps (a lockstep wait that finds an
//! input missing times out at once: the replay then differs from the recording, which is what
//! the comparison reports).
//!
//! What a replay cannot know: the host's timing (lateness, overruns, solver time) and the bus
//! counters of HSC_STATUS (received, rejected, dropped, ages, link statistics) are not loop
//! outputs; they come out as 0 here and `hsc-replay` leaves them out of its comparison.
//!
//! A replay that starts mid-session ([`Resume`]): the caller runs the ticks before the first
//! recorded input without inputs, then restores the bookkeeping the recording shows (output
//! sequence numbers, the safety counters, the preview-held flags) before that tick.

use std::sync::Arc;

use hsc_control::{Controller, Scenario};
use hsc_drivers::{DriverSet, FaultPlan, SimRig};
use hsc_lcmtypes::channels::names;
use hsc_lcmtypes::hsc::{
    authority_t, automation_intent_t, estop_t, event_t, human_intent_t, road_torque_t, sim_human_t,
    status_t, trial_cmd_t, wheel_state_t,
};
use lcm::Message;

use crate::bus::inputs::loop_command;
use crate::bus::publish::{
    PublisherInfo, authority_message, event_message, status_message, wheel_message,
};
use crate::bus::validate::{self, CommandLimits, RoadLimits, SeqTracker};
use crate::config::Config;
use crate::runtime::io::AppliedRecord;
pub use crate::runtime::io::InputChannel;
use crate::runtime::params::sim_config;
use crate::runtime::{LoopCore, LoopParams, Shared, controller_config};

/// Why a replay could not be built or fed.
#[derive(Debug, thiserror::Error)]
pub enum ReplayError {
    /// The config's simulated rig could not be built (the simulator's message).
    #[error("the simulated set rejects the config: {0}")]
    Sim(String),
    /// The config's controller could not be built (its error, debug-formatted).
    #[error("the controller rejects the config: {0}")]
    Controller(String),
    /// A fed input the bus tasks would have refused (it does not decode or validate), or one
    /// more than the loop's queue holds for a tick.
    #[error("{channel} seq {seq}: {why}")]
    Input {
        /// The journal's name of its channel ([`channel_name`]).
        channel: &'static str,
        /// Its sequence number (-1 when the payload does not decode).
        seq: i64,
        /// The decode, validation or queue error.
        why: String,
    },
}

/// How the recorded session ran.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ReplayOptions {
    /// Wall-clock µs of loop time 0 (`--epoch-utime` of a rehearsal; for a real-time session
    /// `utime - actual_ns / 1000` of any wheel state).
    pub epoch_utime: i64,
    /// The session ran `--lockstep` (manual clock).
    pub lockstep: bool,
    /// ... and `--lockstep-hold`: between trials a tick runs only for a command (taken by
    /// `LoopCore::hold_wait` before the tick) or a CMD_PING's advance.
    pub hold: bool,
}

/// One recorded input: a message as it crossed the bus (its channel, payload and receive
/// time), or a CMD_ESTOP's flag.
#[derive(Debug, Clone, Copy)]
pub enum Input<'a> {
    /// A message on one of hscd's input channels ([`InputChannel::EStopFlag`] is not one: it
    /// has no payload, see [`Input::EStopFlag`]).
    Message {
        /// The channel it arrived on.
        channel: InputChannel,
        /// The LCM payload as received (fingerprint first).
        data: &'a [u8],
        /// Wall-clock receive time, µs since the Unix epoch (the stale-input checks age it).
        recv_utime: i64,
    },
    /// A CMD_ESTOP's flag, at the tick the loop acted on it (the journal's `estop_flag` line;
    /// `seq`: the command's). The command itself is fed as a [`InputChannel::TrialCmd`]
    /// message at its own tick.
    EStopFlag {
        /// The CMD_ESTOP's sequence number (reported in the E-stop event).
        seq: i64,
    },
}

/// The journal's name of every input channel (the bus channel names, and `estop_flag` for a
/// CMD_ESTOP's flag): the one table both directions use.
pub const CHANNEL_NAMES: [(InputChannel, &str); 7] = [
    (InputChannel::HumanIntent, names::HUMAN_INTENT),
    (InputChannel::AutomationIntent, names::AUTOMATION_INTENT),
    (InputChannel::TrialCmd, names::TRIAL_CMD),
    (InputChannel::EStop, names::ESTOP),
    (InputChannel::RoadTorque, names::ROAD_TORQUE),
    (InputChannel::SimHuman, names::SIM_HUMAN),
    (InputChannel::EStopFlag, crate::runtime::io::ESTOP_FLAG),
];

/// The journal's name of `channel`.
pub fn channel_name(channel: InputChannel) -> &'static str {
    CHANNEL_NAMES
        .iter()
        .find(|(c, _)| *c == channel)
        .map_or("?", |(_, n)| n)
}

/// The input channel a journal line names (None: not one of hscd's inputs).
pub fn channel_of(name: &str) -> Option<InputChannel> {
    CHANNEL_NAMES
        .iter()
        .find(|(_, n)| *n == name)
        .map(|(c, _)| *c)
}

/// What the publisher would have sent (and the journal line it would have written).
#[derive(Debug, Clone, PartialEq)]
pub enum Output {
    /// HSC_WHEEL_STATE, one per tick.
    Wheel(wheel_state_t),
    /// HSC_AUTHORITY, one per tick.
    Authority(authority_t),
    /// HSC_EVENT, on a state change, fault or command reply.
    Event(event_t),
    /// Boxed: a status is several times the size of the others.
    Status(Box<status_t>),
    /// The input journal's line for an input the loop took (not published on the bus).
    Applied(AppliedRecord),
}

impl Output {
    /// The channel it is published on (the journal's pseudo-channel for [`Output::Applied`]).
    pub fn channel(&self) -> &'static str {
        match self {
            Self::Wheel(_) => names::WHEEL_STATE,
            Self::Authority(_) => names::AUTHORITY,
            Self::Event(_) => names::EVENT,
            Self::Status(_) => names::STATUS,
            Self::Applied(_) => "journal",
        }
    }

    /// The tick it was made on.
    pub fn tick(&self) -> i64 {
        match self {
            Self::Wheel(m) => m.tick,
            Self::Authority(m) => m.tick,
            Self::Event(m) => m.tick,
            Self::Status(m) => m.tick,
            Self::Applied(a) => i64::try_from(a.tick).unwrap_or(i64::MAX),
        }
    }

    /// The LCM payload (None for the journal records).
    pub fn encode(&self) -> Option<Vec<u8>> {
        match self {
            Self::Wheel(m) => m.encode().ok(),
            Self::Authority(m) => m.encode().ok(),
            Self::Event(m) => m.encode().ok(),
            Self::Status(m) => m.encode().ok(),
            Self::Applied(_) => None,
        }
    }
}

/// Bookkeeping carried from before a mid-session replay's first tick (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct Resume {
    /// The seq the next HSC_EVENT gets (the recording's first event at or after the tick).
    pub event_seq: i64,
    /// The seq the next HSC_STATUS gets.
    pub status_seq: i64,
    /// Ticks the hard clip has acted on so far (status_t.clip_count, cumulative).
    pub clip_count: u64,
    /// Largest |torque| that has reached the hard clip so far, N·m (status_t.clip_peak_nm).
    pub clip_peak_nm: f64,
    /// The newest human intent's preview was shorter than the horizon (last sample held).
    pub human_preview_held: bool,
    /// The same for the newest automation intent.
    pub automation_preview_held: bool,
    /// The condition fields in force before the first tick (those of the session's last
    /// START_TRIAL / SET_CONDITION before it), as a trial command carries them; None: the
    /// config's. Outside a trial they set the impedance rendered while armed.
    pub trial_params: Option<trial_cmd_t>,
}

/// The loop being replayed.
#[derive(Debug)]
pub struct Replay<S: DriverSet> {
    core: LoopCore<S>,
    shared: Arc<Shared>,
    info: PublisherInfo,
    limits: CommandLimits,
    /// `[road]` gain and bound (the road intake's validation).
    road: RoadLimits,
    /// The command task's sender table (a stale seq is refused the same way).
    cmd_seqs: SeqTracker,
    hold: bool,
    /// A command was fed for the next tick (with `hold`: `hold_wait` takes it first).
    command_fed: bool,
    /// ... and regardless of `hold` (an E-stop flag fed after it acts after the commands).
    command_fed_this_tick: bool,
}

/// Outputs buffered per tick at most (far more than one tick makes).
const QUEUE: usize = 4096;

impl Replay<SimRig> {
    /// The simulated set of `cfg` (its `[drivers.sim]`, seed included), as `hscd` builds it.
    pub fn sim(cfg: &Config, opts: ReplayOptions) -> Result<Self, ReplayError> {
        Self::sim_with_scenario(cfg, opts, None)
    }

    /// ... running `scenario` as `hscd --sim-scenario` does (the built-in intents and K_H
    /// profile, `crate::app::sim_scenario`; the trial armed and started at tick 0).
    pub fn sim_with_scenario(
        cfg: &Config,
        opts: ReplayOptions,
        scenario: Option<Scenario>,
    ) -> Result<Self, ReplayError> {
        let rig = SimRig::new(&sim_config(cfg, FaultPlan::default()))
            .map_err(|e| ReplayError::Sim(e.to_string()))?;
        // The rig is its own simulated world: the loop steps it through this hook.
        let mut r = Self::with_scenario(cfg, rig, opts, scenario)?;
        r.core.set_world(Some(crate::runtime::WorldHook::sim_rig()));
        Ok(r)
    }
}

impl<S: DriverSet> Replay<S> {
    /// A loop on `drivers` ready for tick 0.
    pub fn new(cfg: &Config, drivers: S, opts: ReplayOptions) -> Result<Self, ReplayError> {
        Self::with_scenario(cfg, drivers, opts, None)
    }

    /// A loop on `drivers` running `scenario` (`hscd --sim-scenario`), ready for tick 0.
    pub fn with_scenario(
        cfg: &Config,
        drivers: S,
        opts: ReplayOptions,
        scenario: Option<Scenario>,
    ) -> Result<Self, ReplayError> {
        let controller = Controller::new(controller_config(cfg))
            .map_err(|e| ReplayError::Controller(format!("{e:?}")))?;
        let shared = Arc::new(Shared::new(QUEUE));
        let params = LoopParams::from_config(cfg, None);
        let driver = drivers.name();
        let mut core = LoopCore::new(
            cfg,
            params,
            drivers,
            controller,
            scenario,
            shared.clone(),
            opts.epoch_utime,
        );
        // A missing input never arrives offline: time out at once instead of after 5 s.
        let manual = cfg.loop_().clock == crate::config::ClockKind::Manual;
        let lockstep = opts.lockstep && manual;
        core.set_lockstep(lockstep.then_some(std::time::Duration::ZERO));
        core.set_hold(lockstep && opts.hold);
        let info = PublisherInfo {
            epoch_utime: opts.epoch_utime,
            driver,
            version: concat!("hscd ", env!("CARGO_PKG_VERSION")).to_string(),
            config_hash: format!("{:016x}", cfg.hash()),
            link: None,
            manual_clock: manual,
        };
        let limits = CommandLimits {
            torque_max_nm: cfg.limits().torque_max_nm,
            z_max: cfg.controller().z_max,
            controller: controller_config(cfg),
        };
        let road = RoadLimits {
            gain: cfg.road().gain,
            max_nm: cfg.road().max_nm,
        };
        Ok(Self {
            core,
            shared,
            info,
            limits,
            road,
            cmd_seqs: SeqTracker::default(),
            hold: lockstep && opts.hold,
            command_fed: false,
            command_fed_this_tick: false,
        })
    }

    /// The driver set (a playback set is given each tick's recorded samples through this).
    pub fn drivers(&mut self) -> &mut S {
        self.core.drivers()
    }

    /// Loop period, ns.
    pub fn period_ns(&self) -> u64 {
        self.core.params().period_ns
    }

    /// Restores the bookkeeping of a mid-session start (before the first fed tick).
    pub fn resume(&mut self, r: &Resume) {
        self.core.resume_seqs(r.event_seq, r.status_seq);
        self.core
            .resume_previews_held(r.human_preview_held, r.automation_preview_held);
        self.core.resume_clip_counters(r.clip_count, r.clip_peak_nm);
        // As a SET_CONDITION outside a trial (validated as the bus validates a command).
        if let Some(m) = &r.trial_params
            && let Ok(v) = validate::trial_command(m, &self.limits)
            && let Some(p) = v.params
        {
            self.core.resume_trial_params(&p);
        }
    }

    /// Hands one recorded input to the loop; the next [`Self::tick`] takes it.
    pub fn feed(&mut self, input: Input<'_>) -> Result<(), ReplayError> {
        let inputs = &self.shared.inputs;
        let bad = |channel: &'static str, seq: i64, why: &str| ReplayError::Input {
            channel,
            seq,
            why: why.to_string(),
        };
        let (channel, data, recv_utime) = match input {
            Input::EStopFlag { seq } => {
                // Journal order: after a command of its tick, the loop saw the flag after the
                // tick's commands (waiting inside a lockstep trial); else at the tick's top.
                if self.command_fed_this_tick {
                    self.core.raise_estop_after_commands(seq);
                } else {
                    inputs.raise_estop(seq, true);
                }
                return Ok(());
            }
            Input::Message {
                channel,
                data,
                recv_utime,
            } => (channel, data, recv_utime),
        };
        let ch = channel_name(channel);
        match channel {
            InputChannel::HumanIntent => {
                let m = human_intent_t::decode(data).map_err(|e| bad(ch, -1, &e.to_string()))?;
                let s = validate::human_intent(&m, recv_utime).map_err(|w| bad(ch, m.seq, w))?;
                let _ = inputs.human.force_push(s);
            }
            InputChannel::AutomationIntent => {
                let m =
                    automation_intent_t::decode(data).map_err(|e| bad(ch, -1, &e.to_string()))?;
                let s =
                    validate::automation_intent(&m, recv_utime).map_err(|w| bad(ch, m.seq, w))?;
                let _ = inputs.automation.force_push(s);
            }
            InputChannel::TrialCmd => {
                let m = trial_cmd_t::decode(data).map_err(|e| bad(ch, -1, &e.to_string()))?;
                let fresh = self.cmd_seqs.check(&m.source, m.seq);
                let (cmd, _) = loop_command(&m, recv_utime, fresh, &self.limits);
                self.command_fed = true;
                self.command_fed_this_tick = true;
                if inputs.commands.push(cmd).is_err() {
                    return Err(bad(
                        ch,
                        m.seq,
                        "more commands on one tick than the queue holds",
                    ));
                }
                // A CMD_ESTOP's flag is raised by its own journal line ([`Input::EStopFlag`]),
                // at the tick the daemon acted on it: the bus raises it on receipt, and inside
                // a lockstep trial the loop sees it while waiting, ticks before it answers the
                // command at the next sample gate.
            }
            InputChannel::RoadTorque => {
                // As `bus::inputs::RoadIntake` (a journalled message passed its seq check).
                let m = road_torque_t::decode(data).map_err(|e| bad(ch, -1, &e.to_string()))?;
                let (s, _clipped) = validate::road_torque(&m, recv_utime, &self.road)
                    .map_err(|w| bad(ch, m.seq, w))?;
                if inputs.road.push(s).is_err() {
                    return Err(bad(
                        ch,
                        m.seq,
                        "more road torques on one tick than the queue holds",
                    ));
                }
            }
            InputChannel::SimHuman => {
                let m = sim_human_t::decode(data).map_err(|e| bad(ch, -1, &e.to_string()))?;
                let s = validate::sim_human(&m, recv_utime).map_err(|w| bad(ch, m.seq, w))?;
                if inputs.sim_human.push(s).is_err() {
                    return Err(bad(
                        ch,
                        m.seq,
                        "more sim-human messages on one tick than the queue holds",
                    ));
                }
            }
            InputChannel::EStop => {
                let m = estop_t::decode(data).map_err(|e| bad(ch, -1, &e.to_string()))?;
                inputs.raise_estop(m.seq, false);
            }
            InputChannel::EStopFlag => {
                return Err(bad(
                    ch,
                    -1,
                    "the E-stop flag has no payload (Input::EStopFlag)",
                ));
            }
        }
        Ok(())
    }

    /// Runs tick `tick` (due at `tick` periods; `actual_ns`: when the recorded one started,
    /// for the telemetry stamps) and appends what it published to `out`.
    pub fn tick(&mut self, tick: u64, actual_ns: u64, out: &mut Vec<Output>) {
        let scheduled = tick * self.core.params().period_ns;
        if self.hold && std::mem::take(&mut self.command_fed) {
            // As the loop thread: a held loop takes the command that releases this tick here.
            // Never called without one (it would wait for a command that cannot come).
            self.core.hold_wait(scheduled);
        }
        self.command_fed_this_tick = false;
        self.core.tick(tick, scheduled, actual_ns);
        self.core.record_work(0, false);
        self.drain(out);
    }

    /// The loop's shutdown (torque 0, motor disabled, a last event and status), as at the end
    /// of a session.
    pub fn finish(mut self, out: &mut Vec<Output>) {
        self.core.shutdown();
        self.drain(out);
    }

    /// The queues in the publisher's order: events, authority, wheel states, statuses, journal.
    fn drain(&mut self, out: &mut Vec<Output>) {
        let o = &self.shared.outputs;
        let epoch = self.info.epoch_utime;
        while let Some(e) = o.events.pop() {
            out.push(Output::Event(event_message(&e, epoch)));
        }
        while let Some(a) = o.authority.pop() {
            out.push(Output::Authority(authority_message(&a, epoch)));
        }
        while let Some(w) = o.wheel.pop() {
            out.push(Output::Wheel(wheel_message(&w, epoch)));
        }
        while let Some(st) = o.status.pop() {
            let msg = status_message(&st, &self.shared, &self.info);
            out.push(Output::Status(Box::new(msg)));
        }
        while let Some(a) = o.applied.pop() {
            out.push(Output::Applied(a));
        }
        while let Some(old) = self.shared.inputs.retired.pop() {
            drop(old);
        }
    }
}

/// The journal's channel name of an applied record.
pub fn applied_channel(a: &AppliedRecord) -> &'static str {
    channel_name(a.channel)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn arm(seq: i64) -> Vec<u8> {
        trial_cmd_t {
            utime: 1,
            seq,
            command: trial_cmd_t::CMD_ARM,
            source: "test".into(),
            ..Default::default()
        }
        .encode()
        .unwrap_or_else(|e| panic!("{e}"))
    }

    fn cmd(seq: i64, command: i8) -> trial_cmd_t {
        trial_cmd_t {
            utime: 1,
            seq,
            command,
            source: "test".into(),
            condition: trial_cmd_t::CONDITION_FIXED,
            epsilon_nm: 0.1,
            solver: trial_cmd_t::SOLVER_CLAMP,
            fixed_b_a_nms_per_rad: 0.01,
            fixed_k_a_nm_per_rad: 1.0,
            trial_id: 1,
            ..Default::default()
        }
    }

    fn manual_clock() -> Config {
        let mut raw = Config::default().into_raw();
        raw.loop_.clock = crate::config::ClockKind::Manual;
        Config::from_raw(raw).unwrap_or_else(|e| panic!("{e}"))
    }

    /// A CMD_ESTOP inside a lockstep trial, as the daemon takes it: the bus raises the flag
    /// while the loop waits for the trial's intents, the loop E-stops on that tick and answers
    /// the command on the next. Fed the journal this run wrote (the `estop_flag` line included),
    /// a replay makes the same messages: the E-stop at the flag's tick, not the command's.
    #[test]
    fn a_cmd_estop_inside_a_lockstep_trial_replays_at_the_flags_tick() {
        let cfg = manual_clock();
        let opts = ReplayOptions {
            epoch_utime: 1_000_000,
            lockstep: true,
            hold: false,
        };
        let payload = |c: &trial_cmd_t| c.encode().unwrap_or_else(|e| panic!("{e}"));
        let (arm, start, estop) = (
            payload(&cmd(1, trial_cmd_t::CMD_ARM)),
            payload(&cmd(2, trial_cmd_t::CMD_START_TRIAL)),
            cmd(3, trial_cmd_t::CMD_ESTOP),
        );
        let feed_at = |r: &mut Replay<SimRig>, t: u64| {
            let data = match t {
                10 => &arm,
                20 => &start,
                _ => return,
            };
            r.feed(Input::Message {
                channel: InputChannel::TrialCmd,
                data,
                recv_utime: 1_000_000,
            })
            .unwrap_or_else(|e| panic!("{e}"));
        };

        // The live run: a loop that waits (up to 5 s) for the trial's first intents, and a bus
        // thread that raises the flag once the wait started (the loop wakes the publisher then)
        // and queues the command.
        let mut live = Replay::sim(&cfg, opts).unwrap_or_else(|e| panic!("{e}"));
        live.core
            .set_lockstep(Some(std::time::Duration::from_secs(5)));
        let (tx, rx) = std::sync::mpsc::channel();
        let shared = live.shared.clone();
        let limits = live.limits;
        let sent = estop.clone();
        let mut bus = Some(std::thread::spawn(move || {
            shared.outputs.wake_publisher.register_current();
            let _ = tx.send(());
            std::thread::park();
            let inputs = &shared.inputs;
            inputs.raise_estop(sent.seq, true);
            let (c, _) = loop_command(&sent, 1_000_000, true, &limits);
            assert!(inputs.commands.push(c).is_ok());
        }));
        rx.recv().unwrap_or_else(|e| panic!("{e}"));
        let mut rec = Vec::new();
        for t in 0..40u64 {
            feed_at(&mut live, t);
            live.tick(t, t * live.period_ns(), &mut rec);
            if t == 20
                && let Some(b) = bus.take()
            {
                b.join().unwrap_or_else(|_| panic!("bus thread"));
            }
        }
        let journal: Vec<_> = rec
            .iter()
            .filter_map(|o| match o {
                Output::Applied(a) => Some((a.tick, applied_channel(a), a.seq)),
                _ => None,
            })
            .collect();
        assert_eq!(
            journal,
            vec![
                (10, names::TRIAL_CMD, 1),
                (20, names::TRIAL_CMD, 2),
                (20, crate::runtime::io::ESTOP_FLAG, 3),
                (21, names::TRIAL_CMD, 3),
            ]
        );
        let estop_tick = |out: &[Output]| {
            out.iter().find_map(|o| match o {
                Output::Event(e)
                    if e.kind == event_t::KIND_TRANSITION && e.text.starts_with("ESTOP") =>
                {
                    Some(e.tick)
                }
                _ => None,
            })
        };
        assert_eq!(estop_tick(&rec), Some(20));

        // The replay, fed what the journal says at its ticks.
        let mut r = Replay::sim(&cfg, opts).unwrap_or_else(|e| panic!("{e}"));
        let estop_data = payload(&estop);
        let mut out = Vec::new();
        for t in 0..40u64 {
            feed_at(&mut r, t);
            if t == 20 {
                r.feed(Input::EStopFlag { seq: 3 })
                    .unwrap_or_else(|e| panic!("{e}"));
            }
            if t == 21 {
                r.feed(Input::Message {
                    channel: InputChannel::TrialCmd,
                    data: &estop_data,
                    recv_utime: 1_000_000,
                })
                .unwrap_or_else(|e| panic!("{e}"));
            }
            r.tick(t, t * r.period_ns(), &mut out);
        }
        assert_eq!(estop_tick(&out), Some(20));
        assert_eq!(out, rec, "the replay differs from the live run");
    }

    /// Every input channel's journal name maps back to it.
    #[test]
    fn channel_names_map_both_ways() {
        for (c, n) in CHANNEL_NAMES {
            assert_eq!(channel_of(n), Some(c));
            assert_eq!(channel_name(c), n);
        }
        assert_eq!(channel_of("HSC_WHEEL_STATE"), None);
    }

    /// Two replays of the same inputs give the same messages; the command is answered on the
    /// tick it was fed and journalled there.
    #[test]
    fn the_same_inputs_give_the_same_outputs() {
        let run = || {
            let cfg = Config::default();
            let opts = ReplayOptions {
                epoch_utime: 1_000_000,
                lockstep: false,
                hold: false,
            };
            let mut r = Replay::sim(&cfg, opts).unwrap_or_else(|e| panic!("{e}"));
            let mut out = Vec::new();
            for t in 0..300u64 {
                if t == 100 {
                    let data = arm(1);
                    r.feed(Input::Message {
                        channel: InputChannel::TrialCmd,
                        data: &data,
                        recv_utime: 1_000_000 + 99_000,
                    })
                    .unwrap_or_else(|e| panic!("{e}"));
                }
                r.tick(t, t * r.period_ns(), &mut out);
            }
            r.finish(&mut out);
            out
        };
        let (a, b) = (run(), run());
        assert_eq!(a, b);
        let applied: Vec<_> = a
            .iter()
            .filter_map(|o| match o {
                Output::Applied(x) => Some((x.tick, applied_channel(x), x.seq)),
                _ => None,
            })
            .collect();
        assert_eq!(applied, vec![(100, names::TRIAL_CMD, 1)]);
        assert!(a.iter().any(|o| matches!(o, Output::Event(e)
            if e.tick == 100 && e.kind == event_t::KIND_COMMAND_ACCEPTED && e.cmd_seq == 1)));
    }
}
