//! The subcommands and what they share: writing a batch's CSVs and metrics.json, and the
//! stdout summary table.

mod compare;
mod paper;
mod run;

use std::io::{self, Write};
use std::path::Path;
use std::process::ExitCode;

use anyhow::Context;
use hsc_control::{SimOptions, SimResult};

use crate::args::{Command, SimArgs, SimCli};
use crate::batch::{Job, progress_bar, simulate_all};
use crate::csv_out::write_csv_file;
use crate::report::{RunReport, write_metrics_json};
use hsc_cli::Exit;

/// Run the chosen subcommand; its outputs are written, so success is the only exit code
/// returned (errors go up as `anyhow` for `main_with` to map).
pub fn dispatch(cli: &SimCli) -> anyhow::Result<ExitCode> {
    let quiet = cli.verbosity.is_quiet();
    match &cli.command {
        Command::Paper(a) => paper::paper(a, quiet),
        Command::Run(a) => run::run(a, quiet),
        Command::Compare(a) => compare::compare(a, quiet),
    }?;
    Ok(Exit::Success.into())
}

/// `run` and `paper` alike: simulate `jobs` (one solver each, a progress bar unless `quiet`),
/// then [`write_batch`] into `out`; returns the results and the reports.
fn simulate_and_write(
    out: &Path,
    jobs: &[Job],
    sim: &SimArgs,
    quiet: bool,
) -> anyhow::Result<(Vec<SimResult>, Vec<RunReport>)> {
    let opts = SimOptions {
        substep_s: sim.substep_s,
        compare_solvers: false,
    };
    let bar = progress_bar(jobs.len(), quiet);
    let results = simulate_all(jobs, &opts, &bar)?;
    bar.finish_and_clear();
    let reports = write_batch(out, jobs, &results, opts.substep_s)?;
    Ok((results, reports))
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

/// Width of the run-name column: the longest name, at least `min`.
fn name_width(names: impl Iterator<Item = usize>, min: usize) -> usize {
    names.fold(min, usize::max)
}

/// A number for a table cell: fixed point, or scientific when tiny but not zero.
fn num(v: f64, decimals: usize) -> String {
    if v != 0.0 && v.abs() < 0.5 * 10f64.powi(-(decimals as i32)) {
        format!("{v:.2e}")
    } else {
        format!("{v:.decimals$}")
    }
}

/// One line per run: K_A, B_A, authority share, d and θ_S over its headline window.
fn print_summary(out: &mut impl Write, reports: &[RunReport]) -> io::Result<()> {
    let w = name_width(reports.iter().map(|r| r.name.chars().count()), 3);
    writeln!(
        out,
        "{:<w$} {:>6} {:>9} {:>9} {:>7} {:>9} {:>9}",
        "run", "window", "K_A mean", "B_A mean", "share", "d mean", "θ_S rms"
    )?;
    for r in reports {
        let win = headline_window(r);
        let stat = |q: &str, s: &str| r.window_stat(win, q, s).unwrap_or(f64::NAN);
        writeln!(
            out,
            "{:<w$} {:>6} {:>9} {:>9} {:>7} {:>9} {:>9}",
            r.name,
            win,
            num(stat("k_a", "mean"), 4),
            num(stat("b_a", "mean"), 4),
            num(stat("authority_share", "mean"), 3),
            num(stat("differential_torque_nm", "mean"), 4),
            num(stat("theta_s_rad", "rms"), 4),
        )?;
    }
    writeln!(
        out,
        "(share = K_A/(K_A+K_H); d [N·m], θ_S [rad]; all numbers in metrics.json)"
    )
}

#[cfg(test)]
mod tests {
    use super::num;

    #[test]
    fn table_numbers() {
        assert_eq!(num(0.12345, 4), "0.1235");
        assert_eq!(num(0.0, 4), "0.0000");
        assert_eq!(num(1.5e-7, 4), "1.50e-7");
    }
}
