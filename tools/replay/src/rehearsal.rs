//! A real-time driving trial re-planned as its lockstep rehearsal, for a counterfactual.
//!
//! A real-time trial cannot be re-run as it ran: the world's messages (hsc-drive in real time,
//! or a real participant on the rig) depended on when they arrived. A counterfactual is a
//! model run anyway, so the counterfactual of a real-time driving trial is the run that
//! `hsc-trial --rehearse` would have made of it: the loop on the simulated set from the
//! bundle's config with the manual clock in lockstep, the world (the bundle's scenario cut to
//! `planned_s`, this participant's model parameters, the world seed) re-run beside it
//! ([`crate::world`]), and the trial's own commands (ARM, SET_CONDITION, START_TRIAL,
//! STOP_TRIAL, DISARM: their condition, ε, Z_A, solver, participant and trial ids) at the
//! ticks and stamps hsc-trial's lockstep driver gives them:
//!
//! - ARM on tick `a` ([`FIRST_ARM_TICK`], where a rehearsal's first trial arms), SET_CONDITION
//!   at `a + 1`;
//! - a CMD_PING at `a + 2` for the end of the fade-in plus 0.5 s in daemon time
//!   (`limits.fade_in_s`), which the held daemon runs to;
//! - START_TRIAL on the tick after that, STOP_TRIAL the trial's length (`planned_s`) after
//!   it (the world sends nothing past the trial's length, so the loop waits at that gate),
//!   DISARM on the next tick.
//!
//! The loop starts fresh at `a` (the ticks before run idle, the recorded bookkeeping of the
//! trial's first event and status restored, as for a lockstep trial of a longer run, but no
//! preview held and the first status's window the idle run's, as in a rehearsal): in lockstep
//! ARM puts the simulated wheel back to rest and restarts its noise and the telemetry's
//! decimation, so nothing the daemon did before the trial reaches it but that bookkeeping
//! (event and status seqs, the carried condition, and the clip counters the recorded daemon
//! had just before its ARM: zero for the run's first trial, as before any ARM, the earlier
//! trials' for a later one, both from a replay of the recording, [`crate::clips::before`]: the
//! first status after a real-time ARM already counts the trial's own first clips). The run's
//! history (a later real-time trial's) is replayed for those counters only, up to the ARM.
//!
//! Why a fixed tick and not the recorded ARM's: the loop computes a few values in seconds of
//! loop time (tick × period: the world inputs' ages, a preview read between its samples, the
//! fade-in's last tick), so the tick numbering reaches their last bits. On the ticks of a
//! rehearsal's trial the result equals that rehearsal bit for bit (same world model, seed and
//! config): the first trial's on [`FIRST_ARM_TICK`], a later one's with [`plan_at`] on its
//! ARM tick, but for what each daemon carried over from its earlier trials (the clip
//! counters). It is not bit-comparable to the recorded trial (another clock, other command
//! ticks): the table's "original" column is still the recorded trial's metrics.

use std::collections::BTreeMap;

use hsc_daemon::config::{ClockKind, Config, DriverSet};
use hsc_lcmtypes::channels::names;
use hsc_lcmtypes::hsc::{event_t, status_t, trial_cmd_t};
use hsc_tools::bundle::JournalLine;
use lcm::Message;

use crate::session::{RecordedInput, RecordedOutput, Session};

/// The clock a re-planned session runs with (`hsc-trial --rehearse`'s).
pub const CLOCK: &str = "lockstep-hold";

/// hsc-trial's margin after the fade-in before START_TRIAL in a lockstep trial, s.
const FADE_MARGIN_S: f64 = 0.5;

/// The commands a trial that ran to its end sent, in order.
const TRIAL_COMMANDS: [i8; 5] = [
    trial_cmd_t::CMD_ARM,
    trial_cmd_t::CMD_SET_CONDITION,
    trial_cmd_t::CMD_START_TRIAL,
    trial_cmd_t::CMD_STOP_TRIAL,
    trial_cmd_t::CMD_DISARM,
];

/// Whether `s` is a real-time driving trial (re-planned for a counterfactual).
pub fn applies(s: &Session) -> bool {
    crate::counterfactual::is_driving(s) && !s.bundle.clock.starts_with("lockstep")
}

/// The tick a rehearsal's first trial arms on (hsc-trial's start-up against a held daemon: its
/// first PING, a PING for 200 ms of daemon time, ARM): where a re-planned trial arms.
pub const FIRST_ARM_TICK: u64 = 202;

/// Why a trial cannot be re-planned as its lockstep rehearsal.
#[derive(Debug, thiserror::Error)]
pub enum PlanError {
    /// The bundle does not say how its world ran.
    #[error("the driving world cannot be re-run: {0}")]
    World(#[from] crate::world::WorldSpecError),
    /// The bundle's config, or the rehearsal's made from it, does not validate.
    #[error(transparent)]
    Config(#[from] hsc_daemon::config::ConfigError),
    /// The trial's commands are not those of a trial that ran to its end.
    #[error(
        "a real-time driving trial's counterfactual re-runs it as its lockstep rehearsal, \
         which needs a trial that ran to its end: ARM, SET_CONDITION, START_TRIAL, \
         STOP_TRIAL, DISARM and nothing else, no E-stop (its trial commands: {commands})"
    )]
    Unfinished {
        /// The trial's commands (PINGs aside), comma-separated.
        commands: String,
    },
    /// A planned message does not encode.
    #[error(transparent)]
    Encode(#[from] lcm::EncodeError),
    /// A planned tick out of range (negative, or beyond i64).
    #[error(transparent)]
    Tick(#[from] std::num::TryFromIntError),
    /// The replay of the recording that gives the clip counters before the ARM failed.
    #[error("the clip counters before the trial's ARM: {0}")]
    Exec(#[from] crate::exec::ExecError),
}

/// `s` re-planned as its lockstep rehearsal (see the module docs), armed on [`FIRST_ARM_TICK`],
/// or why it cannot be.
pub fn plan(s: &Session) -> Result<Session, PlanError> {
    plan_at(s, FIRST_ARM_TICK)
}

/// [`plan`] with the ARM on `arm_tick` (a later trial's tick in a rehearsal of the whole run:
/// the loop computes a few values in seconds of loop time, so the tick numbering reaches their
/// last bits, and a rehearsal's trial is matched bit for bit only on its own ticks).
pub fn plan_at(s: &Session, arm_tick: u64) -> Result<Session, PlanError> {
    let spec = crate::world::WorldSpec::of(s)?;
    let path = s
        .bundle
        .path_of(&s.dir, "config")
        .unwrap_or_default()
        .display()
        .to_string();
    let cfg = Config::from_toml_str(&s.config_text, &path)?;
    // The rehearsal's config: the manual clock (hscd --lockstep needs it) on the simulated set.
    let mut raw = cfg.into_raw();
    raw.loop_.clock = ClockKind::Manual;
    raw.drivers.set = DriverSet::Sim;
    let cfg = Config::from_raw(raw)?;
    let rate_hz = i64::from(cfg.loop_().rate_hz);
    let dt_us = 1_000_000 / rate_hz.max(1);

    // The trial's own commands (a later trial's history before them is left out).
    let own = s.inputs.get(s.history_inputs..).unwrap_or_default();
    let cmds: Vec<(&RecordedInput, trial_cmd_t)> = own
        .iter()
        .filter(|i| i.line.channel == names::TRIAL_CMD)
        .filter_map(|i| Some((i, trial_cmd_t::decode(&i.data).ok()?)))
        .filter(|(_, m)| m.command != trial_cmd_t::CMD_PING)
        .collect();
    let kinds: Vec<i8> = cmds.iter().map(|(_, m)| m.command).collect();
    let names: Vec<&str> = kinds
        .iter()
        .map(|k| hsc_tools::trial::bus::command_name(*k))
        .collect();
    if kinds != TRIAL_COMMANDS
        || own
            .iter()
            .any(|i| i.line.channel == crate::session::ESTOP_FLAG)
    {
        return Err(PlanError::Unfinished {
            commands: names.join(", "),
        });
    }
    let recorded_arm = i64::try_from(cmds[0].0.line.tick)?;
    // What the recorded daemon had counted just before its ARM (its earlier trials' clips; zero
    // for the run's first trial): from a replay of the recording ([`crate::clips::before`]),
    // exact, where the first status after the ARM (a decimated one in real time, tens of ticks
    // into the fade-in) already holds the trial's own first clips and peak.
    let clips = crate::clips::before(s, cmds[0].0.line.tick)?;
    let arm_tick = i64::try_from(arm_tick)?.max(1);
    // (hsc-trial's arithmetic, truncation included.)
    let fade_us = ((cfg.limits().fade_in_s + FADE_MARGIN_S) * 1e6) as i64;
    // The PING's target is the ARM answer's utime (tick a's) plus the fade; the held daemon
    // answers it on the first tick that reaches the target, and takes START on the next.
    let start_tick = (arm_tick + (fade_us + dt_us - 1) / dt_us).max(arm_tick + 2) + 1;
    let trial_ticks = (spec.duration_s * rate_hz as f64).round() as i64;
    let stop_tick = start_tick + trial_ticks;
    let epoch = s.epoch_utime;
    let utime_of = |tick: i64| epoch + tick * dt_us;

    let mut ping = cmds[0].1.clone();
    ping.command = trial_cmd_t::CMD_PING;
    // (tick, payload, utime): the stamp a tool on the daemon's timeline gives a command is the
    // newest daemon utime it saw (the tick before), a PING's its target.
    let plan: [(i64, &trial_cmd_t, i64); 6] = [
        (arm_tick, &cmds[0].1, utime_of(arm_tick - 1)),
        (arm_tick + 1, &cmds[1].1, utime_of(arm_tick)),
        (arm_tick + 2, &ping, utime_of(arm_tick) + fade_us),
        (start_tick, &cmds[2].1, utime_of(start_tick - 1)),
        (stop_tick, &cmds[3].1, utime_of(stop_tick - 1)),
        (stop_tick + 1, &cmds[4].1, utime_of(stop_tick)),
    ];
    let mut inputs = Vec::with_capacity(plan.len());
    let mut seq = 0i64;
    for (tick, m, utime) in plan {
        seq = (seq + 1).max(utime);
        let mut m = m.clone();
        m.utime = utime;
        m.seq = seq;
        let data = m.encode()?;
        inputs.push(RecordedInput {
            line: JournalLine {
                tick: u64::try_from(tick)?,
                channel: names::TRIAL_CMD.to_string(),
                seq,
                recv_utime: utime,
            },
            data,
        });
    }

    // The recorded outputs the replay reads: the bookkeeping of the trial's first event and
    // status (restored at `a`), and the trial start the world answers within its tick, here
    // the planned one.
    let mut outputs: BTreeMap<&'static str, Vec<RecordedOutput>> = BTreeMap::new();
    let first_from = |ch: &str| {
        s.outputs
            .get(ch)
            .and_then(|v| v.iter().find(|o| o.tick >= recorded_arm))
            .cloned()
            .map(|o| RecordedOutput {
                tick: arm_tick,
                ..o
            })
    };
    let start = event_t {
        utime: utime_of(start_tick),
        tick: start_tick,
        kind: event_t::KIND_TRIAL_START,
        trial_id: cmds[2].1.trial_id,
        ..Default::default()
    };
    let mut events: Vec<RecordedOutput> = first_from(names::EVENT).into_iter().collect();
    events.push(RecordedOutput {
        channel: names::EVENT,
        tick: start_tick,
        data: start.encode()?,
    });
    outputs.insert(names::EVENT, events);
    if let Some(mut st) = first_from(names::STATUS) {
        // No preview held: a rehearsal's loop takes no controller step between trials without
        // the world's intents (a real-time daemon's idle steps held the stale previews).
        if let Ok(mut m) = status_t::decode(&st.data) {
            m.human_preview_held = false;
            m.automation_preview_held = false;
            // (The counters restored are `carried_clips`; the record says the same.)
            m.clip_count = i64::try_from(clips.count)?;
            m.clip_peak_nm = clips.peak_nm;
            st.data = m.encode()?;
        }
        outputs.insert(names::STATUS, vec![st]);
    }

    let mut r = s.clone();
    r.bundle.clock = CLOCK.to_string();
    r.bundle.driver_set = "sim".to_string();
    r.bundle.epoch_utime = Some(epoch);
    r.config_text = cfg.to_toml_string();
    r.inputs = inputs;
    r.outputs = outputs;
    r.actual_ns.clear(); // lockstep: every tick at its scheduled time
    r.samples.clear();
    r.from_daemon_start = false;
    r.shutdown_tick = None;
    r.history = false;
    r.history_inputs = 0;
    // (The planned inputs hold no world messages by design: the world is re-run beside them.)
    r.world_in_log = false;
    r.planned_last_tick = Some(u64::try_from(stop_tick + 1)?);
    r.carried_clips = Some(clips);
    Ok(r)
}
