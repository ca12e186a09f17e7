//! `hsc-sim compare`: every paper run under two solvers, side by side: the run's summed
//! objective under each, their ratio (second / first), and the ranges B_A and K_A span.

use std::io::Write;

use clap::CommandFactory;
use clap::error::ErrorKind;
use hsc_control::{SimOptions, paper_runs};

use super::{name_width, num};
use crate::sim::args::{CompareArgs, SimCli};
use crate::sim::batch::{Job, apply_solver, progress_bar, simulate_all};
use crate::sim::report::{Range, RunReport};

fn range(r: Option<Range>) -> String {
    r.map_or("-".into(), |r| format!("[{:.3}, {:.3}]", r.min, r.max))
}

pub fn compare(args: &CompareArgs, quiet: bool) -> anyhow::Result<()> {
    let [first, second] = args.solver.as_slice() else {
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
    let mut jobs = Vec::new();
    for solver in [first, second] {
        for mut scenario in paper_runs() {
            apply_solver(&mut scenario, solver.solver(), args.sim.z_max);
            jobs.push(Job {
                name: scenario.name.clone(),
                scenario,
                sweep: None,
            });
        }
    }
    let opts = SimOptions {
        substep_s: args.sim.substep_s,
        compare_solvers: false,
    };
    let bar = progress_bar(jobs.len(), quiet);
    let results = simulate_all(&jobs, &opts, &bar)?;
    let reports = jobs
        .iter()
        .zip(&results)
        .map(|(j, r)| RunReport::new(j, r))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let (a, b) = reports.split_at(reports.len() / 2);
    let (na, nb) = (first.name(), second.name());
    let mut out = std::io::stdout().lock();
    let w = name_width(a.iter().map(|r| r.name.chars().count()), 3);
    writeln!(
        out,
        "{:<w$} {:>11} {:>11} {:>8}  {:<17} {:<17} {:<17} {:<17}",
        "run",
        format!("J {na}"),
        format!("J {nb}"),
        "ratio",
        format!("B_A {na}"),
        format!("B_A {nb}"),
        format!("K_A {na}"),
        format!("K_A {nb}"),
    )?;
    for (ra, rb) in a.iter().zip(b) {
        let (ja, jb) = (ra.cost.map(|c| c.total), rb.cost.map(|c| c.total));
        let cost = |j: Option<f64>| j.map_or("-".into(), |v| num(v, 5));
        let ratio = match (ja, jb) {
            (Some(x), Some(y)) if x > 0.0 => num(y / x, 4),
            _ => "-".into(),
        };
        writeln!(
            out,
            "{:<w$} {:>11} {:>11} {:>8}  {:<17} {:<17} {:<17} {:<17}",
            ra.name,
            cost(ja),
            cost(jb),
            ratio,
            range(ra.b_a_range),
            range(rb.b_a_range),
            range(ra.k_a_range),
            range(rb.k_a_range),
        )?;
    }
    if second.solver() == hsc_control::Solver::Bounded
        || first.solver() == hsc_control::Solver::Bounded
    {
        writeln!(
            out,
            "bounded solver: 0 <= Z_A <= Z_max = [{}, {}] (--z-max); J = objective summed over the 300 steps; fixed runs take no step (-)",
            args.sim.z_max.b_nms_per_rad, args.sim.z_max.k_nm_per_rad
        )?;
    }
    Ok(())
}
