//! Each trial folder as a session bundle (`bundle.json`, [`crate::bundle`]): written when the
//! run's daemon has stopped, because only then is hscd's input journal complete on disk (the
//! daemon buffers it). With `--start-daemon` hscd runs `--input-journal DIR/hscd.journal.jsonl`
//! and each trial folder gets its slice of it (`journal.jsonl`); with a daemon started by
//! someone else there is no journal, the bundle says so, and `hsc-replay` refuses it naming the
//! journal.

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
use hsc_lcmtypes::hsc::trial_cmd_t;

/// The journal file of a run's daemon, in the output folder.
pub const RUN_JOURNAL: &str = "hscd.journal.jsonl";
/// A trial's slice of it, in the trial folder.
pub const TRIAL_JOURNAL: &str = "journal.jsonl";
/// The daemon's config as run, in the trial folder.
pub const TRIAL_CONFIG: &str = "hscd.toml";

/// What every trial of one run shares.
#[derive(Debug, Clone)]
pub struct RunFacts<'a> {
    /// The effective config hscd ran with (`Config::to_toml_string`: its hash is
    /// `config_hash`).
    pub config_text: &'a str,
    pub config_hash: String,
    pub seed: u64,
    pub driver_set: String,
    pub lockstep: bool,
    pub epoch_utime: Option<i64>,
    /// `status_t.version` of the daemon.
    pub daemon_version: String,
    /// The run's whole journal, parsed; None without one.
    pub journal: Option<Vec<JournalLine>>,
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
