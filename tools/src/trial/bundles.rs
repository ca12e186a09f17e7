//! Each trial folder as a session bundle (`bundle.json`, [`crate::bundle`]): written when the
//! run's daemon has stopped, because only then is hscd's input journal complete on disk (the
//! daemon buffers it). With `--start-daemon` hscd runs `--input-journal DIR/hscd.journal.jsonl`
//! and each trial folder gets its slice of it (`journal.jsonl`); with a daemon started by
//! someone else there is no journal, the bundle says so, and `hsc-replay` refuses it naming the
//! journal.
//!
//! A later trial of a real-time run also names the daemon's history (roles `history_journal`,
//! `history_log`: files of the run's output folder, [`HISTORY_DIR`], shared by the run's
//! trials): every journalled input of the run, with its payload from the trials' logs. On the
//! real-time clock the simulated wheel and its grip noise
//! run on from one trial to the next (nothing resets them at ARM, unlike a lockstep
//! rehearsal), so a later trial is reproducible only from the daemon's start: `hsc-replay`
//! replays the history from tick 0, then the trial, and compares the trial's own window. So
//! does a first trial with journalled inputs before its own: a driving trial's world sends road
//! torque and hands (the grip) from its start, before the ARM.

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Context;

use super::drive::{METRICS_FILE, PARTICIPANT_FILE, SCENARIO_FILE};
use super::order::PlannedTrial;
use super::protocol::{Protocol, ScenarioSource};
use crate::bundle::{
    BUNDLE_FORMAT, Bundle, CarriedCommand, JournalLine, Program, UNKNOWN_COMMIT, file_entry,
    journal_text, slice_journal,
};
use hsc_control::{Condition, Solver};
use hsc_lcmtypes::channels::names;
use hsc_lcmtypes::hsc::trial_cmd_t;

/// The journal file of a run's daemon, in the output folder.
pub const RUN_JOURNAL: &str = "hscd.journal.jsonl";
/// A trial's slice of it, in the trial folder.
pub const TRIAL_JOURNAL: &str = "journal.jsonl";
/// The daemon's config as run, in the trial folder.
pub const TRIAL_CONFIG: &str = "hscd.toml";

/// The folder, in the run's output folder, of each daemon run's history: its journal
/// (`<id>.journal.jsonl`) and its inputs' payloads in journal order (`<id>.inputs.lcm`, an LCM
/// log, each event stamped with its receive time), `<id>` the journal's SHA-256 prefix.
pub const HISTORY_DIR: &str = "history";

/// The journal's pseudo-channel of a CMD_ESTOP's flag (hscd's `runtime::io::ESTOP_FLAG`).
const ESTOP_FLAG: &str = "estop_flag";

/// The `seq` of a message on one of hscd's input channels (None: another channel, or
/// undecodable), the key the journal names it by.
pub fn input_seq(channel: &str, data: &[u8]) -> Option<i64> {
    use hsc_lcmtypes::hsc::{
        automation_intent_t, estop_t, human_intent_t, road_torque_t, sim_human_t,
    };
    use lcm::Message;
    match channel {
        names::HUMAN_INTENT => human_intent_t::decode(data).ok().map(|m| m.seq),
        names::AUTOMATION_INTENT => automation_intent_t::decode(data).ok().map(|m| m.seq),
        names::TRIAL_CMD => trial_cmd_t::decode(data).ok().map(|m| m.seq),
        names::ESTOP => estop_t::decode(data).ok().map(|m| m.seq),
        names::ROAD_TORQUE => road_torque_t::decode(data).ok().map(|m| m.seq),
        names::SIM_HUMAN => sim_human_t::decode(data).ok().map(|m| m.seq),
        _ => None,
    }
}

/// What every trial of one run shares.
#[derive(Debug, Clone)]
pub struct RunFacts<'a> {
    /// The effective config hscd ran with (`Config::to_toml_string`: its hash is
    /// `config_hash`).
    pub config_text: &'a str,
    /// hscd's hash of that config (16 hex digits).
    pub config_hash: String,
    /// The simulated set's seed.
    pub seed: u64,
    /// `"sim"` or `"hardware"`.
    pub driver_set: String,
    /// The daemon ran on the manual clock in lockstep (a rehearsal).
    pub lockstep: bool,
    /// Wall-clock µs at loop time 0 (a rehearsal's `--epoch-utime`), when known.
    pub epoch_utime: Option<i64>,
    /// `status_t.version` of the daemon.
    pub daemon_version: String,
    /// The run's whole journal, parsed; None without one.
    pub journal: Option<Vec<JournalLine>>,
}

/// A run's history files (in `OUT/history/`).
struct RunHistory {
    /// File names of the run's journal and of its inputs' payloads.
    journal: String,
    inputs: String,
    /// The payloads cover the journal's lines before this tick only (None: all of them).
    complete_before: Option<u64>,
}

/// Writes (once: the names are the journal's SHA-256, so a resumed run's new daemon never
/// overwrites an earlier one's) the history of the run whose journal is `lines` into
/// `out/history/`: the journal, and every journalled input's payload in journal order, found in
/// the run's trial logs (`out/*/*/log.lcm`, matched by channel and seq). The payloads stop at
/// the first input no trial log holds (between trials, say): later trials then have no history.
fn run_history(out: &Path, lines: &[JournalLine]) -> anyhow::Result<RunHistory> {
    use std::collections::VecDeque;
    let text = journal_text(lines);
    let stem = crate::bundle::sha256_hex(text.as_bytes())[..16].to_string();
    let dir = out.join(HISTORY_DIR);
    let journal = format!("{stem}.journal.jsonl");
    let inputs = format!("{stem}.inputs.lcm");
    let incomplete = dir.join(format!("{stem}.incomplete-before"));
    let complete_before = |dir: &Path| -> Option<u64> {
        std::fs::read_to_string(dir.join(format!("{stem}.incomplete-before")))
            .ok()
            .and_then(|t| t.trim().parse().ok())
    };
    if dir.join(&journal).exists() && dir.join(&inputs).exists() {
        return Ok(RunHistory {
            complete_before: complete_before(&dir),
            journal,
            inputs,
        });
    }
    std::fs::create_dir_all(&dir).with_context(|| format!("creating {}", dir.display()))?;
    let mut payloads: BTreeMap<(String, i64), VecDeque<Vec<u8>>> = BTreeMap::new();
    let mut logs = Vec::new();
    for p in std::fs::read_dir(out).with_context(|| format!("reading {}", out.display()))? {
        let p = p?.path();
        if p.is_dir() && p.file_name().is_some_and(|n| n != HISTORY_DIR) {
            for t in std::fs::read_dir(&p)? {
                let log = t?.path().join("log.lcm");
                if log.is_file() {
                    logs.push(log);
                }
            }
        }
    }
    logs.sort();
    for log in &logs {
        let mut r =
            lcm::log::LogReader::open(log).with_context(|| format!("reading {}", log.display()))?;
        while let Some(ev) = r
            .next_event()
            .with_context(|| format!("reading {}", log.display()))?
        {
            if let Some(seq) = input_seq(&ev.channel, &ev.data) {
                payloads
                    .entry((ev.channel.clone(), seq))
                    .or_default()
                    .push_back(ev.data);
            }
        }
    }
    let path = dir.join(&inputs);
    let mut w = lcm::log::LogWriter::create(&path)
        .with_context(|| format!("creating {}", path.display()))?;
    let mut stop = None;
    for l in lines {
        if l.channel == ESTOP_FLAG {
            continue; // a CMD_ESTOP's flag: no payload of its own
        }
        let Some(data) = payloads
            .get_mut(&(l.channel.clone(), l.seq))
            .and_then(VecDeque::pop_front)
        else {
            stop = Some(l.tick);
            break;
        };
        w.write_event(l.recv_utime, &l.channel, &data)
            .with_context(|| format!("writing {}", path.display()))?;
    }
    w.flush()
        .with_context(|| format!("writing {}", path.display()))?;
    if let Some(t) = stop {
        std::fs::write(&incomplete, format!("{t}\n"))
            .with_context(|| format!("writing {}", incomplete.display()))?;
    }
    std::fs::write(dir.join(&journal), text).with_context(|| format!("writing {journal}"))?;
    Ok(RunHistory {
        journal,
        inputs,
        complete_before: stop,
    })
}

/// This build's identity: version and the commit given at build time in `HSC_GIT_COMMIT`
/// (release builds set it; a plain `cargo build` records "unknown").
pub fn this_program(name: &str) -> Program {
    Program {
        name: name.to_string(),
        version: env!("CARGO_PKG_VERSION").to_string(),
        commit: option_env!("HSC_GIT_COMMIT")
            .unwrap_or(UNKNOWN_COMMIT)
            .to_string(),
    }
}

/// Writes `folder/bundle.json` for trial `t` (and its journal slice and config copy).
/// `previous`: the trial the same daemon ran before this one (its condition fields are still in
/// force when this one arms).
pub fn write_trial_bundle(
    folder: &Path,
    p: &Protocol,
    t: &PlannedTrial,
    previous: Option<&PlannedTrial>,
    run: &RunFacts<'_>,
) -> anyhow::Result<()> {
    let log = folder.join("log.lcm");
    if !log.exists() {
        // A trial that never got to record: nothing to replay.
        return Ok(());
    }
    std::fs::write(folder.join(TRIAL_CONFIG), run.config_text)
        .with_context(|| format!("writing {}/{TRIAL_CONFIG}", folder.display()))?;
    let mut files = BTreeMap::new();
    let entry = |name: &str| file_entry(folder, name).with_context(|| format!("hashing {name}"));
    files.insert("log".to_string(), entry("log.lcm")?);
    files.insert("config".to_string(), entry(TRIAL_CONFIG)?);
    if let Some(lines) = &run.journal
        && let Some(slice) = slice_journal(lines, &log)?
    {
        std::fs::write(folder.join(TRIAL_JOURNAL), journal_text(&slice))
            .with_context(|| format!("writing {TRIAL_JOURNAL}"))?;
        files.insert("journal".to_string(), entry(TRIAL_JOURNAL)?);
        if !run.lockstep
            && let Some(first) = slice.first().map(|l| l.tick)
            && (previous.is_some() || lines.iter().any(|l| l.tick < first))
        {
            // A later trial, or a first one with inputs before its own (in real time the world
            // sends road torque and hands from its start, before the ARM): the daemon's state
            // at the trial's first input depends on them, so the replay starts at tick 0.
            // The trial folder is OUT/<participant>/<trial>: the run's history lives in OUT.
            let out = folder
                .parent()
                .and_then(Path::parent)
                .unwrap_or(Path::new("."));
            let h = run_history(out, lines)?;
            if h.complete_before.is_none_or(|t| first <= t) {
                for (role, name) in [("history_journal", &h.journal), ("history_log", &h.inputs)] {
                    let rel = format!("../../{HISTORY_DIR}/{name}");
                    files.insert(role.to_string(), entry(&rel)?);
                }
            } else {
                tracing::warn!(
                    folder = %folder.display(),
                    "an input before this trial is in no trial's log: the bundle has no history \
                     (hsc-replay verify will report where it differs)"
                );
            }
        }
    }
    for (role, name) in [
        ("trial", "trial.json"),
        ("scenario", SCENARIO_FILE),
        ("participant", PARTICIPANT_FILE),
        ("drive", METRICS_FILE),
    ] {
        if folder.join(name).exists() {
            files.insert(role.to_string(), entry(name)?);
        }
    }
    let participant_params = match std::fs::read_to_string(folder.join(PARTICIPANT_FILE)) {
        Ok(text) => toml::from_str::<toml::Value>(&text)
            .ok()
            .and_then(|v| serde_json::to_value(v).ok()),
        Err(_) => None,
    };
    let cond = &p.conditions[t.condition];
    let scen = &p.scenarios[t.scenario];
    let b = Bundle {
        format: BUNDLE_FORMAT.to_string(),
        kind: "trial".to_string(),
        files,
        config_hash: run.config_hash.clone(),
        seed: run.seed,
        driver_set: run.driver_set.clone(),
        // hsc-trial runs its lockstep daemon with --lockstep-hold.
        clock: if run.lockstep {
            "lockstep-hold"
        } else {
            "realtime"
        }
        .to_string(),
        epoch_utime: run.epoch_utime,
        condition: Some(cond.kind.name().to_string()),
        condition_name: Some(cond.name.clone()),
        trial_id: i32::try_from(t.trial_id).ok(),
        participant: Some(t.participant.clone()),
        participant_params,
        scenario: Some(match &scen.source {
            ScenarioSource::Script(s) => format!("{}: script {s}", scen.name),
            ScenarioSource::Drive { path, .. } => format!("{}: drive {path}", scen.name),
        }),
        world_seed: scen.drive().map(|_| super::drive::noise_seed(p, t)),
        software: vec![
            this_program("hsc-trial"),
            Program {
                name: "hscd".to_string(),
                version: run.daemon_version.clone(),
                commit: UNKNOWN_COMMIT.to_string(),
            },
        ],
        counterfactual: None,
        carried: previous.map(|prev| {
            let c = &p.conditions[prev.condition];
            CarriedCommand {
                condition: match c.kind {
                    Condition::Adaptive => trial_cmd_t::CONDITION_ADAPTIVE,
                    Condition::Fixed => trial_cmd_t::CONDITION_FIXED,
                },
                epsilon_nm: c.eps_nm,
                solver: match c.solver {
                    Solver::Clamp => trial_cmd_t::SOLVER_CLAMP,
                    Solver::Bounded => trial_cmd_t::SOLVER_BOUNDED,
                },
                fixed_b_a_nms_per_rad: c.z_a.b_nms_per_rad,
                fixed_k_a_nm_per_rad: c.z_a.k_nm_per_rad,
            }
        }),
    };
    crate::bundle::write(folder, &b)
        .with_context(|| format!("writing {}/bundle.json", folder.display()))
}
