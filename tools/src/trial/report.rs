//! `hsc-trial report DIR`: the summary per condition and scenario (mean ± SD over trials) and
//! plots comparing the conditions like the paper's Fig 6: per scenario, the differential torque
//! d = tau_H − tau_A and the authority share over the trial, one panel per condition, one line
//! per trial, side-by-side panels on one y range.

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use hsc_lcmtypes::hsc::authority_t;
use lcm::Message;
use lcm::log::LogReader;

use super::results::{RECORD_FILE, TrialRecord, format_table, write_table};
use crate::sim::figures::model::PALETTE;
use crate::sim::figures::{Figure, Panel, Series, write_png_and_svg};

/// Every `trial.json` under DIR (participant/trial folders), in trial-id order.
pub fn load_records(dir: &Path) -> anyhow::Result<Vec<TrialRecord>> {
    let mut out = Vec::new();
    for part in std::fs::read_dir(dir).with_context(|| format!("reading {}", dir.display()))? {
        let part = part?.path();
        if !part.is_dir() {
            continue;
        }
        for trial in std::fs::read_dir(&part)? {
            let trial = trial?.path();
            if trial.join(RECORD_FILE).is_file() {
                out.push(TrialRecord::load(&trial)?);
            }
        }
    }
    out.sort_by_key(|r| r.trial_id);
    Ok(out)
}

/// Mean and sample standard deviation (0 for fewer than two values).
pub fn mean_sd(v: &[f64]) -> (f64, f64) {
    if v.is_empty() {
        return (0.0, 0.0);
    }
    let n = v.len() as f64;
    let mean = v.iter().sum::<f64>() / n;
    let sd = if v.len() < 2 {
        0.0
    } else {
        (v.iter().map(|x| (x - mean).powi(2)).sum::<f64>() / (n - 1.0)).sqrt()
    };
    (mean, sd)
}

/// One summary row: a condition in a scenario.
#[derive(Debug, Clone, PartialEq)]
pub struct SummaryRow {
    pub scenario: String,
    pub condition: String,
    pub trials: usize,
    pub mean_abs_d_nm: (f64, f64),
    pub rms_d_nm: (f64, f64),
    pub share: (f64, f64),
    pub rms_err_rad: (f64, f64),
    pub below_eps_s: (f64, f64),
}

/// Done trials grouped by (scenario, condition), in first-appearance order of the table.
pub fn summary(records: &[TrialRecord]) -> Vec<SummaryRow> {
    let mut groups: BTreeMap<(String, String), Vec<&TrialRecord>> = BTreeMap::new();
    for r in records.iter().filter(|r| r.outcome == "done") {
        groups
            .entry((r.scenario.clone(), r.condition.clone()))
            .or_default()
            .push(r);
    }
    groups
        .into_iter()
        .map(|((scenario, condition), rs)| {
            let col =
                |f: fn(&TrialRecord) -> f64| mean_sd(&rs.iter().map(|r| f(r)).collect::<Vec<_>>());
            SummaryRow {
                scenario,
                condition,
                trials: rs.len(),
                mean_abs_d_nm: col(|r| r.metrics.mean_abs_differential_torque_nm),
                rms_d_nm: col(|r| r.metrics.rms_differential_torque_nm),
                share: col(|r| r.metrics.mean_authority_share),
                rms_err_rad: col(|r| r.metrics.rms_theta_s_minus_theta_h_rad),
                below_eps_s: col(|r| r.metrics.time_total_torque_below_eps_s),
            }
        })
        .collect()
}

pub fn summary_text(records: &[TrialRecord]) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "\nsummary per condition (mean ± SD over trials):\n{:<10} {:<12} {:>3} {:>17} {:>17} {:>15} {:>17} {:>13}",
        "scenario",
        "condition",
        "n",
        "mean|d| N·m",
        "rms d N·m",
        "share",
        "rms θS−θH rad",
        "t<eps s"
    );
    let pm = |(m, s): (f64, f64), w: usize| {
        format!("{m:.4} ± {s:.4}")
            .chars()
            .take(w)
            .collect::<String>()
    };
    for r in summary(records) {
        let _ = writeln!(
            out,
            "{:<10} {:<12} {:>3} {:>17} {:>17} {:>15} {:>17} {:>13}",
            r.scenario,
            r.condition,
            r.trials,
            pm(r.mean_abs_d_nm, 17),
            pm(r.rms_d_nm, 17),
            pm(r.share, 15),
            pm(r.rms_err_rad, 17),
            format!("{:.1} ± {:.1}", r.below_eps_s.0, r.below_eps_s.1),
        );
    }
    out
}

/// (t since the trial's first step [s], d, share) per controller step of the trial.
fn trial_series(folder: &Path, rec: &TrialRecord) -> anyhow::Result<Vec<(f64, f64, f64)>> {
    let path = folder.join(&rec.log);
    let mut reader =
        LogReader::open(&path).with_context(|| format!("opening {}", path.display()))?;
    let mut steps = Vec::new();
    while let Some(ev) = reader.next_event()? {
        if ev.channel == "HSC_AUTHORITY" {
            if let Ok(a) = authority_t::decode(&ev.data) {
                if a.trial_id == rec.trial_id as i32 {
                    steps.push(a);
                }
            }
        }
    }
    let Some(first) = steps.first().map(|a| a.step) else {
        return Ok(Vec::new());
    };
    Ok(steps
        .iter()
        .map(|a| {
            let t = (a.step - first) as f64 * rec.ts_s;
            (t, a.tau_h_nm - a.tau_a_nm, a.authority_share)
        })
        .collect())
}

/// Builds the comparison figure for the done trials under DIR (pure apart from reading logs).
pub fn figure(dir: &Path, records: &[TrialRecord]) -> anyhow::Result<Figure> {
    let mut scenarios: Vec<String> = Vec::new();
    let mut conditions: Vec<String> = Vec::new();
    for r in records.iter().filter(|r| r.outcome == "done") {
        if !scenarios.contains(&r.scenario) {
            scenarios.push(r.scenario.clone());
        }
        if !conditions.contains(&r.condition) {
            conditions.push(r.condition.clone());
        }
    }
    let mut panels = Vec::new();
    let cols = conditions.len().max(1);
    for s in &scenarios {
        let mut d_row = Vec::new();
        let mut share_row = Vec::new();
        for c in &conditions {
            let mut d_series = Vec::new();
            let mut share_series = Vec::new();
            for (i, r) in records
                .iter()
                .filter(|r| r.outcome == "done" && &r.scenario == s && &r.condition == c)
                .enumerate()
            {
                let pts = trial_series(&dir.join(&r.folder), r)?;
                let color = PALETTE[i % PALETTE.len()];
                let label = format!("{} #{}", r.participant, r.trial_id);
                d_series.push(Series {
                    label: label.clone(),
                    color,
                    dashed: false,
                    points: pts.iter().map(|p| (p.0, p.1)).collect(),
                });
                share_series.push(Series {
                    label,
                    color,
                    dashed: false,
                    points: pts.iter().map(|p| (p.0, p.2)).collect(),
                });
            }
            d_row.push(Panel::new(
                &format!("{s}, {c}: d = tau_H - tau_A"),
                "d [N·m]",
                d_series,
            ));
            let mut sp = Panel::new(
                &format!("{s}, {c}: authority share"),
                "K_A/(K_H+K_A)",
                share_series,
            );
            sp.y_range = Some((0.0, 1.0));
            share_row.push(sp);
        }
        panels.extend(d_row);
        panels.extend(share_row);
    }
    let mut fig = Figure::grid(
        "Conditions compared per scenario (one line per trial), like the paper's Fig 6",
        cols,
        panels,
    );
    for row in 0..fig.rows() {
        let idx: Vec<usize> = (row * cols..(row + 1) * cols).collect();
        fig.share_y(&idx);
    }
    Ok(fig)
}

/// Writes DIR/results.{csv,json} (from the trial records) and DIR/report/conditions.{png,svg};
/// returns the plot files.
pub fn write(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let records = load_records(dir)?;
    write_table(dir, &records)?;
    let fig = figure(dir, &records)?;
    let out = dir.join("report");
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let files = write_png_and_svg(&fig, &out, "conditions")?;
    Ok(files.to_vec())
}

/// `hsc-trial report DIR`: prints the table and the summary, writes the plots.
pub fn run(dir: &Path, quiet: bool) -> anyhow::Result<()> {
    let files = write(dir)?;
    let records = load_records(dir)?;
    if !quiet {
        print!("{}", format_table(&records));
        print!("{}", summary_text(&records));
        for f in files {
            println!("plot: {}", f.display());
        }
    }
    Ok(())
}
