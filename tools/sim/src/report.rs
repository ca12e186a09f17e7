//! Per-run summaries (section-5 metrics per window, cost, impedance ranges, solver health) and
//! the `metrics.json` file that collects them.

use std::path::Path;

use anyhow::Context;
use hsc_control::{Condition, Impedance, Scenario, SimResult, Solver, metrics};
use serde::Serialize;
use serde_json::{Map, Value};

use crate::batch::Job;

/// [min, max] of one series.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Range {
    /// Smallest value, in the series' unit.
    pub min: f64,
    /// Largest value, in the series' unit.
    pub max: f64,
}

impl Range {
    fn of(values: impl Iterator<Item = f64>) -> Option<Range> {
        values.fold(None, |acc, v| {
            Some(match acc {
                None => Range { min: v, max: v },
                Some(r) => Range {
                    min: r.min.min(v),
                    max: r.max.max(v),
                },
            })
        })
    }
}

/// The controller's objective summed over every step of an adaptive run.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct CostSummary {
    /// Controller steps taken (samples that carry a step).
    pub steps: usize,
    /// Σ J over the steps: the sum of the three terms below.
    pub total: f64,
    /// Σ of the disagreement term Σ (τ_n − h_n)².
    pub disagreement: f64,
    /// Σ of the safety-floor hinge term Σ max(0, eps − s_n (h_n + τ_n))².
    pub safety_floor: f64,
    /// Σ of the tie-break term λ Σ ‖z_n − z_{n−1}‖².
    pub tie_break: f64,
    /// Steps where the solver hit its iteration cap before settling (0 in a healthy run).
    pub nonconverged_steps: usize,
    /// The largest active set of any step (clamp: hinge steps; bounded: variables at a bound).
    pub max_active_set_size: usize,
    /// The other solver's objective on the same step inputs, summed (only when the run was
    /// simulated with `SimOptions::compare_solvers`).
    pub alt_solver_total: Option<f64>,
}

/// Everything metrics.json says about one run.
#[derive(Debug, Clone, Serialize)]
pub struct RunReport {
    /// The job's name: its CSV's file stem and its key in metrics.json.
    pub name: String,
    /// The scenario's own `name`.
    pub scenario: String,
    /// Fixed or adaptive automation impedance.
    pub condition: Condition,
    /// The solver the controller used.
    pub solver: Solver,
    /// Safety floor eps, in N·m.
    pub eps_nm: f64,
    /// Prediction horizon Np, in controller steps.
    pub np: usize,
    /// Controller period Ts, in s.
    pub ts_s: f64,
    /// Controller steps N the scenario asks for.
    pub steps: usize,
    /// Samples written (k = 0 … N, so N + 1).
    pub samples: usize,
    /// The bounded solver's upper bounds, when set.
    pub z_max: Option<Impedance>,
    /// Swept parameter → value (empty unless the run came from `--sweep`).
    pub sweep: Map<String, Value>,
    /// Absent for fixed-impedance runs (no controller step is taken).
    pub cost: Option<CostSummary>,
    /// B_A over the run, in N·m·s/rad (None only without samples).
    pub b_a_range: Option<Range>,
    /// K_A over the run, in N·m/rad (None only without samples).
    pub k_a_range: Option<Range>,
    /// "all" first, then the scenario's windows (P1/P2/P3, Q2, …) in order.
    pub windows: Map<String, Value>,
}

fn cost_summary(result: &SimResult) -> Option<CostSummary> {
    let mut c = CostSummary::default();
    for d in result.samples.iter().filter_map(|s| s.step.as_ref()) {
        c.steps += 1;
        c.total += d.cost.total;
        c.disagreement += d.cost.disagreement;
        c.safety_floor += d.cost.safety_floor;
        c.tie_break += d.cost.tie_break;
        c.nonconverged_steps += usize::from(!d.converged);
        c.max_active_set_size = c.max_active_set_size.max(d.active_set_size);
        if let Some(alt) = d.alt_solver_cost {
            *c.alt_solver_total.get_or_insert(0.0) += alt;
        }
    }
    (c.steps > 0).then_some(c)
}

impl RunReport {
    /// Summarise one finished run: the job's settings, the cost sums, the A-side impedance
    /// ranges and the section-5 metrics of every window. Fails only if a window's metrics do
    /// not serialise to JSON.
    pub fn new(job: &Job, result: &SimResult) -> anyhow::Result<RunReport> {
        let sc: &Scenario = &job.scenario;
        let m = metrics(result, &sc.windows);
        let mut windows = Map::new();
        for w in &m.windows {
            windows.insert(w.name.clone(), serde_json::to_value(w)?);
        }
        let mut sweep = Map::new();
        for (name, value, _) in job.sweep.iter().flat_map(|p| &p.assignments) {
            sweep.insert(name.clone(), Value::from(*value));
        }
        Ok(RunReport {
            name: job.name.clone(),
            scenario: sc.name.clone(),
            condition: sc.condition,
            solver: sc.controller.solver,
            eps_nm: sc.controller.eps_nm,
            np: sc.controller.np,
            ts_s: sc.controller.ts_s,
            steps: sc.steps,
            samples: result.samples.len(),
            z_max: sc.controller.z_max,
            sweep,
            cost: cost_summary(result),
            b_a_range: Range::of(result.samples.iter().map(|s| s.b_a)),
            k_a_range: Range::of(result.samples.iter().map(|s| s.k_a)),
            windows,
        })
    }

    /// A window's metric as a number, e.g. `window_stat("P2", "k_a", "mean")`.
    pub fn window_stat(&self, window: &str, quantity: &str, stat: &str) -> Option<f64> {
        self.windows.get(window)?.get(quantity)?.get(stat)?.as_f64()
    }
}

#[derive(Debug, Serialize)]
struct MetricsFile {
    generator: String,
    substep_s: f64,
    runs: Map<String, Value>,
}

/// Write `metrics.json`: `{generator, substep_s, runs: {<name>: RunReport, …}}`, runs in order.
pub fn write_metrics_json(
    path: &Path,
    substep_s: f64,
    reports: &[RunReport],
) -> anyhow::Result<()> {
    let mut runs = Map::new();
    for r in reports {
        runs.insert(r.name.clone(), serde_json::to_value(r)?);
    }
    let file = MetricsFile {
        generator: format!("hsc-sim {}", env!("CARGO_PKG_VERSION")),
        substep_s,
        runs,
    };
    let text = serde_json::to_string_pretty(&file)?;
    std::fs::write(path, text + "\n").with_context(|| format!("writing {}", path.display()))
}
