//! The within-participant comparison of the conditions, from the trial records (pure: the
//! caller writes the files): per scenario and metric, each participant's mean over their
//! repetitions of a condition, then for every pair of conditions the paired statistics of
//! [`super::stats`], and with more than two conditions a repeated-measures summary; the long
//! (tidy) table; the per-participant plot.
//!
//! Conventions (documented in tools/docs/hsc-trial.md, "Report"): done trials only; conditions
//! and scenarios in name order, so a pair's difference is the earlier name minus the later one
//! whatever order the participants ran them in; a participant enters a pair only with both
//! conditions (and the repeated-measures summary only with all of them).

use std::collections::{BTreeMap, BTreeSet};
use std::fmt::Write as _;

use super::results::TrialRecord;
use super::stats::{
    Friedman, PairedT, RmAnova, StatsError, Wilcoxon, friedman, mean_sd, paired_t, rm_anova,
    wilcoxon,
};
use hsc_figures::model::PALETTE;
use hsc_figures::{Figure, Panel, Series};

/// A metric taken from a record: None when the trial has none (a script trial's driving
/// metrics, a TLC never defined).
#[derive(Debug, Clone, Copy)]
pub struct Metric {
    /// The results.csv column name.
    pub name: &'static str,
    /// Short label with unit, for plots.
    pub label: &'static str,
    /// Its value in one trial's record.
    pub get: fn(&TrialRecord) -> Option<f64>,
}

fn drive(r: &TrialRecord) -> Option<&hsc_drive::metrics::DriveSummary> {
    r.drive.as_ref()
}

/// One [`METRICS`] entry: the results.csv column is the field's name. `trial`: a field of the
/// trial's metrics; `drive`: of its driving summary (none for a script trial), `drive_count`
/// a count of it, `drive_optional` one that may be undefined.
macro_rules! metric {
    (@get trial $f:ident) => { |r| Some(r.metrics.$f) };
    (@get drive $f:ident) => { |r| drive(r).map(|d| d.$f) };
    (@get drive_count $f:ident) => { |r| drive(r).map(|d| d.$f as f64) };
    (@get drive_optional $f:ident) => { |r| drive(r).and_then(|d| d.$f) };
    ($kind:ident $f:ident, $label:literal) => {
        Metric { name: stringify!($f), label: $label, get: metric!(@get $kind $f) }
    };
}

/// Every metric compared, in results.csv's column order.
pub const METRICS: [Metric; 17] = [
    metric!(trial mean_abs_differential_torque_nm, "mean |τH − τA| [N·m]"),
    metric!(trial rms_differential_torque_nm, "rms τH − τA [N·m]"),
    metric!(trial mean_authority_share, "authority share"),
    metric!(trial rms_theta_s_minus_theta_h_rad, "rms θS − θH [rad]"),
    metric!(trial time_total_torque_below_eps_s, "time |τ| < ε [s]"),
    metric!(drive lane_rms_m, "lane rms [m]"),
    metric!(drive lane_max_m, "lane max [m]"),
    metric!(drive human_path_rms_m, "human path rms [m]"),
    metric!(drive human_path_max_m, "human path max [m]"),
    metric!(drive automation_path_rms_m, "automation path rms [m]"),
    metric!(drive automation_path_max_m, "automation path max [m]"),
    metric!(drive_count lane_departures, "lane departures"),
    metric!(drive time_out_of_lane_s, "time out of lane [s]"),
    metric!(drive_optional min_tlc_s, "min TLC [s]"),
    metric!(drive steering_reversals_per_min, "steering reversals [1/min]"),
    metric!(drive_count collisions, "collisions"),
    metric!(drive_optional min_obstacle_clearance_m, "min obstacle clearance [m]"),
];

/// The metrics of the text summary and the plot (all of them are in stats.csv).
pub const KEY_METRICS: [&str; 6] = [
    "mean_abs_differential_torque_nm",
    "mean_authority_share",
    "rms_theta_s_minus_theta_h_rad",
    "human_path_rms_m",
    "lane_rms_m",
    "steering_reversals_per_min",
];

/// Fewer non-zero differences than this and the two-sided Wilcoxon test cannot reach
/// p < 0.05 (its smallest p is 2^(1 − n)): its p is not reported.
pub const WILCOXON_MIN_N: usize = 6;

/// One participant's value of a metric in a scenario and condition: the mean over their
/// trials (repetitions).
#[derive(Debug, Clone, PartialEq)]
pub struct CellMean {
    /// The mean, in the metric's unit.
    pub value: f64,
    /// Trials averaged.
    pub trials: usize,
}

/// participant → the metric's values in their trials.
type Values = BTreeMap<String, Vec<f64>>;

/// The values of one metric in one scenario: condition → participant → mean.
pub type Cells = BTreeMap<String, BTreeMap<String, CellMean>>;

/// A pair of conditions compared in one scenario and metric.
#[derive(Debug, Clone, PartialEq)]
pub struct Comparison {
    /// The scenario's name.
    pub scenario: String,
    /// The metric's results.csv column.
    pub metric: &'static str,
    /// The first condition (differences are a − b).
    pub a: String,
    /// The second condition.
    pub b: String,
    /// Participants with both conditions, in name order.
    pub participants: Vec<String>,
    /// Their values under `a`, parallel to `participants`.
    pub a_values: Vec<f64>,
    /// Their values under `b`, parallel to `participants`.
    pub b_values: Vec<f64>,
    /// Participants with only one of the two.
    pub unpaired: usize,
    /// The most trials averaged into one participant's value.
    pub max_trials_per_cell: usize,
    /// The paired t-test of a − b, or why it cannot be computed.
    pub t: Result<PairedT, StatsError>,
    /// The Wilcoxon signed-rank test of a − b, or why it cannot be computed.
    pub wilcoxon: Result<Wilcoxon, StatsError>,
}

/// The repeated-measures summary of one scenario and metric with more than two conditions.
#[derive(Debug, Clone, PartialEq)]
pub struct RmSummary {
    /// The scenario's name.
    pub scenario: String,
    /// The metric's results.csv column.
    pub metric: &'static str,
    /// The conditions compared (columns), in name order.
    pub conditions: Vec<String>,
    /// Participants with every condition.
    pub n: usize,
    /// Repeated-measures ANOVA, or why it cannot be computed.
    pub anova: Result<RmAnova, StatsError>,
    /// Friedman test, or why it cannot be computed.
    pub friedman: Result<Friedman, StatsError>,
}

/// Everything `hsc-trial report` computes from the done trials.
#[derive(Debug, Clone, PartialEq)]
pub struct Analysis {
    /// Scenarios with a done trial, in name order.
    pub scenarios: Vec<String>,
    /// Conditions with a done trial, in name order.
    pub conditions: Vec<String>,
    /// Every pair of conditions per scenario and metric.
    pub comparisons: Vec<Comparison>,
    /// Per scenario and metric, when there are more than two conditions.
    pub rm: Vec<RmSummary>,
    /// (scenario, metric) → cells, for the plot.
    pub cells: BTreeMap<(String, &'static str), Cells>,
}

fn done(records: &[TrialRecord]) -> impl Iterator<Item = &TrialRecord> {
    records.iter().filter(|r| r.outcome == "done")
}

/// Per scenario and metric, every participant's mean per condition.
fn cells(records: &[TrialRecord]) -> BTreeMap<(String, &'static str), Cells> {
    // (scenario, metric) → condition → participant → the values of their trials.
    let mut sums: BTreeMap<(String, &'static str), BTreeMap<String, Values>> = BTreeMap::new();
    for r in done(records) {
        for m in &METRICS {
            if let Some(v) = (m.get)(r) {
                sums.entry((r.scenario.clone(), m.name))
                    .or_default()
                    .entry(r.condition.clone())
                    .or_default()
                    .entry(r.participant.clone())
                    .or_default()
                    .push(v);
            }
        }
    }
    sums.into_iter()
        .map(|(key, by_cond)| {
            let by_cond = by_cond
                .into_iter()
                .map(|(c, by_part)| {
                    let by_part = by_part
                        .into_iter()
                        .map(|(p, v)| {
                            let mean = v.iter().sum::<f64>() / v.len() as f64;
                            (
                                p,
                                CellMean {
                                    value: mean,
                                    trials: v.len(),
                                },
                            )
                        })
                        .collect();
                    (c, by_part)
                })
                .collect();
            (key, by_cond)
        })
        .collect()
}

fn metric_order(name: &str) -> usize {
    METRICS
        .iter()
        .position(|m| m.name == name)
        .unwrap_or(usize::MAX)
}

/// The whole analysis of `records`.
pub fn analyse(records: &[TrialRecord]) -> Analysis {
    let scenarios: Vec<String> = done(records)
        .map(|r| r.scenario.clone())
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    let conditions: Vec<String> = done(records)
        .map(|r| r.condition.clone())
        .collect::<BTreeSet<_>>()
        .into_iter()
        .collect();
    let cells = cells(records);
    let mut keys: Vec<&(String, &'static str)> = cells.keys().collect();
    // Scenario by name, then metrics in the results table's order.
    keys.sort_by_key(|(s, m)| (s.clone(), metric_order(m)));
    let mut comparisons = Vec::new();
    let mut rm = Vec::new();
    for key in keys {
        let (scenario, metric) = key;
        let by_cond = &cells[key];
        for (i, a) in conditions.iter().enumerate() {
            for b in &conditions[i + 1..] {
                comparisons.push(compare(scenario, metric, a, b, by_cond));
            }
        }
        if conditions.len() > 2 {
            rm.push(rm_summary(scenario, metric, &conditions, by_cond));
        }
    }
    Analysis {
        scenarios,
        conditions,
        comparisons,
        rm,
        cells,
    }
}

fn compare(scenario: &str, metric: &'static str, a: &str, b: &str, by_cond: &Cells) -> Comparison {
    let empty = BTreeMap::new();
    let ca = by_cond.get(a).unwrap_or(&empty);
    let cb = by_cond.get(b).unwrap_or(&empty);
    let mut participants = Vec::new();
    let (mut av, mut bv) = (Vec::new(), Vec::new());
    let mut max_trials = 0;
    for (p, x) in ca {
        if let Some(y) = cb.get(p) {
            participants.push(p.clone());
            av.push(x.value);
            bv.push(y.value);
            max_trials = max_trials.max(x.trials).max(y.trials);
        }
    }
    let unpaired = ca.len() + cb.len() - 2 * participants.len();
    let d: Vec<f64> = av.iter().zip(&bv).map(|(x, y)| x - y).collect();
    Comparison {
        scenario: scenario.to_string(),
        metric,
        a: a.to_string(),
        b: b.to_string(),
        t: paired_t(&av, &bv),
        wilcoxon: wilcoxon(&d),
        participants,
        a_values: av,
        b_values: bv,
        unpaired,
        max_trials_per_cell: max_trials,
    }
}

fn rm_summary(
    scenario: &str,
    metric: &'static str,
    conditions: &[String],
    by_cond: &Cells,
) -> RmSummary {
    let parts: BTreeSet<&String> = by_cond.values().flat_map(|m| m.keys()).collect();
    let rows: Vec<Vec<f64>> = parts
        .into_iter()
        .filter_map(|p| {
            conditions
                .iter()
                .map(|c| by_cond.get(c).and_then(|m| m.get(p)).map(|x| x.value))
                .collect::<Option<Vec<f64>>>()
        })
        .collect();
    RmSummary {
        scenario: scenario.to_string(),
        metric,
        conditions: conditions.to_vec(),
        n: rows.len(),
        anova: rm_anova(&rows),
        friedman: friedman(&rows),
    }
}

/// A number for the CSV files: shortest round trip, empty when not finite.
fn num(v: f64) -> String {
    if v == 0.0 {
        // Also −0 (an empty float sum is −0 in Rust), which would print as "-0".
        "0".to_string()
    } else if v.is_finite() {
        v.to_string()
    } else {
        String::new()
    }
}

impl Comparison {
    /// Whether the Wilcoxon p is reported (see [`WILCOXON_MIN_N`]).
    pub fn wilcoxon_p(&self) -> Option<f64> {
        match &self.wilcoxon {
            Ok(w) if w.n_nonzero >= WILCOXON_MIN_N => Some(w.p),
            _ => None,
        }
    }

    /// Why a statistic is missing, and how the values were formed; empty when nothing to say.
    pub fn note(&self) -> String {
        let mut notes = Vec::new();
        if self.max_trials_per_cell > 1 {
            notes.push(format!(
                "each participant's mean over up to {} repetitions per condition",
                self.max_trials_per_cell
            ));
        }
        if self.unpaired > 0 {
            notes.push(format!(
                "{} participant(s) without both conditions left out",
                self.unpaired
            ));
        }
        if let Err(e) = &self.t {
            notes.push(format!("t-test and CI: {e}"));
        }
        match &self.wilcoxon {
            Err(e) => notes.push(format!("Wilcoxon: {e}")),
            Ok(w) if w.n_nonzero < WILCOXON_MIN_N => notes.push(format!(
                "Wilcoxon: {} non-zero differences cannot give p < 0.05 (smallest two-sided \
                 p {}; needs {WILCOXON_MIN_N}): p not reported",
                w.n_nonzero,
                fmt_p(w.min_p)
            )),
            Ok(_) => {}
        }
        notes.join("; ")
    }
}

/// Columns of report/stats.csv.
pub const STATS_COLUMNS: [&str; 24] = [
    "scenario",
    "metric",
    "condition_a",
    "condition_b",
    "n",
    "mean_a",
    "sd_a",
    "mean_b",
    "sd_b",
    "mean_diff",
    "sd_diff",
    "ci95_low",
    "ci95_high",
    "t",
    "df",
    "p_t",
    "d_z",
    "w",
    "wilcoxon_nonzero",
    "wilcoxon_method",
    "p_w",
    "p_w_min",
    "max_trials_per_cell",
    "note",
];

fn csv_bytes<const N: usize>(
    header: [&str; N],
    rows: impl Iterator<Item = Vec<String>>,
) -> anyhow::Result<Vec<u8>> {
    let mut w = csv::Writer::from_writer(Vec::new());
    w.write_record(header)?;
    for r in rows {
        w.write_record(r)?;
    }
    w.into_inner().map_err(|e| anyhow::anyhow!("csv: {e}"))
}

/// report/stats.csv: one row per scenario × metric × pair of conditions.
pub fn stats_csv(a: &Analysis) -> anyhow::Result<Vec<u8>> {
    csv_bytes(
        STATS_COLUMNS,
        a.comparisons.iter().map(|c| {
            let (ma, sa) = mean_sd(&c.a_values);
            let (mb, sb) = mean_sd(&c.b_values);
            let d: Vec<f64> = c
                .a_values
                .iter()
                .zip(&c.b_values)
                .map(|(x, y)| x - y)
                .collect();
            let (md, sd) = mean_sd(&d);
            let t = c.t.as_ref().ok();
            let w = c.wilcoxon.as_ref().ok();
            let tf = |f: fn(&PairedT) -> f64| t.map(f).map(num).unwrap_or_default();
            vec![
                c.scenario.clone(),
                c.metric.to_string(),
                c.a.clone(),
                c.b.clone(),
                c.participants.len().to_string(),
                num(ma),
                num(sa),
                num(mb),
                num(sb),
                num(md),
                num(sd),
                tf(|t| t.ci95.0),
                tf(|t| t.ci95.1),
                tf(|t| t.t),
                tf(|t| t.df),
                tf(|t| t.p),
                tf(|t| t.d_z),
                w.map(|w| num(w.w)).unwrap_or_default(),
                w.map(|w| w.n_nonzero.to_string()).unwrap_or_default(),
                w.map(|w| w.method.name().to_string()).unwrap_or_default(),
                c.wilcoxon_p().map(num).unwrap_or_default(),
                w.map(|w| num(w.min_p)).unwrap_or_default(),
                c.max_trials_per_cell.to_string(),
                c.note(),
            ]
        }),
    )
}

/// Columns of report/rm_anova.csv.
pub const RM_COLUMNS: [&str; 14] = [
    "scenario",
    "metric",
    "conditions",
    "n",
    "f",
    "df1",
    "df2",
    "p",
    "gg_epsilon",
    "p_gg",
    "friedman_chi2",
    "friedman_df",
    "p_friedman",
    "note",
];

/// report/rm_anova.csv (more than two conditions): one row per scenario × metric.
pub fn rm_csv(a: &Analysis) -> anyhow::Result<Vec<u8>> {
    csv_bytes(
        RM_COLUMNS,
        a.rm.iter().map(|r| {
            let an = r.anova.as_ref().ok();
            let fr = r.friedman.as_ref().ok();
            let af = |f: fn(&RmAnova) -> f64| an.map(f).map(num).unwrap_or_default();
            let ff = |f: fn(&Friedman) -> f64| fr.map(f).map(num).unwrap_or_default();
            let mut notes = Vec::new();
            if let Err(e) = &r.anova {
                notes.push(format!("ANOVA: {e}"));
            }
            if let Err(e) = &r.friedman {
                notes.push(format!("Friedman: {e}"));
            }
            vec![
                r.scenario.clone(),
                r.metric.to_string(),
                r.conditions.join(";"),
                r.n.to_string(),
                af(|a| a.f),
                af(|a| a.df1),
                af(|a| a.df2),
                af(|a| a.p),
                af(|a| a.gg_epsilon),
                af(|a| a.p_gg),
                ff(|f| f.chi2),
                ff(|f| f.df),
                ff(|f| f.p),
                notes.join("; "),
            ]
        }),
    )
}

/// Columns of report/tidy.csv.
pub const TIDY_COLUMNS: [&str; 8] = [
    "participant",
    "trial",
    "condition",
    "scenario",
    "repetition",
    "position",
    "metric",
    "value",
];

/// report/tidy.csv: one row per done trial and metric it has (long format, for R or pandas),
/// in trial-id order, metrics in the results table's order.
pub fn tidy_csv(records: &[TrialRecord]) -> anyhow::Result<Vec<u8>> {
    let mut sorted: Vec<&TrialRecord> = done(records).collect();
    sorted.sort_by_key(|r| r.trial_id);
    let rows = sorted.into_iter().flat_map(|r| {
        METRICS.iter().filter_map(move |m| {
            (m.get)(r).map(|v| {
                vec![
                    r.participant.clone(),
                    r.trial_id.to_string(),
                    r.condition.clone(),
                    r.scenario.clone(),
                    r.repetition.to_string(),
                    r.position.to_string(),
                    m.name.to_string(),
                    num(v),
                ]
            })
        })
    });
    csv_bytes(TIDY_COLUMNS, rows)
}

/// A p-value for people: 3 significant digits, "< 0.001" below.
pub fn fmt_p(p: f64) -> String {
    if p < 0.001 {
        "<0.001".to_string()
    } else {
        format!("{p:.3}")
    }
}

/// A value in 4 significant digits (the metrics span 1e-3 … 1e2).
fn sig(v: f64) -> String {
    if !v.is_finite() {
        return "-".into();
    }
    let a = v.abs();
    if a != 0.0 && !(1e-3..1e5).contains(&a) {
        return format!("{v:.3e}");
    }
    let decimals = if a == 0.0 {
        3
    } else {
        (3 - a.log10().floor() as i32).clamp(0, 6) as usize
    };
    format!("{v:.decimals$}")
}

/// The short summary for the terminal: the key metrics' paired comparisons (and the
/// repeated-measures tests); everything is in report/stats.csv.
pub fn summary_text(a: &Analysis) -> String {
    let mut out = String::new();
    if a.comparisons.is_empty() {
        let _ = writeln!(
            out,
            "\npaired statistics: none (fewer than two conditions with done trials)"
        );
        return out;
    }
    let _ = writeln!(
        out,
        "\npaired comparisons per scenario (each participant's mean per condition; diff = a − b; \
         two-sided; all metrics in report/stats.csv):"
    );
    let _ = writeln!(
        out,
        "{:<10} {:<32} {:<21} {:>2} {:>21} {:>21} {:>32} {:>7} {:>7} {:>6} {:>7}",
        "scenario",
        "metric",
        "a − b",
        "n",
        "a mean ± SD",
        "b mean ± SD",
        "diff [95% CI]",
        "t",
        "p_t",
        "d_z",
        "p_w"
    );
    let mut wilcoxon_small = false;
    let mut notes = Vec::new();
    for c in a
        .comparisons
        .iter()
        .filter(|c| KEY_METRICS.contains(&c.metric))
    {
        let (ma, sa) = mean_sd(&c.a_values);
        let (mb, sb) = mean_sd(&c.b_values);
        let (diff, t, p, dz) = match &c.t {
            Ok(t) => (
                format!(
                    "{} [{}, {}]",
                    sig(t.mean_diff),
                    sig(t.ci95.0),
                    sig(t.ci95.1)
                ),
                format!("{:.2}", t.t),
                fmt_p(t.p),
                format!("{:.2}", t.d_z),
            ),
            Err(e) => {
                notes.push(format!("{} {}: t-test: {e}", c.scenario, c.metric));
                let (md, _) = mean_sd(
                    &c.a_values
                        .iter()
                        .zip(&c.b_values)
                        .map(|(x, y)| x - y)
                        .collect::<Vec<_>>(),
                );
                (sig(md), "-".into(), "-".into(), "-".into())
            }
        };
        let pw = match (&c.wilcoxon, c.wilcoxon_p()) {
            (_, Some(p)) => fmt_p(p),
            (Ok(_), None) => {
                wilcoxon_small = true;
                "n<6".into()
            }
            (Err(_), None) => "-".into(),
        };
        let _ = writeln!(
            out,
            "{:<10} {:<32} {:<21} {:>2} {:>21} {:>21} {:>32} {:>7} {:>7} {:>6} {:>7}",
            c.scenario,
            c.metric,
            format!("{} − {}", c.a, c.b),
            c.participants.len(),
            format!("{} ± {}", sig(ma), sig(sa)),
            format!("{} ± {}", sig(mb), sig(sb)),
            diff,
            t,
            p,
            dz,
            pw
        );
    }
    if a.comparisons.iter().any(|c| c.max_trials_per_cell > 1) {
        let _ = writeln!(
            out,
            "values: each participant's mean over their repetitions of a condition"
        );
    }
    if wilcoxon_small {
        let _ = writeln!(
            out,
            "p_w n<6: fewer than {WILCOXON_MIN_N} non-zero differences — the two-sided Wilcoxon \
             signed-rank test cannot reach p < 0.05 (smallest p 2^(1−n)), so no p is given"
        );
    }
    for n in notes {
        let _ = writeln!(out, "{n}");
    }
    let key_rm: Vec<&RmSummary> =
        a.rm.iter()
            .filter(|r| KEY_METRICS.contains(&r.metric))
            .collect();
    if !key_rm.is_empty() {
        let _ = writeln!(
            out,
            "\nrepeated measures over {} conditions (one-way RM ANOVA, Greenhouse–Geisser; \
             Friedman; report/rm_anova.csv):",
            a.conditions.len()
        );
        for r in key_rm {
            let anova = match &r.anova {
                Ok(x) => format!(
                    "F({}, {}) = {:.2}, p {}, ε {:.3}, p_GG {}",
                    x.df1,
                    x.df2,
                    x.f,
                    fmt_p(x.p),
                    x.gg_epsilon,
                    fmt_p(x.p_gg)
                ),
                Err(e) => format!("ANOVA: {e}"),
            };
            let fr = match &r.friedman {
                Ok(f) => format!("χ²({}) = {:.2}, p {}", f.df, f.chi2, fmt_p(f.p)),
                Err(e) => format!("Friedman: {e}"),
            };
            let _ = writeln!(
                out,
                "{:<10} {:<32} n {:>2}  {anova}; {fr}",
                r.scenario, r.metric, r.n
            );
        }
    }
    out
}

/// report/paired: per scenario a row of the key metrics it has, x the conditions, one line per
/// participant through their means, the mean over participants dashed. None without at least
/// two conditions.
pub fn paired_figure(a: &Analysis) -> Option<Figure> {
    if a.conditions.len() < 2 {
        return None;
    }
    const COLS: usize = 3;
    let mut panels = Vec::new();
    for s in &a.scenarios {
        let mut row = Vec::new();
        for key in KEY_METRICS {
            let Some(cells) = a.cells.get(&(s.clone(), key)) else {
                continue;
            };
            let Some(metric) = METRICS.iter().find(|m| m.name == key) else {
                continue;
            };
            row.push(paired_panel(a, s, metric, cells));
        }
        if row.is_empty() {
            continue;
        }
        // Each scenario starts a new row of the grid.
        while row.len() % COLS != 0 {
            let mut blank = Panel::new("", "", Vec::new());
            blank.x_categories = a.conditions.clone();
            row.push(blank);
        }
        panels.extend(row);
    }
    if panels.is_empty() {
        return None;
    }
    Some(Figure::grid(
        "Within-participant differences: one line per participant (mean over repetitions), \
         dashed: mean",
        COLS,
        panels,
    ))
}

fn paired_panel(a: &Analysis, scenario: &str, metric: &Metric, cells: &Cells) -> Panel {
    let participants: BTreeSet<&String> = cells.values().flat_map(|m| m.keys()).collect();
    let label_each = participants.len() <= PALETTE.len();
    let mut series = Vec::new();
    for (i, p) in participants.iter().enumerate() {
        // A participant's line breaks where they lack a condition: consecutive points only.
        let pts: Vec<(f64, f64)> = a
            .conditions
            .iter()
            .enumerate()
            .filter_map(|(x, c)| {
                cells
                    .get(c)
                    .and_then(|m| m.get(*p))
                    .map(|v| (x as f64, v.value))
            })
            .collect();
        series.push(Series {
            label: if label_each {
                (*p).clone()
            } else {
                String::new()
            },
            color: PALETTE[i % PALETTE.len()],
            dashed: false,
            points: pts,
        });
    }
    let means: Vec<(f64, f64)> = a
        .conditions
        .iter()
        .enumerate()
        .filter_map(|(x, c)| {
            let v: Vec<f64> = cells.get(c)?.values().map(|v| v.value).collect();
            (!v.is_empty()).then(|| (x as f64, v.iter().sum::<f64>() / v.len() as f64))
        })
        .collect();
    series.push(Series {
        label: "mean".into(),
        color: (20, 20, 20),
        dashed: true,
        points: means,
    });
    let stat = if a.conditions.len() == 2 {
        a.comparisons
            .iter()
            .find(|c| c.scenario == scenario && c.metric == metric.name)
            .map(|c| match &c.t {
                Ok(t) => format!(" (p_t {}, d_z {:.2})", fmt_p(t.p), t.d_z),
                Err(_) => " (no t-test)".into(),
            })
    } else {
        a.rm.iter()
            .find(|r| r.scenario == scenario && r.metric == metric.name)
            .map(|r| match &r.anova {
                Ok(x) => format!(" (RM ANOVA p_GG {})", fmt_p(x.p_gg)),
                Err(_) => " (no RM ANOVA)".into(),
            })
    };
    let mut panel = Panel::new(
        &format!("{scenario}: {}{}", metric.label, stat.unwrap_or_default()),
        metric.label,
        series,
    );
    panel.x_label = "condition".into();
    panel.x_categories = a.conditions.clone();
    panel
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::trial::metrics::TrialMetrics;

    fn rec(id: u32, p: &str, c: &str, s: &str, rep: u32, d: f64) -> TrialRecord {
        TrialRecord {
            format: String::new(),
            trial_id: id,
            participant: p.into(),
            condition: c.into(),
            condition_kind: c.into(),
            scenario: s.into(),
            repetition: rep,
            position: id,
            outcome: "done".into(),
            reason: String::new(),
            start_utime: 0,
            end_utime: 0,
            planned_s: 1.0,
            folder: String::new(),
            log: String::new(),
            ts_s: 0.1,
            events: 0,
            dropped: 0,
            daemon_config_hash: String::new(),
            rehearsal: true,
            metrics: TrialMetrics {
                mean_abs_differential_torque_nm: d,
                ..TrialMetrics::default()
            },
            drive: None,
        }
    }

    #[test]
    fn pairs_by_participant_and_averages_repetitions() {
        let mut rs = vec![
            rec(0, "P1", "fixed", "s", 0, 2.0),
            rec(1, "P1", "adaptive", "s", 0, 1.0),
            rec(2, "P1", "adaptive", "s", 1, 3.0), // P1 adaptive: mean 2
            rec(3, "P2", "adaptive", "s", 0, 1.0),
            rec(4, "P2", "fixed", "s", 0, 4.0),
            rec(5, "P3", "fixed", "s", 0, 9.0), // no adaptive: unpaired
        ];
        let mut failed = rec(6, "P2", "adaptive", "s", 1, 100.0);
        failed.outcome = "failed".into();
        rs.push(failed);
        let a = analyse(&rs);
        assert_eq!(a.conditions, ["adaptive", "fixed"]);
        let c = a
            .comparisons
            .iter()
            .find(|c| c.metric == "mean_abs_differential_torque_nm")
            .unwrap();
        assert_eq!((c.a.as_str(), c.b.as_str()), ("adaptive", "fixed"));
        assert_eq!(c.participants, ["P1", "P2"]);
        assert_eq!(c.a_values, [2.0, 1.0]);
        assert_eq!(c.b_values, [2.0, 4.0]);
        assert_eq!((c.unpaired, c.max_trials_per_cell), (1, 2));
        let t = c.t.as_ref().unwrap();
        assert_eq!(t.mean_diff, -1.5);
        let note = c.note();
        assert!(note.contains("up to 2 repetitions"), "{note}");
        assert!(note.contains("1 participant(s) without both"), "{note}");
        assert!(note.contains("p not reported"), "{note}");
        assert_eq!(c.wilcoxon_p(), None);
        // Drive metrics: none in script trials, so no comparison.
        assert!(!a.comparisons.iter().any(|c| c.metric == "lane_rms_m"));
        assert!(a.rm.is_empty());
        let text = summary_text(&a);
        assert!(text.contains("n<6"), "{text}");
        assert!(text.contains("mean over their repetitions"), "{text}");
    }

    #[test]
    fn csvs_have_their_columns() {
        let rs: Vec<TrialRecord> = (0..6)
            .flat_map(|i| {
                let p = format!("P{i}");
                [
                    rec(2 * i, &p, "a", "s", 0, f64::from(i)),
                    rec(2 * i + 1, &p, "b", "s", 0, f64::from(i * i) + 0.5),
                ]
            })
            .collect();
        let a = analyse(&rs);
        let stats = String::from_utf8(stats_csv(&a).unwrap()).unwrap();
        let mut lines = stats.lines();
        assert_eq!(lines.next().unwrap(), STATS_COLUMNS.join(","));
        // Five controller metrics, one pair.
        assert_eq!(lines.count(), 5);
        let c = &a.comparisons[0];
        assert_eq!(c.participants.len(), 6);
        // Six non-zero differences: the Wilcoxon p is reported.
        assert!(c.wilcoxon_p().is_some());
        let tidy = String::from_utf8(tidy_csv(&rs).unwrap()).unwrap();
        let mut lines = tidy.lines();
        assert_eq!(lines.next().unwrap(), TIDY_COLUMNS.join(","));
        assert_eq!(
            lines.next().unwrap(),
            "P0,0,a,s,0,0,mean_abs_differential_torque_nm,0"
        );
        assert_eq!(lines.count(), 12 * 5 - 1);
        let fig = paired_figure(&a).unwrap();
        // One scenario, three key metrics present (the controller ones).
        assert_eq!(fig.panels.len(), 3);
        assert_eq!(fig.panels[0].x_categories, ["a", "b"]);
        // A categorical axis: room beside the first and last condition.
        assert_eq!(fig.panels[0].x_extent(), (-0.3, 1.3));
        // Six participants and the mean.
        assert_eq!(fig.panels[0].series.len(), 7);
    }

    #[test]
    fn three_conditions_get_the_repeated_measures_summary() {
        let rs: Vec<TrialRecord> = (0..4)
            .flat_map(|i| {
                let p = format!("P{i}");
                let x = f64::from(i);
                [
                    rec(3 * i, &p, "a", "s", 0, x),
                    rec(3 * i + 1, &p, "b", "s", 0, x + 1.0 + 0.1 * x * x),
                    rec(3 * i + 2, &p, "c", "s", 0, 2.0 * x + 3.0),
                ]
            })
            .collect();
        let a = analyse(&rs);
        assert_eq!(a.comparisons.len(), 5 * 3);
        assert_eq!(a.rm.len(), 5);
        let r = &a.rm[0];
        assert_eq!((r.n, r.conditions.len()), (4, 3));
        assert!(r.anova.is_ok() && r.friedman.is_ok());
        let csv = String::from_utf8(rm_csv(&a).unwrap()).unwrap();
        assert!(
            csv.lines()
                .nth(1)
                .unwrap()
                .starts_with("s,mean_abs_differential_torque_nm,a;b;c,4,")
        );
        assert!(summary_text(&a).contains("repeated measures over 3 conditions"));
    }
}
