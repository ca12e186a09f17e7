//! `hsc-sim`: the paper's four experiments offline, user scenarios, parameter sweeps and a
//! solver comparison, written as CSV, metrics.json and figures.
//!
//! Module map:
//! - [`args`]: the clap command line (subcommands `paper`, `run`, `compare`).
//! - [`batch`]: scenario jobs (solver applied, sweep points) and running them with progress.
//! - [`sweep`]: `--sweep name=v1,v2,…` parsing and the grid of sweep points.
//! - [`csv_out`]: the per-sample CSV (`k,t,B_A,…`).
//! - [`report`]: per-run summaries and `metrics.json`.
//! - figures (paper Fig 3–6, generic run and sweep figures, PNG/SVG rendering): the crate
//!   `hsc-figures`.
//! - [`commands`]: the three subcommands, wiring the above to files and stdout.

#![warn(missing_docs)]

pub mod args;
pub mod batch;
pub mod commands;
pub mod csv_out;
pub mod report;
pub mod sweep;

use std::process::ExitCode;

use clap::Parser;

/// `hsc-sim`'s `run()`: parse the command line, set up logging, dispatch.
pub fn run() -> anyhow::Result<ExitCode> {
    let cli = args::SimCli::parse();
    cli.verbosity.init_tracing();
    commands::dispatch(&cli)
}
