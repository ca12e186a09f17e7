//! A driving trial's world re-run in process beside the replayed loop (a driving
//! counterfactual): hsc-drive's sans-IO [`Link`] in lockstep, built from the bundle's drive
//! scenario, participant, world seed and trial length exactly as hsc-trial started hsc-drive,
//! fed the replayed HSC_EVENT and HSC_WHEEL_STATE messages in publishing order, its road
//! torque, simulated-participant and intent messages fed back to the loop as inputs — what the
//! live `hscd --lockstep` ↔ `hsc-drive --lockstep` pair does over the bus.
//!
//! Why this is exact: under lockstep every message the world sends is a function of the wheel
//! states and the trial-start event alone (`hsc_drive_tool::link`), and the loop takes a world
//! message only at the ticks its range covers; the live loop waits for a block that the wheel
//! state of the tick before released, so handing the world's answer to tick t over before tick
//! t + 1 is what the live pair did. The one message the live world answers *within* a tick is
//! the trial start: the loop waits at t0 for block [t0, t0 + B), which the world sends on
//! seeing the KIND_TRIAL_START event of t0. That event is taken from the recording (its tick,
//! utime and trial id), handed to the world before tick t0, and checked against the replayed
//! one after it: a counterfactual whose trial started otherwise is refused, not guessed.
//!
//! Real-time driving trials have no exact world re-run (there the world's messages depended on
//! when they arrived): their counterfactual runs this world beside their lockstep rehearsal
//! ([`crate::rehearsal`]), whose planned trial start is handed over the same way.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use hsc_daemon::config::Config;
use hsc_daemon::replay::Output;
use hsc_drive::World;
use hsc_drive::metrics::DriveSummary;
use hsc_drive_tool::link::{
    DEFAULT_BLOCK_TICKS, DEFAULT_TICK_HZ, DEFAULT_VEHICLE_EVERY, Link, LinkConfig, Mode, Out,
    TrialDone,
};
use hsc_lcmtypes::channels::{self, names};
use hsc_lcmtypes::hsc::{automation_intent_t, event_t, human_intent_t};
use lcm::Message;

use crate::session::{RecordedInput, Session, WORLD_CHANNELS};

/// How a trial's world was run (what hsc-trial gave hsc-drive), from the bundle.
#[derive(Debug, Clone, PartialEq)]
pub struct WorldSpec {
    /// The drive scenario file (the trial folder's copy).
    pub scenario: PathBuf,
    /// The participant file hsc-trial wrote for hsc-drive.
    pub participant: PathBuf,
    /// `hsc-drive --seed` (the bundle's `world_seed`).
    pub seed: u64,
    /// `--duration-s`: the trial's planned length (trial.json `planned_s`).
    pub duration_s: f64,
}

/// Why a bundle has no [`WorldSpec`]: the file or field that is missing.
#[derive(Debug, thiserror::Error)]
pub enum WorldSpecError {
    /// The manifest lists no file of this role (`scenario`, `participant`, `trial`).
    #[error("the bundle names no {role} file")]
    NoFile {
        /// The file's role in the manifest.
        role: &'static str,
    },
    /// The manifest has no `world_seed`.
    #[error("the bundle has no world_seed (the world's noise seed)")]
    NoWorldSeed,
    /// trial.json could not be read.
    #[error("{}: {source}", path.display())]
    Read {
        /// The trial file.
        path: PathBuf,
        /// The read's error.
        source: std::io::Error,
    },
    /// trial.json is not JSON or has no finite positive `planned_s`.
    #[error("{}: no positive planned_s", path.display())]
    NoPlannedS {
        /// The trial file.
        path: PathBuf,
    },
}

impl WorldSpec {
    /// The spec of `s`, or why it has none.
    pub fn of(s: &Session) -> Result<Self, WorldSpecError> {
        let file = |role: &'static str| {
            s.bundle
                .path_of(&s.dir, role)
                .ok_or(WorldSpecError::NoFile { role })
        };
        let scenario = file("scenario")?;
        let participant = file("participant")?;
        let seed = s.bundle.world_seed.ok_or(WorldSpecError::NoWorldSeed)?;
        let trial = file("trial")?;
        let text = std::fs::read_to_string(&trial).map_err(|source| WorldSpecError::Read {
            path: trial.clone(),
            source,
        })?;
        let duration_s = serde_json::from_str::<serde_json::Value>(&text)
            .ok()
            .and_then(|v| v.get("planned_s")?.as_f64())
            .filter(|d| d.is_finite() && *d > 0.0)
            .ok_or_else(|| WorldSpecError::NoPlannedS {
                path: trial.clone(),
            })?;
        Ok(Self {
            scenario,
            participant,
            seed,
            duration_s,
        })
    }

    /// The world's link as hsc-drive built it (`hsc-drive run --lockstep` with hsc-trial's
    /// arguments: the scenario cut to the trial, the participant file, the seed, the config's
    /// Ts and Np, hsc-drive's defaults for the rest).
    pub fn link(&self, cfg: &Config) -> anyhow::Result<(Link, String)> {
        let mut scenario = hsc_drive_tool::load::scenario(&self.scenario)?;
        scenario.duration_s = scenario.duration_s.min(self.duration_s);
        let participant = hsc_drive_tool::load::participant(&self.participant)?;
        let source = hsc_drive_tool::link::source_of(&scenario);
        let dt_s = 1.0 / DEFAULT_TICK_HZ;
        let world = World::new(scenario, participant, self.seed, dt_s);
        let link_cfg = LinkConfig {
            mode: Mode::Lockstep,
            dt_s,
            ts_s: cfg.controller().ts_s,
            np: cfg.controller().np as usize,
            block_ticks: DEFAULT_BLOCK_TICKS,
            vehicle_every: DEFAULT_VEHICLE_EVERY,
            source: source.clone(),
        };
        let link = Link::new(link_cfg, world).map_err(|e| anyhow::anyhow!("{e}"))?;
        Ok((link, source))
    }
}

/// The world beside a replay (see the module docs).
#[derive(Debug)]
pub struct InProcessWorld {
    link: Link,
    /// The `source` of the world's messages: the recorded ones it replaces.
    source: String,
    /// What the world sent after the last tick, for the loop before the next.
    pending: Vec<Out>,
    /// The recorded trial starts (tick → event), handed to the world before their tick.
    starts: std::collections::BTreeMap<i64, event_t>,
    /// The trial start handed over before this tick (checked against the replayed one).
    start_fed: Option<event_t>,
    /// The vehicle states the world sent (the counterfactual's log keeps them).
    pub vehicle: Vec<(i64, Vec<u8>)>,
    /// The trial the world finished (its driving metrics).
    pub done: Option<TrialDone>,
}

impl InProcessWorld {
    /// The world of session `s` on config `cfg`.
    pub fn new(s: &Session, cfg: &Config) -> anyhow::Result<Self> {
        let spec = WorldSpec::of(s).map_err(|why| {
            anyhow::anyhow!(
                "{}: the driving world cannot be re-run: {why}",
                s.dir.display()
            )
        })?;
        let (link, source) = spec
            .link(cfg)
            .with_context(|| format!("{}: the trial's world", s.dir.display()))?;
        let starts = s
            .outputs
            .get(names::EVENT)
            .into_iter()
            .flatten()
            .filter_map(|o| event_t::decode(&o.data).ok())
            .filter(|e| e.kind == event_t::KIND_TRIAL_START)
            .map(|e| (e.tick, e))
            .collect();
        Ok(Self {
            link,
            source,
            pending: Vec::new(),
            starts,
            start_fed: None,
            vehicle: Vec::new(),
            done: None,
        })
    }

    /// Whether a recorded input was the world's (the re-run world sends its own instead): the
    /// road torque and simulated-participant messages, and the intents with the world's source.
    pub fn replaces(&self, i: &RecordedInput) -> bool {
        let ch = i.line.channel.as_str();
        if WORLD_CHANNELS.contains(&ch) {
            return true;
        }
        match ch {
            names::HUMAN_INTENT => {
                human_intent_t::decode(&i.data).is_ok_and(|m| m.source == self.source)
            }
            names::AUTOMATION_INTENT => {
                automation_intent_t::decode(&i.data).is_ok_and(|m| m.source == self.source)
            }
            _ => false,
        }
    }

    /// The world's messages for tick `t` (channel, payload, utime as the receive time): what it
    /// answered to the ticks before, and at a recorded trial start the answer to that start.
    pub fn before_tick(&mut self, t: u64) -> Vec<(&'static str, Vec<u8>, i64)> {
        let t = i64::try_from(t).unwrap_or(i64::MAX);
        if let Some(ev) = self.starts.get(&t) {
            let mut out = std::mem::take(&mut self.pending);
            self.link.on_event(ev, &mut out);
            self.pending = out;
            self.start_fed = Some(ev.clone());
        }
        let mut msgs = Vec::with_capacity(self.pending.len());
        for o in self.pending.drain(..) {
            let (ch, data, utime) = match &o {
                Out::Road(m) => (channels::ROAD_TORQUE.name(), m.encode(), m.utime),
                Out::Hands(m) => (channels::SIM_HUMAN.name(), m.encode(), m.utime),
                Out::Human(m) => (channels::HUMAN_INTENT.name(), m.encode(), m.utime),
                Out::Automation(m) => (channels::AUTOMATION_INTENT.name(), m.encode(), m.utime),
                Out::Vehicle(m) => {
                    if let Ok(d) = m.encode() {
                        self.vehicle.push((m.utime, d));
                    }
                    continue;
                }
            };
            if let Ok(data) = data {
                msgs.push((ch, data, utime));
            }
        }
        msgs
    }

    /// Hands the world what tick `t` published (its events and wheel states, in order).
    pub fn after_tick(&mut self, t: u64, published: &[Output]) -> anyhow::Result<()> {
        let t = i64::try_from(t).unwrap_or(i64::MAX);
        let fed = self.start_fed.take();
        let mut started = None;
        for o in published {
            let done = match o {
                Output::Event(e) if e.kind == event_t::KIND_TRIAL_START => {
                    started = Some(e);
                    None
                }
                Output::Event(e) => self.link.on_event(e, &mut self.pending),
                Output::Wheel(w) => self.link.on_wheel(w, &mut self.pending),
                _ => None,
            };
            if done.is_some() {
                self.done = done;
            }
        }
        let same = |a: &event_t, b: &event_t| {
            (a.tick, a.utime, a.trial_id) == (b.tick, b.utime, b.trial_id)
        };
        match (fed, started) {
            (None, None) => Ok(()),
            (Some(f), Some(s)) if same(&f, s) => Ok(()),
            (f, s) => bail!(
                "tick {t}: the replayed trial start ({}) is not the recorded one ({}): the world \
                 answers the start within its tick, so its re-run needs the recorded start",
                s.map_or("none".to_string(), |e| format!(
                    "trial {} at tick {}",
                    e.trial_id, e.tick
                )),
                f.map_or("none".to_string(), |e| format!(
                    "trial {} at tick {}",
                    e.trial_id, e.tick
                )),
            ),
        }
    }

    /// The finished trial's driving metrics, if it finished.
    pub fn summary(&self) -> Option<DriveSummary> {
        self.done.as_ref().map(|d| d.metrics)
    }
}

/// The driving metrics a trial folder's world wrote (`drive.jsonl`'s last line), if any.
pub fn recorded_summary(dir: &Path, s: &Session) -> Option<DriveSummary> {
    summary_file(&s.bundle.path_of(dir, "drive")?)
}

/// The driving metrics of a `drive.jsonl` (hsc-drive's `--metrics-out`: its last line).
pub fn summary_file(path: &Path) -> Option<DriveSummary> {
    let text = std::fs::read_to_string(path).ok()?;
    let line = text.lines().rfind(|l| !l.trim().is_empty())?;
    serde_json::from_str::<serde_json::Value>(line)
        .ok()
        .and_then(|v| serde_json::from_value(v.get("metrics")?.clone()).ok())
}
