//! The re-execution: [`hsc_daemon::replay::Replay`] on the session's config and seed, fed the
//! journalled inputs at their ticks, from the session's first tick to its last (see
//! [`crate::session::Session::first_tick`]). A session that starts mid-run (a trial of a longer
//! daemon run) first runs the ticks before its first input without inputs, then restores the
//! bookkeeping its recording shows (output seqs, preview-held flags; the safety stage's clip
//! counters calibrated against a replay of the window up to the first status,
//! [`crate::clips`]) — exact for lockstep rehearsals (ARM puts the simulated world back to
//! rest and restarts its noise), and for any session whose daemon had nothing before it (a
//! first trial, a recording from the daemon's start). A session with the daemon's history (a
//! later trial of a real-time run, [`crate::session::Session::history`]) is replayed from
//! tick 0 with every input instead.
//!
//! A counterfactual changes the trial commands ([`CommandChanges`]): the condition, ε, the
//! solver, the fixed Z_A of START_TRIAL and SET_CONDITION; everything else is fed as recorded,
//! but for a driving trial's world, which is re-run beside the loop ([`execute_in`],
//! [`crate::world`]).

use hsc_daemon::config::Config;
use hsc_daemon::replay::{
    Input, InputChannel, Output, Replay, ReplayError, ReplayOptions, Resume, channel_of,
};
use hsc_lcmtypes::channels::names;
use hsc_lcmtypes::hsc::{event_t, status_t, trial_cmd_t};
use lcm::Message;

use hsc_tools::bundle::JournalLine;

use crate::session::{RecordedInput, Session, WORLD_CHANNELS};
use crate::world::InProcessWorld;

/// Changes to the recorded trial commands (all `None`: replay as recorded).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct CommandChanges {
    /// trial_cmd_t.CONDITION_*.
    pub condition: Option<i8>,
    /// The torque dead band ε, N·m (trial_cmd_t.epsilon_nm).
    pub eps_nm: Option<f64>,
    /// trial_cmd_t.SOLVER_*.
    pub solver: Option<i8>,
    /// Fixed Z_A (fixed condition) / Z_A(0) (adaptive): (B_A N·m·s/rad, K_A N·m/rad).
    pub z_a: Option<(f64, f64)>,
}

impl CommandChanges {
    /// No change at all: the commands replay byte for byte.
    pub fn is_none(&self) -> bool {
        *self == Self::default()
    }

    /// The payload of a trial command with the changes applied (START_TRIAL and SET_CONDITION
    /// only; every other command unchanged). Undecodable payloads are left as they are (the
    /// replay refuses them with the daemon's own words).
    pub fn apply(&self, data: &[u8]) -> Vec<u8> {
        let Ok(mut m) = trial_cmd_t::decode(data) else {
            return data.to_vec();
        };
        if !matches!(
            m.command,
            trial_cmd_t::CMD_START_TRIAL | trial_cmd_t::CMD_SET_CONDITION
        ) || self.is_none()
        {
            return data.to_vec();
        }
        if let Some(c) = self.condition {
            m.condition = c;
        }
        if let Some(e) = self.eps_nm {
            m.epsilon_nm = e;
        }
        if let Some(s) = self.solver {
            m.solver = s;
        }
        if let Some((b, k)) = self.z_a {
            m.fixed_b_a_nms_per_rad = b;
            m.fixed_k_a_nm_per_rad = k;
        }
        m.encode().unwrap_or_else(|_| data.to_vec())
    }
}

/// What a re-execution produced.
#[derive(Debug, Clone)]
pub struct Execution {
    /// Every output from the first replayed tick on, in publishing order, with the journal
    /// records ([`Output::Applied`]).
    pub outputs: Vec<Output>,
    /// The inputs as fed (changed commands included), in journal order.
    pub fed: Vec<RecordedInput>,
    /// Ticks run in all (those before the first input included).
    pub ticks: u64,
    /// The session's first compared tick ([`Session::first_tick`]).
    pub first_tick: u64,
    /// Its last one, inclusive ([`Session::last_tick`]).
    pub last_tick: u64,
}

/// Why a re-execution failed.
#[derive(Debug, thiserror::Error)]
pub enum ExecError {
    /// The daemon's replay refused the config or an input.
    #[error(transparent)]
    Replay(#[from] ReplayError),
    /// The bundle's `driver_set` is neither `sim` nor `hardware`.
    #[error("the bundle's driver set is {0:?}: this build replays \"sim\" and \"hardware\"")]
    DriverSet(String),
    /// A hardware session whose recorded samples do not make a playback set.
    #[error("a hardware session replays from its recorded samples: {0}")]
    Hardware(String),
    /// The config takes the world's inputs from the bus but the journal has none of them.
    #[error(
        "a journal without the world's inputs: the config takes HSC_ROAD_TORQUE or HSC_SIM_HUMAN \
         from the bus ([road] or [sim_human] source = \"bus\") and the log holds them, but the \
         journal names none (written by an hscd that did not journal them): not replayable"
    )]
    WorldNotJournalled,
    /// An `hscd --sim-scenario` session replayed without `--sim-scenario NAME`.
    #[error(
        "an hscd --sim-scenario session: its intents come from the daemon's built-in scenario \
         (not from the bus, so not journalled), and the bundle does not name it: give the name \
         hscd ran with, `hsc-replay verify --sim-scenario NAME`"
    )]
    SimScenario,
    /// `--sim-scenario` names no built-in scenario.
    #[error(
        "--sim-scenario {0}: unknown (paper-coop, paper-noncoop, or a paper run name, as hscd \
         takes them)"
    )]
    UnknownScenario(String),
    /// The in-process driving world could not be built or stepped.
    #[error("the driving world's re-run: {0}")]
    World(String),
    /// A journal line names a channel hscd does not subscribe to.
    #[error("the journal names {0:?}, not one of hscd's input channels")]
    UnknownChannel(String),
    /// The bundle's own config (a calibration's replay of the recording runs on it).
    #[error(transparent)]
    Session(#[from] crate::session::SessionError),
}

/// Runs the session on `cfg` (its config with the seed to use) with `changes`.
pub fn execute(
    s: &Session,
    cfg: &Config,
    changes: &CommandChanges,
) -> Result<Execution, ExecError> {
    execute_in(s, cfg, changes, None)
}

/// [`execute`] with the driving world re-run beside the loop (`world`: a driving
/// counterfactual; the recorded world's messages are left out, the world's own fed instead).
pub fn execute_in(
    s: &Session,
    cfg: &Config,
    changes: &CommandChanges,
    world: Option<&mut InProcessWorld>,
) -> Result<Execution, ExecError> {
    let last = s.last_tick();
    let finish = s
        .shutdown_tick
        .is_some_and(|st| u64::try_from(st).ok() == Some(last));
    execute_span(
        s,
        cfg,
        changes,
        world,
        Span {
            last,
            finish,
            clips: s.carried_clips,
        },
    )
}

/// How far a run goes, and the clip counters a mid-session start restores.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Span {
    /// The last tick run, inclusive.
    pub last: u64,
    /// Whether the loop shuts down after it (a last status with the counters at `last`).
    pub finish: bool,
    /// The clip counters restored before a mid-session start's first tick; None: zero, then
    /// calibrated ([`crate::clips::calibrate`]).
    pub clips: Option<crate::clips::ClipCounters>,
}

/// [`execute_in`] up to `span.last` (a pre-run of [`crate::clips`], or the whole session).
pub(crate) fn execute_span(
    s: &Session,
    cfg: &Config,
    changes: &CommandChanges,
    world: Option<&mut InProcessWorld>,
    span: Span,
) -> Result<Execution, ExecError> {
    // `hscd --sim-scenario`: the scenario as the daemon built it from its name and config.
    let scenario = match &s.sim_scenario_name {
        Some(name) => Some(
            hsc_daemon::app::sim_scenario(name, cfg)
                .ok_or_else(|| ExecError::UnknownScenario(name.clone()))?,
        ),
        None if s.sim_scenario => return Err(ExecError::SimScenario),
        None => None,
    };
    if s.world_in_log
        && !s
            .inputs
            .iter()
            .any(|i| WORLD_CHANNELS.contains(&i.line.channel.as_str()))
    {
        use hsc_daemon::config::{RoadSource, SimHumanSource};
        if cfg.road().source == RoadSource::Bus || cfg.sim_human().source == SimHumanSource::Bus {
            return Err(ExecError::WorldNotJournalled);
        }
    }
    let opts = ReplayOptions {
        epoch_utime: s.epoch_utime,
        lockstep: s.bundle.clock.starts_with("lockstep"),
        hold: s.bundle.clock == "lockstep-hold",
    };
    let (mut ex, departed) = match s.bundle.driver_set.as_str() {
        "sim" => run(
            s,
            changes,
            Replay::sim_with_scenario(cfg, opts, scenario)?,
            world,
            span,
            |_, _| {},
        ),
        "hardware" => {
            // Every tick's encoder and grip sample comes from its recorded wheel state: a
            // recording from the daemon's start with a wheel state on every tick.
            let last = span.last;
            if !s.from_daemon_start {
                return Err(ExecError::Hardware(
                    "the recording does not start with the daemon (tick 0)".into(),
                ));
            }
            if let Some(t) = (0..=last).find(|t| !s.samples.contains_key(t)) {
                return Err(ExecError::Hardware(format!(
                    "no recorded wheel state for tick {t} ([publish] wheel_state_decimation \
                     must be 1)"
                )));
            }
            let r = Replay::with_scenario(
                cfg,
                crate::playback::PlaybackSet::default(),
                opts,
                scenario,
            )?;
            run(s, changes, r, world, span, |r, t| {
                let (counts, angle_rad, grip_n) = s.samples.get(&t).copied().unwrap_or_default();
                r.drivers().set(
                    Some(hsc_drivers::EncoderReading { counts, angle_rad }),
                    Some(grip_n),
                );
            })
        }
        other => Err(ExecError::DriverSet(other.to_string())),
    }?;
    if crate::clips::resumes(s) && span.clips.is_none() {
        crate::clips::calibrate(s, cfg, departed, &mut ex.outputs)?;
    }
    Ok(ex)
}

/// The re-execution proper on a built replay; `before_tick` feeds a playback set its samples.
/// Also returns the first tick whose inputs were not the recording's (a changed command, the
/// re-run world's messages), if any.
fn run<S: hsc_drivers::DriverSet>(
    s: &Session,
    changes: &CommandChanges,
    mut r: Replay<S>,
    mut world: Option<&mut InProcessWorld>,
    span: Span,
    mut before_tick: impl FnMut(&mut Replay<S>, u64),
) -> Result<(Execution, Option<u64>), ExecError> {
    let period = r.period_ns();
    let (first, last) = (s.first_tick(), span.last);
    // With the daemon's history the replay runs from tick 0 with every input (exact from the
    // start); without, the ticks before the first input run without inputs and the recorded
    // bookkeeping is restored.
    let start = if s.history { 0 } else { first };
    let mut scratch = Vec::new();
    for t in 0..start {
        r.tick(t, t * period, &mut scratch);
        scratch.clear();
    }
    let resumes = crate::clips::resumes(s);
    if resumes {
        r.resume(&resume_at(s, first, span.clips.unwrap_or_default()));
    }
    let mut outputs = Vec::new();
    let mut fed = Vec::with_capacity(s.inputs.len());
    let mut next = s.inputs.iter().peekable();
    let mut stamps = s.actual_ns.range(start..).peekable();
    let mut departed = None;
    for t in start..=last {
        while let Some(i) = next.next_if(|i| i.line.tick <= t) {
            if world.as_ref().is_some_and(|w| w.replaces(i)) {
                departed.get_or_insert(t);
                continue; // the re-run world sends its own
            }
            // (A counterfactual changes the session's own commands, not its history's.)
            let data = if i.line.channel == names::TRIAL_CMD && i.line.tick >= first {
                changes.apply(&i.data)
            } else {
                i.data.clone()
            };
            if data != i.data {
                departed.get_or_insert(t);
            }
            r.feed(input_of(
                &i.line.channel,
                &data,
                i.line.recv_utime,
                i.line.seq,
            )?)?;
            fed.push(RecordedInput {
                line: i.line.clone(),
                data,
            });
        }
        if let Some(w) = world.as_mut() {
            for (channel, data, recv_utime) in w.before_tick(t) {
                departed.get_or_insert(t);
                let seq = message_seq(channel, &data);
                r.feed(input_of(channel, &data, recv_utime, seq)?)?;
                fed.push(RecordedInput {
                    line: JournalLine {
                        tick: t,
                        channel: channel.to_string(),
                        seq,
                        recv_utime,
                    },
                    data,
                });
            }
        }
        // (Walked in tick order beside the loop: a map lookup per tick showed in the profile.)
        let actual = match stamps.next_if(|(k, _)| **k <= t) {
            Some((k, a)) if *k == t => *a,
            _ => t * period,
        };
        before_tick(&mut r, t);
        let n = outputs.len();
        r.tick(t, actual, &mut outputs);
        if let Some(w) = world.as_mut() {
            w.after_tick(t, &outputs[n..])
                .map_err(|e| ExecError::World(format!("{e:#}")))?;
        }
    }
    if span.finish {
        r.finish(&mut outputs);
    }
    // (A re-planned trial's window is its own idle run's, as in the rehearsal it stands for.)
    if resumes && s.planned_last_tick.is_none() {
        carry_first_window(s, first, &mut outputs);
    }
    let ex = Execution {
        outputs,
        fed,
        ticks: last + 1,
        first_tick: first,
        last_tick: last,
    };
    Ok((ex, departed))
}

/// The replay's input for a journal line's channel name (the daemon's one name table,
/// [`hsc_daemon::replay::channel_of`]).
fn input_of<'a>(
    channel: &str,
    data: &'a [u8],
    recv_utime: i64,
    seq: i64,
) -> Result<Input<'a>, ExecError> {
    match channel_of(channel) {
        Some(InputChannel::EStopFlag) => Ok(Input::EStopFlag { seq }),
        Some(channel) => Ok(Input::Message {
            channel,
            data,
            recv_utime,
        }),
        None => Err(ExecError::UnknownChannel(channel.to_string())),
    }
}

/// The `seq` of a world message (0 when undecodable: the replay refuses it then).
fn message_seq(channel: &str, data: &[u8]) -> i64 {
    hsc_tools::trial::bundles::input_seq(channel, data).unwrap_or(0)
}

/// The bookkeeping before tick `first` as the recording shows it: the seq of the first event
/// and status from `first` on, and that status's preview-held flags (the first tick of a
/// session is an ARM: no controller step on it); the clip counters are `clips`, known or
/// calibrated ([`crate::clips`]: that status's already count the clips of the ticks up to it).
pub fn resume_at(s: &Session, first: u64, clips: crate::clips::ClipCounters) -> Resume {
    let status = crate::clips::first_status(s, first);
    let first = i64::try_from(first).unwrap_or(i64::MAX);
    let event_seq = s
        .outputs
        .get(names::EVENT)
        .and_then(|v| v.iter().find(|o| o.tick >= first))
        .and_then(|o| event_t::decode(&o.data).ok())
        .map_or(0, |e| e.seq);
    let trial_params = s.bundle.carried.map(|c| trial_cmd_t {
        command: trial_cmd_t::CMD_SET_CONDITION,
        condition: c.condition,
        epsilon_nm: c.epsilon_nm,
        solver: c.solver,
        fixed_b_a_nms_per_rad: c.fixed_b_a_nms_per_rad,
        fixed_k_a_nm_per_rad: c.fixed_k_a_nm_per_rad,
        ..Default::default()
    });
    match status {
        Some(st) => Resume {
            event_seq,
            status_seq: st.seq,
            clip_count: clips.count,
            clip_peak_nm: clips.peak_nm,
            human_preview_held: st.human_preview_held,
            automation_preview_held: st.automation_preview_held,
            trial_params,
        },
        None => Resume {
            event_seq,
            status_seq: 0,
            clip_count: clips.count,
            clip_peak_nm: clips.peak_nm,
            human_preview_held: false,
            automation_preview_held: false,
            trial_params,
        },
    }
}

/// A mid-session start: the first status's timing window (`window_ticks`, the ticks since the
/// status before it) counts ticks of the daemon's run before the bundle, which the replay did
/// not run as they were; it is taken from the recording, like the other carried bookkeeping.
fn carry_first_window(s: &Session, first: u64, outputs: &mut [Output]) {
    let first = i64::try_from(first).unwrap_or(i64::MAX);
    let recorded = s
        .outputs
        .get(names::STATUS)
        .and_then(|v| v.iter().find(|o| o.tick >= first))
        .and_then(|o| status_t::decode(&o.data).ok());
    let replayed = outputs.iter_mut().find_map(|o| match o {
        Output::Status(st) if st.tick >= first => Some(st),
        _ => None,
    });
    if let (Some(rec), Some(rep)) = (recorded, replayed)
        && rec.tick == rep.tick
    {
        rep.window_ticks = rec.window_ticks;
    }
}

/// The replayed daemon outputs (no journal records) with ticks in `from..=to`, per channel.
pub fn published(outputs: &[Output], from: i64, to: i64) -> Vec<(&'static str, i64, Vec<u8>)> {
    outputs
        .iter()
        .filter(|o| (from..=to).contains(&o.tick()))
        .filter_map(|o| o.encode().map(|d| (o.channel(), o.tick(), d)))
        .collect()
}
