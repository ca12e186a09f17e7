//! A bundle loaded for replay: the manifest checked complete ([`hsc_tools::bundle::check`]),
//! the config parsed, the journal parsed, every journalled input's payload found in the log,
//! the daemon's recorded outputs with their ticks, the loop's epoch, and the window the
//! recording covers.

use std::collections::{BTreeMap, VecDeque};
use std::path::{Path, PathBuf};

use hsc_daemon::config::Config;
use hsc_lcmtypes::channels::names;
use hsc_lcmtypes::hsc::{authority_t, event_t, status_t, wheel_state_t};
use hsc_tools::bundle::{self, Bundle, BundleError, JournalLine};
use lcm::Message;

/// The daemon's output channels, in the publisher's drain order (not the order of
/// [`names::DAEMON_OUTPUTS`], hence a table of its own).
pub const OUTPUT_CHANNELS: [&str; 4] = [
    names::EVENT,
    names::AUTHORITY,
    names::WHEEL_STATE,
    names::STATUS,
];

/// The journal's pseudo-channel of a CMD_ESTOP's flag (`hsc_daemon::runtime::io::ESTOP_FLAG`).
pub const ESTOP_FLAG: &str = "estop_flag";

/// The world's input channels (a driving trial's).
pub const WORLD_CHANNELS: [&str; 2] = names::WORLD_TO_DAEMON;

/// Why a session cannot be replayed.
#[derive(Debug, thiserror::Error)]
pub enum SessionError {
    /// The bundle itself (manifest, a file missing or changed).
    #[error(transparent)]
    Bundle(#[from] BundleError),
    /// A file of the bundle does not say what a replay needs.
    #[error("{path}: {why}")]
    Invalid {
        /// The file (as the bundle names it).
        path: String,
        /// What is wrong with it.
        why: String,
    },
}

/// One journalled input and its payload.
#[derive(Debug, Clone)]
pub struct RecordedInput {
    /// The journal's line: channel, tick it took effect at, its `seq` (the key into the log).
    pub line: JournalLine,
    /// The LCM payload, from the log.
    pub data: Vec<u8>,
}

/// One recorded daemon output.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RecordedOutput {
    /// The LCM channel (one of the daemon's outputs).
    pub channel: &'static str,
    /// The loop tick it was published on (the message's own `tick` field).
    pub tick: i64,
    /// The LCM payload.
    pub data: Vec<u8>,
}

/// A bundle ready to replay.
#[derive(Debug, Clone)]
pub struct Session {
    /// The bundle folder.
    pub dir: PathBuf,
    /// Its manifest, checked complete.
    pub bundle: Bundle,
    /// The hscd config the session ran with (the bundle's copy).
    pub config_text: String,
    /// Inputs in journal order (ticks non-decreasing).
    pub inputs: Vec<RecordedInput>,
    /// Outputs per channel in log order.
    pub outputs: BTreeMap<&'static str, Vec<RecordedOutput>>,
    /// Wall-clock µs of loop time 0.
    pub epoch_utime: i64,
    /// `actual_ns` of every tick with a recorded wheel state (real time: the telemetry stamps).
    pub actual_ns: BTreeMap<u64, u64>,
    /// (encoder counts, angle, grip force) of every tick with a recorded wheel state: a
    /// hardware session's samples.
    pub samples: BTreeMap<u64, (i64, f64, f64)>,
    /// The log holds the daemon's start (event seq 0 at tick 0): replay from tick 0 without
    /// restored bookkeeping, compare from tick 0.
    pub from_daemon_start: bool,
    /// The log holds the daemon's SHUTDOWN event: replay ends with the loop's shutdown.
    pub shutdown_tick: Option<i64>,
    /// Every input message of the log, in log order (a counterfactual's log keeps them).
    pub log_inputs: Vec<(String, i64, Vec<u8>)>,
    /// The log holds HSC_ROAD_TORQUE or HSC_SIM_HUMAN messages (a driving trial's world).
    pub world_in_log: bool,
    /// The bundle names the daemon's history (a later trial of a real-time run:
    /// `history_journal`, `history_log`, the run's journal and inputs; those before the
    /// session's first tick lead [`Self::inputs`]): replay from tick 0 with every input,
    /// compare from the session's first tick.
    pub history: bool,
    /// How many of [`Self::inputs`] are the history's.
    pub history_inputs: usize,
    /// The log shows an `hscd --sim-scenario` start (the ARM and START_TRIAL of tick 0 made by
    /// the daemon's built-in scenario, event text "…: sim scenario").
    pub sim_scenario: bool,
    /// The `hscd --sim-scenario` name to replay with (`verify --sim-scenario`; the bundle does
    /// not record it).
    pub sim_scenario_name: Option<String>,
    /// The last tick of a session whose inputs were planned rather than recorded (a real-time
    /// driving trial re-planned as its rehearsal, [`crate::rehearsal`]): its DISARM's.
    pub planned_last_tick: Option<u64>,
    /// The hard clip's counters before the first tick when the session knows them (a
    /// re-planned trial's: its recorded daemon's just before the ARM, [`crate::rehearsal`]);
    /// None: calibrated from the recording ([`crate::clips`]).
    pub carried_clips: Option<crate::clips::ClipCounters>,
}

impl Session {
    /// First tick replayed with inputs (the journal's first), or 0 from a daemon start.
    pub fn first_tick(&self) -> u64 {
        if self.from_daemon_start {
            return 0;
        }
        self.inputs
            .get(self.history_inputs)
            .map_or(0, |i| i.line.tick)
    }

    /// Last tick the recording covers completely: the last output tick (a lockstep session
    /// stops between trials with everything published; a real-time recording may have stopped
    /// in the middle of its last tick's messages, so that one is left out).
    pub fn last_tick(&self) -> u64 {
        if let Some(t) = self.planned_last_tick {
            return t;
        }
        let last = self
            .outputs
            .values()
            .flat_map(|v| v.last().map(|o| o.tick))
            .max()
            .unwrap_or(0);
        let last = u64::try_from(last).unwrap_or(0);
        if self.shutdown_tick.is_some() || self.bundle.clock.starts_with("lockstep") {
            last
        } else {
            last.saturating_sub(1)
        }
    }

    /// The config the session ran with, with `seed` as `[drivers.sim] seed`.
    pub fn config(&self, seed: u64) -> Result<Config, SessionError> {
        let path = self
            .bundle
            .path_of(&self.dir, "config")
            .unwrap_or_default()
            .display()
            .to_string();
        let bad = |why: String| SessionError::Invalid {
            path: path.clone(),
            why,
        };
        let cfg =
            Config::from_toml_str(&self.config_text, &path).map_err(|e| bad(e.to_string()))?;
        let mut raw = cfg.into_raw();
        raw.drivers.sim.seed = seed;
        Config::from_raw(raw).map_err(|e| bad(e.to_string()))
    }
}

/// Loads and checks `dir` (see the module docs).
pub fn load(dir: &Path) -> Result<Session, SessionError> {
    let b = bundle::check(dir)?;
    let path_of = |role: &str| b.path_of(dir, role).unwrap_or_default();
    let invalid = |p: &Path, why: String| SessionError::Invalid {
        path: p.display().to_string(),
        why,
    };
    let config_path = path_of("config");
    let config_text =
        std::fs::read_to_string(&config_path).map_err(|e| invalid(&config_path, e.to_string()))?;
    let journal_path = path_of("journal");
    let journal_text = std::fs::read_to_string(&journal_path)
        .map_err(|e| invalid(&journal_path, e.to_string()))?;
    let lines = bundle::parse_journal(&journal_text).map_err(|e| invalid(&journal_path, e))?;

    let log_path = path_of("log");
    let mut reader =
        lcm::log::LogReader::open(&log_path).map_err(|e| invalid(&log_path, e.to_string()))?;
    let mut payloads: BTreeMap<(String, i64), VecDeque<Vec<u8>>> = BTreeMap::new();
    let mut outputs: BTreeMap<&'static str, Vec<RecordedOutput>> = BTreeMap::new();
    let mut actual_ns = BTreeMap::new();
    let mut samples = BTreeMap::new();
    let mut epoch: Option<i64> = None;
    let mut from_daemon_start = false;
    let mut shutdown_tick = None;
    let mut log_inputs = Vec::new();
    let mut world_in_log = false;
    let mut sim_scenario = false;
    while let Some(ev) = reader
        .next_event()
        .map_err(|e| invalid(&log_path, e.to_string()))?
    {
        let ch = ev.channel.as_str();
        let input_seq = hsc_tools::trial::bundles::input_seq(ch, &ev.data);
        if let Some(seq) = input_seq {
            world_in_log |= WORLD_CHANNELS.contains(&ch);
            payloads
                .entry((ch.to_string(), seq))
                .or_default()
                .push_back(ev.data.clone());
            log_inputs.push((ch.to_string(), seq, ev.data));
            continue;
        }
        let Some(&channel) = OUTPUT_CHANNELS.iter().find(|c| **c == ch) else {
            continue;
        };
        let tick = match channel {
            names::WHEEL_STATE => wheel_state_t::decode(&ev.data).ok().map(|m| {
                if let (Ok(t), Ok(a)) = (u64::try_from(m.tick), u64::try_from(m.actual_ns)) {
                    actual_ns.insert(t, a);
                    samples.insert(t, (m.encoder_counts, m.angle_rad, m.grip_force_n));
                }
                epoch.get_or_insert(m.utime - m.actual_ns / 1000);
                m.tick
            }),
            names::AUTHORITY => authority_t::decode(&ev.data).ok().map(|m| m.tick),
            names::EVENT => event_t::decode(&ev.data).ok().map(|m| {
                if m.seq == 0 && m.tick == 0 {
                    from_daemon_start = true;
                }
                if m.kind == event_t::KIND_TRANSITION && m.text.ends_with(": sim scenario") {
                    sim_scenario = true;
                }
                if m.text.starts_with("SHUTDOWN") {
                    shutdown_tick = Some(m.tick);
                }
                m.tick
            }),
            _ => status_t::decode(&ev.data).ok().map(|m| m.tick),
        };
        let Some(tick) = tick else {
            return Err(invalid(
                &log_path,
                format!("an undecodable {channel} message (wrong type or truncated)"),
            ));
        };
        outputs.entry(channel).or_default().push(RecordedOutput {
            channel,
            tick,
            data: ev.data,
        });
    }

    let (mut inputs, history) = match (
        b.path_of(dir, "history_journal"),
        b.path_of(dir, "history_log"),
    ) {
        (Some(j), Some(l)) => {
            let first = lines.first().map_or(0, |l| l.tick);
            (load_history(&j, &l, first)?, true)
        }
        _ => (Vec::new(), false),
    };
    let history_inputs = inputs.len();
    inputs.reserve(lines.len());
    for line in lines {
        if line.channel == ESTOP_FLAG {
            // A CMD_ESTOP's flag: no payload of its own (the command is its own line).
            inputs.push(RecordedInput {
                line,
                data: Vec::new(),
            });
            continue;
        }
        let data = payloads
            .get_mut(&(line.channel.clone(), line.seq))
            .and_then(VecDeque::pop_front)
            .ok_or_else(|| {
                invalid(
                    &log_path,
                    format!(
                        "the journal's {} seq {} (tick {}) is not in the log: the log does not \
                         hold every input the journal names",
                        line.channel, line.seq, line.tick
                    ),
                )
            })?;
        inputs.push(RecordedInput { line, data });
    }
    let epoch_utime = match (b.epoch_utime, epoch) {
        (Some(e), _) | (None, Some(e)) => e,
        (None, None) => {
            return Err(invalid(
                &log_path,
                "no wheel state in the log and no epoch_utime in the bundle: the loop's time \
                 origin is unknown"
                    .to_string(),
            ));
        }
    };
    Ok(Session {
        dir: dir.to_path_buf(),
        bundle: b,
        config_text,
        inputs,
        outputs,
        epoch_utime,
        actual_ns,
        samples,
        from_daemon_start,
        shutdown_tick,
        log_inputs,
        world_in_log,
        history,
        history_inputs,
        sim_scenario,
        sim_scenario_name: None,
        planned_last_tick: None,
        carried_clips: None,
    })
}

/// The history's inputs before tick `first` (the daemon run's journal lines and their payloads,
/// in journal order).
fn load_history(
    journal: &Path,
    log: &Path,
    first: u64,
) -> Result<Vec<RecordedInput>, SessionError> {
    let invalid = |p: &Path, why: String| SessionError::Invalid {
        path: p.display().to_string(),
        why,
    };
    let text = std::fs::read_to_string(journal).map_err(|e| invalid(journal, e.to_string()))?;
    let lines = bundle::parse_journal(&text).map_err(|e| invalid(journal, e))?;
    let mut reader = lcm::log::LogReader::open(log).map_err(|e| invalid(log, e.to_string()))?;
    let mut out = Vec::with_capacity(lines.len());
    for line in lines.into_iter().take_while(|l| l.tick < first) {
        let data = if line.channel == ESTOP_FLAG {
            Vec::new()
        } else {
            let ev = reader
                .next_event()
                .map_err(|e| invalid(log, e.to_string()))?
                .ok_or_else(|| invalid(log, format!("ends before the payload of {line:?}")))?;
            if ev.channel != line.channel {
                return Err(invalid(
                    log,
                    format!("{} where the history journal names {line:?}", ev.channel),
                ));
            }
            ev.data
        };
        out.push(RecordedInput { line, data });
    }
    Ok(out)
}
