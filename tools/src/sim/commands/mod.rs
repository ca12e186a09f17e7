//! The subcommands and what they share: writing a batch's CSVs and metrics.json, and the
//! stdout summary table.

mod compare;
mod paper;
mod run;

use std::path::Path;
use std::process::ExitCode;

use anyhow::Context;
use hsc_control::SimResult;

use crate::cli::Exit;
use crate::sim::args::{Command, SimCli};
use crate::sim::batch::Job;
use crate::sim::csv_out::write_csv_file;
use crate::sim::report::{RunReport, write_metrics_json};

pub fn dispatch(cli: &SimCli) -> anyhow::Result<ExitCode> {
    let quiet = cli.verbosity.is_quiet();
    match &cli.command {
        Command::Paper(a) => paper::paper(a, quiet),
        Command::Run(a) => run::run(a, quiet),
        Command::Compare(a) => compare::compare(a, quiet),
    }?;
    Ok(Exit::Success.into())
}

/// Create `out`, write `<name>.csv` per run and `metrics.json`; return the reports.
fn write_batch(
    out: &Path,
    jobs: &[Job],
    results: &[SimResult],
    substep_s: f64,
) -> anyhow::Result<Vec<RunReport>> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let mut reports = Vec::with_capacity(jobs.len());
    for (job, result) in jobs.iter().zip(results) {
        let path = out.join(format!("{}.csv", job.name));
        write_csv_file(&path, result).with_context(|| format!("writing {}", path.display()))?;
        reports.push(RunReport::new(job, result)?);
    }
    write_metrics_json(&out.join("metrics.json"), substep_s, &reports)?;
    Ok(reports)
}

/// The window a run is judged on: the first named one that the paper's claims use.
fn headline_window(report: &RunReport) -> &'static str {
    ["P2", "Q2"]
        .into_iter()
        .find(|w| report.windows.contains_key(*w))
        .unwrap_or("all")
}

/// One line per run: K_A, share, d and θ_S over its headline window.
fn print_summary(reports: &[RunReport]) {
    println!(
        "{:<28} {:>6} {:>9} {:>9} {:>9} {:>10} {:>12}",
        "run", "window", "K_A mean", "B_A mean", "share", "d mean", "θ_S rms"
    );
    for r in reports {
        let w = headline_window(r);
        let stat = |q: &str, s: &str| r.window_stat(w, q, s).unwrap_or(f64::NAN);
        println!(
            "{:<28} {:>6} {:>9.4} {:>9.4} {:>9.3} {:>10.4} {:>12.4}",
            r.name,
            w,
            stat("k_a", "mean"),
            stat("b_a", "mean"),
            stat("authority_share", "mean"),
            stat("differential_torque_nm", "mean"),
            stat("theta_s_rad", "rms"),
        );
    }
}
