//! `hsc-sim run`: user scenarios from TOML, optionally swept over a grid of parameters.

use std::path::Path;

use anyhow::Context;
use hsc_control::Scenario;

use super::{print_summary, simulate_and_write};
use crate::args::RunArgs;
use crate::batch::{Job, apply_solver};
use crate::sweep::grid;
use hsc_cli::InvalidInput;
use hsc_figures::{layouts, write_png_and_svg};

/// A file-name-safe stem for a scenario: its name, or the file stem when the name defaulted to
/// the path; characters outside `[A-Za-z0-9._=+-]` become `_`.
pub fn run_stem(scenario_name: &str) -> String {
    let name = if scenario_name.ends_with(".toml") {
        Path::new(scenario_name)
            .file_stem()
            .map_or(scenario_name.to_string(), |s| {
                s.to_string_lossy().into_owned()
            })
    } else {
        scenario_name.to_string()
    };
    let stem: String = name
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || "._=+-".contains(c) {
                c
            } else {
                '_'
            }
        })
        .collect();
    if stem.is_empty() {
        "scenario".into()
    } else {
        stem
    }
}

fn load(path: &Path) -> anyhow::Result<Scenario> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    Scenario::from_toml_str(&text, &path.display().to_string())
        .map_err(|e| InvalidInput(e.to_string()).into())
}

/// Every job of one scenario file: one per sweep point.
fn jobs_for(path: &Path, args: &RunArgs) -> anyhow::Result<Vec<Job>> {
    let mut base = load(path)?;
    if let Some(s) = args.solver {
        apply_solver(&mut base, s, args.sim.z_max);
    }
    let stem = run_stem(&base.name);
    let points = grid(&args.sweep).map_err(|e| InvalidInput(format!("--sweep: {e}")))?;
    points
        .into_iter()
        .map(|point| {
            let mut scenario = base.clone();
            for (name, value, label) in &point.assignments {
                scenario.set_param(name, *value).map_err(|e| {
                    InvalidInput(format!("{}: --sweep {name}={label}: {e}", path.display()))
                })?;
            }
            let suffix = point.suffix();
            let name = if suffix.is_empty() {
                stem.clone()
            } else {
                format!("{stem}_{suffix}")
            };
            Ok(Job {
                name,
                scenario,
                sweep: (!point.assignments.is_empty()).then_some(point),
            })
        })
        .collect()
}

pub fn run(args: &RunArgs, quiet: bool) -> anyhow::Result<()> {
    let mut jobs = Vec::new();
    let mut groups = Vec::new(); // (stem, job range) per scenario file, for the sweep figures
    for path in &args.scenarios {
        let file_jobs = jobs_for(path, args)?;
        let stem = file_jobs
            .first()
            .map(|j| run_stem(&j.scenario.name))
            .unwrap_or_default();
        groups.push((stem, jobs.len()..jobs.len() + file_jobs.len()));
        jobs.extend(file_jobs);
    }
    for (i, j) in jobs.iter().enumerate() {
        if jobs[..i].iter().any(|o| o.name == j.name) {
            return Err(InvalidInput(format!(
                "two runs would both be written as `{}.csv` (give the scenarios distinct `name`s)",
                j.name
            ))
            .into());
        }
    }
    let (results, reports) = simulate_and_write(&args.out, &jobs, &args.sim, quiet)?;
    if !args.no_figures {
        for (job, result) in jobs.iter().zip(&results) {
            write_png_and_svg(
                &layouts::run_figure(&job.name, result),
                &args.out,
                &job.name,
            )
            .with_context(|| format!("drawing {}", job.name))?;
        }
        for (stem, range) in groups.into_iter().filter(|_| !args.sweep.is_empty()) {
            let labels: Vec<String> = jobs[range.clone()]
                .iter()
                .map(|j| j.sweep.as_ref().map_or(j.name.clone(), |p| p.suffix()))
                .collect();
            let runs: Vec<(&str, &hsc_control::SimResult)> = labels
                .iter()
                .map(String::as_str)
                .zip(&results[range])
                .collect();
            let title = format!("{stem}: sweep");
            write_png_and_svg(
                &layouts::sweep_figure(&title, &runs),
                &args.out,
                &format!("{stem}_sweep"),
            )
            .with_context(|| format!("drawing {stem}_sweep"))?;
        }
    }
    if !quiet {
        print_summary(&mut std::io::stdout().lock(), &reports)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::run_stem;

    #[test]
    fn stems_are_file_safe() {
        assert_eq!(run_stem("dir/my run.toml"), "my_run");
        assert_eq!(run_stem("fig4"), "fig4");
        assert_eq!(run_stem("a/b"), "a_b");
        assert_eq!(run_stem(""), "scenario");
    }
}
