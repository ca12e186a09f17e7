//! One trial's record (`trial.json` in its folder) and the results table built from all of
//! them (`results.csv`, `results.json`), rebuilt after every trial so a resumed run's table
//! has every finished trial exactly once.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::Context;
use serde::{Deserialize, Serialize};

use hsc_drive::metrics::DriveSummary;

use super::metrics::TrialMetrics;
use super::progress::write_atomic;

/// `trial.json`: one trial's identity, outcome and metrics, written into its folder when it
/// ends; results.csv and the report are built from these.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialRecord {
    /// [`RECORD_FORMAT`].
    pub format: String,
    /// Trial id (0, 1, … in running order).
    pub trial_id: u32,
    /// Participant code.
    pub participant: String,
    /// The condition's name.
    pub condition: String,
    /// `adaptive` or `fixed`.
    pub condition_kind: String,
    /// The scenario's name.
    pub scenario: String,
    /// Repetition, from 0.
    pub repetition: u32,
    /// Position in the participant's order for this repetition, from 0.
    pub position: u32,
    /// `done` or `failed`.
    pub outcome: String,
    /// Why it failed (fault, E-stop, error); empty when done.
    pub reason: String,
    /// When the trial started, µs since the epoch (the daemon's timeline in a lockstep run).
    pub start_utime: i64,
    /// When it ended, same clock.
    pub end_utime: i64,
    /// Trial length asked for, s.
    pub planned_s: f64,
    /// The trial folder, relative to the output folder.
    pub folder: String,
    /// The log file, relative to the trial folder.
    pub log: String,
    /// The daemon's controller sample time Ts, s.
    pub ts_s: f64,
    /// Log events (messages) the trial's recorder wrote.
    pub events: u64,
    /// Messages the recorder's subscription lost to a full queue.
    pub dropped: u64,
    /// Hash of the daemon config the trial ran under (a resume checks it).
    pub daemon_config_hash: String,
    /// Run under `--rehearse` (shortened; not data).
    pub rehearsal: bool,
    /// The controller metrics from the trial's log.
    pub metrics: TrialMetrics,
    /// A drive scenario's driving metrics (hsc-drive's, for the trial).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub drive: Option<DriveSummary>,
}

/// `format` of a [`TrialRecord`].
pub const RECORD_FORMAT: &str = "hsc-trial-record/1";
/// A record's file name in its trial folder.
pub const RECORD_FILE: &str = "trial.json";

/// Columns of results.csv, in order.
pub const COLUMNS: [&str; 31] = [
    "trial_id",
    "participant",
    "condition",
    "condition_kind",
    "scenario",
    "repetition",
    "position",
    "outcome",
    "steps",
    "mean_abs_differential_torque_nm",
    "rms_differential_torque_nm",
    "mean_authority_share",
    "rms_theta_s_minus_theta_h_rad",
    "time_total_torque_below_eps_s",
    "fault_flags",
    "events",
    "dropped",
    "reason",
    // Drive scenarios only (empty otherwise): hsc-drive's driving metrics.
    "lane_rms_m",
    "lane_max_m",
    "human_path_rms_m",
    "human_path_max_m",
    "automation_path_rms_m",
    "automation_path_max_m",
    "lane_departures",
    "time_out_of_lane_s",
    "min_tlc_s",
    "steering_reversals_per_min",
    "collisions",
    "min_obstacle_clearance_m",
    "drive_duration_s",
];

impl TrialRecord {
    /// Write `folder/trial.json` atomically.
    pub fn save(&self, folder: &Path) -> anyhow::Result<()> {
        write_atomic(
            &folder.join(RECORD_FILE),
            serde_json::to_string_pretty(self)?.as_bytes(),
        )
    }

    /// Read `folder/trial.json`.
    pub fn load(folder: &Path) -> anyhow::Result<Self> {
        let p = folder.join(RECORD_FILE);
        let text =
            std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))?;
        serde_json::from_str(&text).with_context(|| format!("parsing {}", p.display()))
    }

    fn cells(&self) -> Vec<String> {
        let m = &self.metrics;
        let mut cells = vec![
            self.trial_id.to_string(),
            self.participant.clone(),
            self.condition.clone(),
            self.condition_kind.clone(),
            self.scenario.clone(),
            self.repetition.to_string(),
            self.position.to_string(),
            self.outcome.clone(),
            m.steps.to_string(),
            m.mean_abs_differential_torque_nm.to_string(),
            m.rms_differential_torque_nm.to_string(),
            m.mean_authority_share.to_string(),
            m.rms_theta_s_minus_theta_h_rad.to_string(),
            m.time_total_torque_below_eps_s.to_string(),
            m.fault_flags.to_string(),
            self.events.to_string(),
            self.dropped.to_string(),
            self.reason.clone(),
        ];
        let opt = |v: Option<f64>| v.map(|v| v.to_string()).unwrap_or_default();
        match &self.drive {
            Some(d) => cells.extend([
                d.lane_rms_m.to_string(),
                d.lane_max_m.to_string(),
                d.human_path_rms_m.to_string(),
                d.human_path_max_m.to_string(),
                d.automation_path_rms_m.to_string(),
                d.automation_path_max_m.to_string(),
                d.lane_departures.to_string(),
                d.time_out_of_lane_s.to_string(),
                opt(d.min_tlc_s),
                d.steering_reversals_per_min.to_string(),
                d.collisions.to_string(),
                opt(d.min_obstacle_clearance_m),
                d.duration_s.to_string(),
            ]),
            None => cells.extend(std::iter::repeat_n(String::new(), 13)),
        }
        cells
    }
}

/// Writes DIR/results.csv and DIR/results.json (atomically) for `records`.
pub fn write_table(dir: &Path, records: &[TrialRecord]) -> anyhow::Result<()> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(COLUMNS)?;
    for r in records {
        w.write_record(r.cells())?;
    }
    let bytes = w.into_inner().map_err(|e| anyhow::anyhow!("csv: {e}"))?;
    write_atomic(&dir.join("results.csv"), &bytes)?;
    write_atomic(
        &dir.join("results.json"),
        serde_json::to_string_pretty(records)?.as_bytes(),
    )
}

/// The table as aligned text, one line per trial (for the terminal).
pub fn format_table(records: &[TrialRecord]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "{:>5} {:<8} {:<12} {:<10} {:<7} {:>9} {:>9} {:>7} {:>10} {:>8} {:>6}",
        "trial",
        "part.",
        "condition",
        "scenario",
        "outcome",
        "mean|d|",
        "rms d",
        "share",
        "rms θS−θH",
        "t<eps s",
        "faults"
    );
    for r in records {
        let m = &r.metrics;
        let _ = writeln!(
            out,
            "{:>5} {:<8} {:<12} {:<10} {:<7} {:>9.4} {:>9.4} {:>7.3} {:>10.4} {:>8.1} {:>6}",
            r.trial_id,
            r.participant,
            r.condition,
            r.scenario,
            r.outcome,
            m.mean_abs_differential_torque_nm,
            m.rms_differential_torque_nm,
            m.mean_authority_share,
            m.rms_theta_s_minus_theta_h_rad,
            m.time_total_torque_below_eps_s,
            if m.fault_flags == 0 {
                "-".to_string()
            } else {
                format!("{:#x}", m.fault_flags)
            }
        );
    }
    out
}
