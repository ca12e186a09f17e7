//! Jobs (a named, fully configured scenario) and running a batch of them with a progress bar.
//!
//! Runs are independent and deterministic, so the batch is spread over the available cores;
//! results come back in job order whatever the thread timing.

use std::io::IsTerminal;
use std::sync::atomic::{AtomicUsize, Ordering};
use std::thread;
use std::time::Instant;

use anyhow::{Context, anyhow};
use hsc_control::{Impedance, Scenario, SimOptions, SimResult, Solver, simulate};
use indicatif::{ProgressBar, ProgressDrawTarget, ProgressStyle};
use tracing::debug;

use crate::sweep::SweepPoint;

/// One run to simulate: its output name, scenario and the sweep point that produced it.
#[derive(Debug, Clone)]
pub struct Job {
    /// File stem of its CSV and its key in metrics.json.
    pub name: String,
    /// The scenario as run: the sweep point and the solver choice already applied.
    pub scenario: Scenario,
    /// The `--sweep` grid point (None for a plain run), reported in metrics.json.
    pub sweep: Option<SweepPoint>,
}

/// Select `solver`; the bounded solver takes `z_max_default` unless the scenario sets z_max.
pub fn apply_solver(scenario: &mut Scenario, solver: Solver, z_max_default: Impedance) {
    scenario.controller.solver = solver;
    if solver == Solver::Bounded && scenario.controller.z_max.is_none() {
        scenario.controller.z_max = Some(z_max_default);
    }
}

/// Whether to draw progress: only on a terminal and when not quiet.
pub fn progress_bar(len: usize, quiet: bool) -> ProgressBar {
    let bar = ProgressBar::with_draw_target(Some(len as u64), ProgressDrawTarget::stderr());
    if quiet || !std::io::stderr().is_terminal() {
        bar.set_draw_target(ProgressDrawTarget::hidden());
    }
    if let Ok(style) = ProgressStyle::with_template("{bar:30} {pos}/{len} runs {elapsed} {msg}") {
        bar.set_style(style);
    }
    bar
}

/// Simulate every job (in parallel), ticking `bar` per finished run (the caller finishes it).
/// The first failure (in job order) is returned, naming its run.
pub fn simulate_all(
    jobs: &[Job],
    opts: &SimOptions,
    bar: &ProgressBar,
) -> anyhow::Result<Vec<SimResult>> {
    let workers = thread::available_parallelism()
        .map_or(1, |n| n.get())
        .min(jobs.len())
        .max(1);
    let next = AtomicUsize::new(0);
    let mut slots: Vec<Option<anyhow::Result<SimResult>>> = Vec::new();
    slots.resize_with(jobs.len(), || None);
    let finished = thread::scope(|s| {
        let handles: Vec<_> = (0..workers)
            .map(|_| {
                s.spawn(|| {
                    let mut done = Vec::new();
                    loop {
                        let i = next.fetch_add(1, Ordering::Relaxed);
                        let Some(job) = jobs.get(i) else { break };
                        let started = Instant::now();
                        let r = simulate(&job.scenario, opts)
                            .with_context(|| format!("simulating run `{}`", job.name));
                        debug!(
                            run = %job.name,
                            ms = %format!("{:.1}", started.elapsed().as_secs_f64() * 1e3),
                            "simulated"
                        );
                        bar.inc(1);
                        done.push((i, r));
                    }
                    done
                })
            })
            .collect();
        handles
            .into_iter()
            .map(|h| {
                h.join()
                    .map_err(|_| anyhow!("a simulation thread panicked"))
            })
            .collect::<anyhow::Result<Vec<_>>>()
    })?;
    for (i, r) in finished.into_iter().flatten() {
        slots[i] = Some(r);
    }
    slots
        .into_iter()
        .map(|s| s.unwrap_or_else(|| Err(anyhow!("a run was never simulated"))))
        .collect()
}
