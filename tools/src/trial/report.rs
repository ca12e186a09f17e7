//! `hsc-trial report DIR`: the summary per condition and scenario (mean ± SD over trials) and
//! plots comparing the conditions like the paper's Fig 6: per scenario, the differential torque
//! d = tau_H − tau_A and the authority share over the trial, one panel per condition, one line
//! per trial, side-by-side panels on one y range; and the within-participant statistics of
//! [`super::analysis`] (tables and the per-participant plot).

use std::collections::BTreeMap;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use hsc_lcmtypes::channels::names;
use hsc_lcmtypes::hsc::{authority_t, vehicle_state_t};
use lcm::Message;
use lcm::log::LogReader;

use super::analysis;
use super::progress::write_atomic;
use super::results::{RECORD_FILE, TrialRecord, format_table, write_table};
use hsc_figures::model::PALETTE;
use hsc_figures::{Figure, Panel, Series, write_png_and_svg};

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

/// One summary row: a condition in a scenario. Each metric is (mean, SD) over the group's done
/// trials.
#[derive(Debug, Clone, PartialEq)]
pub struct SummaryRow {
    /// The scenario's name.
    pub scenario: String,
    /// The condition's name.
    pub condition: String,
    /// Done trials in the group.
    pub trials: usize,
    /// Mean |d| per trial, N·m.
    pub mean_abs_d_nm: (f64, f64),
    /// RMS d per trial, N·m.
    pub rms_d_nm: (f64, f64),
    /// Mean authority share per trial.
    pub share: (f64, f64),
    /// RMS θ_S − θ_H per trial, rad.
    pub rms_err_rad: (f64, f64),
    /// Time below eps per trial, s.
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

/// [`summary`] as the plain-text table `hsc-trial report` prints.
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
        if ev.channel == names::AUTHORITY {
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

/// What [`write()`] wrote.
#[derive(Debug, Clone)]
pub struct Written {
    /// The plots and the statistics tables.
    pub files: Vec<PathBuf>,
    /// The statistics' text summary (for the terminal).
    pub stats_text: String,
}

/// Writes DIR/results.{csv,json} (from the trial records), DIR/report/conditions.{png,svg},
/// with drive trials DIR/report/driving.{png,svg}, and the within-participant statistics:
/// DIR/report/stats.csv, tidy.csv, rm_anova.csv (more than two conditions) and
/// paired.{png,svg} (at least two conditions).
pub fn write(dir: &Path) -> anyhow::Result<Written> {
    let records = load_records(dir)?;
    write_table(dir, &records)?;
    let fig = figure(dir, &records)?;
    let out = dir.join("report");
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let mut files = write_png_and_svg(&fig, &out, "conditions")?.to_vec();
    if let Some(fig) = driving_figure(dir, &records)? {
        files.extend(write_png_and_svg(&fig, &out, "driving")?);
    }
    let a = analysis::analyse(&records);
    let mut tables = vec![
        ("stats.csv", analysis::stats_csv(&a)?),
        ("tidy.csv", analysis::tidy_csv(&records)?),
    ];
    if a.conditions.len() > 2 {
        tables.push(("rm_anova.csv", analysis::rm_csv(&a)?));
    }
    for (name, bytes) in tables {
        let path = out.join(name);
        write_atomic(&path, &bytes)?;
        files.push(path);
    }
    if let Some(fig) = analysis::paired_figure(&a) {
        files.extend(write_png_and_svg(&fig, &out, "paired")?);
    }
    Ok(Written {
        files,
        stats_text: analysis::summary_text(&a),
    })
}

/// How a report file is announced: `plot` or `table`.
pub fn report_kind(f: &Path) -> &'static str {
    if f.extension().is_some_and(|e| e == "csv") {
        "table"
    } else {
        "plot"
    }
}

/// `hsc-trial report DIR`: prints the table, the summary and the statistics, writes the plots
/// and tables.
pub fn run(dir: &Path, quiet: bool) -> anyhow::Result<()> {
    let written = write(dir)?;
    let records = load_records(dir)?;
    if !quiet {
        print!("{}", format_table(&records));
        print!("{}", summary_text(&records));
        print!("{}", written.stats_text);
        for f in written.files {
            println!("{}: {}", report_kind(&f), f.display());
        }
    }
    Ok(())
}

/// A drive trial's vehicle in the track frame: (s, lateral from the centreline, lateral from
/// the human path), every vehicle state of the trial.
fn drive_series(
    folder: &Path,
    rec: &TrialRecord,
    scn: &hsc_drive::Scenario,
) -> anyhow::Result<Vec<(f64, f64, f64)>> {
    let path = folder.join(&rec.log);
    let mut reader =
        LogReader::open(&path).with_context(|| format!("opening {}", path.display()))?;
    let lanes = scn.track.lanes();
    let mut out = Vec::new();
    while let Some(ev) = reader.next_event()? {
        if ev.channel != names::VEHICLE_STATE {
            continue;
        }
        let Ok(v) = vehicle_state_t::decode(&ev.data) else {
            continue;
        };
        if v.trial_id != rec.trial_id as i32 {
            continue;
        }
        let human = scn.human.lateral_at(&lanes, v.s_m).offset_m;
        out.push((v.s_m, v.human_path_offset_m + human, v.human_path_offset_m));
    }
    Ok(out)
}

/// The drive scenario a trial ran, from the copy in its folder.
fn trial_scenario(folder: &Path) -> anyhow::Result<Option<hsc_drive::Scenario>> {
    let path = folder.join(super::drive::SCENARIO_FILE);
    if !path.is_file() {
        return Ok(None);
    }
    let text =
        std::fs::read_to_string(&path).with_context(|| format!("reading {}", path.display()))?;
    let shown = path.display().to_string();
    hsc_drive::Scenario::from_toml(&text, &shown, |f| std::fs::read_to_string(folder.join(f)))
        .map(Some)
        .map_err(|e| anyhow::anyhow!("{e}"))
}

/// Per drive scenario one row: the road in the track frame (s along, lateral across: lane
/// markings, both agents' paths, obstacles, each trial's vehicle coloured by condition) and
/// the lateral deviation from the human's path along s. None without drive trials.
pub fn driving_figure(dir: &Path, records: &[TrialRecord]) -> anyhow::Result<Option<Figure>> {
    let done: Vec<&TrialRecord> = records
        .iter()
        .filter(|r| r.outcome == "done" && r.drive.is_some())
        .collect();
    let mut conditions: Vec<String> = Vec::new();
    let mut scenarios: Vec<String> = Vec::new();
    for r in &done {
        if !conditions.contains(&r.condition) {
            conditions.push(r.condition.clone());
        }
        if !scenarios.contains(&r.scenario) {
            scenarios.push(r.scenario.clone());
        }
    }
    let grey = (150, 150, 150);
    let mut panels = Vec::new();
    for s in &scenarios {
        let trials: Vec<&&TrialRecord> = done.iter().filter(|r| &r.scenario == s).collect();
        let Some(first) = trials.first() else {
            continue;
        };
        let Some(scn) = trial_scenario(&dir.join(&first.folder))? else {
            continue;
        };
        let mut road = Vec::new();
        let mut deviation = Vec::new();
        let mut s_max: f64 = 0.0;
        let mut series = Vec::new();
        for r in &trials {
            let pts = drive_series(&dir.join(&r.folder), r, &scn)?;
            s_max = pts.iter().fold(s_max, |m, p| m.max(p.0));
            series.push((r, pts));
        }
        let lanes = scn.track.lanes();
        let along: Vec<f64> = (0..=200).map(|i| s_max * f64::from(i) / 200.0).collect();
        let line = |lat: &dyn Fn(f64) -> f64| along.iter().map(|&x| (x, lat(x))).collect();
        for k in 0..=lanes.count {
            let off = -lanes.half_width_m() + f64::from(k) * lanes.width_m;
            let edge = k == 0 || k == lanes.count;
            road.push(Series {
                label: if k == 0 {
                    "lane markings".into()
                } else {
                    String::new()
                },
                color: grey,
                dashed: !edge,
                points: line(&|_| off),
            });
        }
        for (name, path, color) in [
            ("human path", &scn.human, (44, 160, 44)),
            ("automation path", &scn.automation, (31, 119, 180)),
        ] {
            road.push(Series {
                label: name.into(),
                color,
                dashed: true,
                points: line(&|x| path.lateral_at(&lanes, x).offset_m),
            });
        }
        for (i, o) in scn.obstacles.iter().filter(|o| o.s_m <= s_max).enumerate() {
            let (a, b) = (o.s_m - o.length_m / 2.0, o.s_m + o.length_m / 2.0);
            let (lo, hi) = (o.lateral_m - o.width_m / 2.0, o.lateral_m + o.width_m / 2.0);
            road.push(Series {
                label: if i == 0 {
                    "obstacle".into()
                } else {
                    String::new()
                },
                color: (214, 39, 40),
                dashed: false,
                points: vec![(a, lo), (b, lo), (b, hi), (a, hi), (a, lo)],
            });
        }
        let mut labelled: Vec<&str> = Vec::new();
        for (r, pts) in &series {
            let ci = conditions
                .iter()
                .position(|c| *c == r.condition)
                .unwrap_or(0);
            let color = [
                (255, 127, 14),
                (148, 103, 189),
                (140, 86, 75),
                (23, 190, 207),
            ][ci % 4];
            // One legend entry per condition (its trials share the colour).
            let label = if labelled.contains(&r.condition.as_str()) {
                String::new()
            } else {
                labelled.push(&r.condition);
                let n = series
                    .iter()
                    .filter(|(x, _)| x.condition == r.condition)
                    .count();
                format!("{} ({n} trials)", r.condition)
            };
            road.push(Series {
                label: label.clone(),
                color,
                dashed: false,
                points: pts.iter().map(|p| (p.0, p.1)).collect(),
            });
            deviation.push(Series {
                label,
                color,
                dashed: false,
                points: pts.iter().map(|p| (p.0, p.2)).collect(),
            });
        }
        let half = lanes.half_width_m();
        let mut top = Panel::new(
            &format!("{s}: the road from above (track frame), vehicles by condition"),
            "lateral [m]",
            road,
        );
        top.x_label = "s [m]".into();
        top.y_range = Some((-1.4 * half, 2.6 * half));
        let mut dev = Panel::new(
            &format!("{s}: lateral deviation from the human's path"),
            "deviation [m]",
            deviation,
        );
        dev.x_label = "s [m]".into();
        panels.push(top);
        panels.push(dev);
    }
    if panels.is_empty() {
        return Ok(None);
    }
    Ok(Some(Figure::grid(
        "Driving trials per scenario: paths against the lanes and obstacles, deviation along s",
        2,
        panels,
    )))
}
