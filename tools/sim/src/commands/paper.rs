//! `hsc-sim paper`: the 12 paper runs, their CSVs and metrics.json, and Fig 3–6.

use std::time::Instant;

use anyhow::{Context, anyhow};
use hsc_control::{SimResult, paper_runs};
use tracing::info;

use super::{print_summary, simulate_and_write};
use crate::args::PaperArgs;
use crate::batch::{Job, apply_solver};
use hsc_figures::{layouts, write_png_and_svg};

pub fn paper(args: &PaperArgs, quiet: bool) -> anyhow::Result<()> {
    let started = Instant::now();
    let jobs: Vec<Job> = paper_runs()
        .into_iter()
        .map(|mut scenario| {
            apply_solver(&mut scenario, args.solver, args.sim.z_max);
            Job {
                name: scenario.name.clone(),
                scenario,
                sweep: None,
            }
        })
        .collect();
    let (results, reports) = simulate_and_write(&args.out, &jobs, &args.sim, quiet)?;
    if !args.no_figures {
        write_paper_figures(&args.out, &jobs, &results)?;
    }
    if !quiet {
        print_summary(&mut std::io::stdout().lock(), &reports)?;
    }
    info!(
        "{} runs written to {} in {:.0} ms",
        jobs.len(),
        args.out.display(),
        started.elapsed().as_secs_f64() * 1e3
    );
    Ok(())
}

fn write_paper_figures(
    out: &std::path::Path,
    jobs: &[Job],
    results: &[SimResult],
) -> anyhow::Result<()> {
    let get = |name: &str| {
        jobs.iter()
            .position(|j| j.name == name)
            .and_then(|i| results.get(i))
            .ok_or_else(|| anyhow!("paper run `{name}` missing from hsc-control's paper_runs()"))
    };
    let fig3 = layouts::fig3(&[
        ("eps = 0.1", get("fig3_eps0.1")?),
        ("eps = 0", get("fig3_eps0")?),
    ]);
    let fig4 = layouts::fig4(get("fig4")?);
    let eps_runs = [
        ("eps = 0", "fig5_eps0"),
        ("eps = 0.05", "fig5_eps0.05"),
        ("eps = 0.1", "fig5_eps0.1"),
        ("eps = 0.2", "fig5_eps0.2"),
        ("eps = 0.5", "fig5_eps0.5"),
    ];
    let fig5_runs = eps_runs
        .iter()
        .map(|(label, name)| Ok((*label, get(name)?)))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let fig5 = layouts::fig5(&fig5_runs);
    let fig6 = layouts::fig6(
        (get("fig6_khconst_fixed")?, get("fig6_khconst_adaptive")?),
        (get("fig6_khfig4_fixed")?, get("fig6_khfig4_adaptive")?),
    );
    for (stem, fig) in [
        ("fig3", fig3),
        ("fig4", fig4),
        ("fig5", fig5),
        ("fig6", fig6),
    ] {
        write_png_and_svg(&fig, out, stem).with_context(|| format!("drawing {stem}"))?;
    }
    Ok(())
}
