//! `hsc-sim compare`: every paper run under two solvers, side by side.
//!
//! Per run: the objective J summed over the steps of each solver's own run, their ratio
//! (second / first), the same-state ratio (the second solver's J on exactly the first run's
//! step inputs, so trajectory differences cannot blur the optimality gap), and the ranges B_A
//! and K_A span under each.

use std::io::Write;

use clap::CommandFactory;
use clap::error::ErrorKind;
use hsc_control::{SimOptions, Solver, paper_runs};

use super::{name_width, num};
use crate::args::{CompareArgs, SimCli};
use crate::batch::{Job, apply_solver, progress_bar, simulate_all};
use crate::report::{Range, RunReport};

fn range(r: Option<Range>) -> String {
    r.map_or("-".into(), |r| format!("[{:.3}, {:.3}]", r.min, r.max))
}

fn ratio(first: Option<f64>, second: Option<f64>) -> String {
    match (first, second) {
        (Some(x), Some(y)) if x > 0.0 => num(y / x, 4),
        _ => "-".into(),
    }
}

fn jobs_for(solver: Solver, args: &CompareArgs) -> Vec<Job> {
    paper_runs()
        .into_iter()
        .map(|mut scenario| {
            apply_solver(&mut scenario, solver, args.sim.z_max);
            // The same-state comparison runs the bounded solver beside clamp, which needs bounds.
            scenario.controller.z_max.get_or_insert(args.sim.z_max);
            Job {
                name: scenario.name.clone(),
                scenario,
                sweep: None,
            }
        })
        .collect()
}

fn reports(jobs: &[Job], results: &[hsc_control::SimResult]) -> anyhow::Result<Vec<RunReport>> {
    jobs.iter()
        .zip(results)
        .map(|(j, r)| RunReport::new(j, r))
        .collect()
}

pub fn compare(args: &CompareArgs, quiet: bool) -> anyhow::Result<()> {
    let [first, second] = *args.solver.as_slice() else {
        SimCli::command()
            .error(
                ErrorKind::WrongNumberOfValues,
                format!(
                    "compare needs exactly two --solver values, got {}",
                    args.solver.len()
                ),
            )
            .exit();
    };
    let (jobs_a, jobs_b) = (jobs_for(first, args), jobs_for(second, args));
    let bar = progress_bar(jobs_a.len() + jobs_b.len(), quiet);
    let opts = |compare_solvers| SimOptions {
        substep_s: args.sim.substep_s,
        compare_solvers,
    };
    // The first solver's runs also evaluate the other solver at every step (same inputs).
    let distinct = first != second;
    let results_a = simulate_all(&jobs_a, &opts(distinct), &bar)?;
    let results_b = simulate_all(&jobs_b, &opts(false), &bar)?;
    bar.finish_and_clear();
    let (a, b) = (reports(&jobs_a, &results_a)?, reports(&jobs_b, &results_b)?);

    let (na, nb) = (first.name(), second.name());
    let mut out = std::io::stdout().lock();
    let w = name_width(a.iter().map(|r| r.name.chars().count()), 3);
    writeln!(
        out,
        "{:<w$} {:>11} {:>11} {:>8} {:>10}  {:<17} {:<17} {:<17} {:<17}",
        "run",
        format!("J {na}"),
        format!("J {nb}"),
        "ratio",
        "same-state",
        format!("B_A {na}"),
        format!("B_A {nb}"),
        format!("K_A {na}"),
        format!("K_A {nb}"),
    )?;
    for (ra, rb) in a.iter().zip(&b) {
        let (ja, jb) = (ra.cost.map(|c| c.total), rb.cost.map(|c| c.total));
        let same_state = ra.cost.and_then(|c| c.alt_solver_total);
        let cost = |j: Option<f64>| j.map_or("-".into(), |v| num(v, 5));
        writeln!(
            out,
            "{:<w$} {:>11} {:>11} {:>8} {:>10}  {:<17} {:<17} {:<17} {:<17}",
            ra.name,
            cost(ja),
            cost(jb),
            ratio(ja, jb),
            ratio(ja, same_state),
            range(ra.b_a_range),
            range(rb.b_a_range),
            range(ra.k_a_range),
            range(rb.k_a_range),
        )?;
    }
    writeln!(
        out,
        "J = objective summed over the steps of each solver's own run; ratio = J {nb} / J {na}; \
same-state = {nb}'s J on {na}'s step inputs / J {na}; fixed runs take no step (-)."
    )?;
    if [first, second].contains(&Solver::Bounded) {
        writeln!(
            out,
            "bounded: 0 <= Z_A <= Z_max = [{}, {}] (--z-max)",
            args.sim.z_max.b_nms_per_rad, args.sim.z_max.k_nm_per_rad
        )?;
    }
    Ok(())
}
