//! `hsc-trial`: runs the experiment's conditions against hscd over LCM — protocol TOML,
//! counterbalanced order, safety envelope, one folder per participant and trial (log,
//! manifest, trial.json), a results table, resumable after a crash or Ctrl-C — and `report`.
//!
//! Module map:
//! - [`args`]: the clap command line.
//! - [`analysis`]: the within-participant comparison of the conditions (stats.csv, tidy.csv,
//!   rm_anova.csv, the paired plot, the text summary; pure).
//! - [`protocol`]: the protocol TOML → validated [`protocol::Protocol`].
//! - [`order`]: Latin square, balanced Latin square, seeded random, fixed; the schedule (pure).
//! - [`envelope`]: the daemon's limits and the conditions against the envelope (pure).
//! - [`spawn`]: `--start-daemon`, hscd as a child process with a generated config.
//! - [`bundles`]: each trial folder as a session bundle (`bundle.json`, the journal slice).
//! - [`bus`]: trial commands and their acknowledgements, status, fault/E-stop watch.
//! - [`drive`]: a drive scenario's world (`hsc-drive` as a child process), its participant
//!   and its driving metrics.
//! - [`recorder`]: the trial's log through hsc-log's sink, in-process.
//! - [`intents`]: the scenario's intent script on the bus (hsc-intent's `Plan`), real time.
//! - [`lockstep`]: the same, sample by sample with `hscd --clock manual --lockstep`.
//! - [`metrics`]: per-trial metrics from the log (pure accumulator).
//! - [`progress`]: `progress.json`, atomic writes, interrupted folders moved aside.
//! - [`results`]: `trial.json` records and the results table (CSV, JSON, text).
//! - [`runner`]: the protocol loop (order, resume, rest, table, report).
//! - [`bar`]: the progress bars over the protocol and the running trial, with an ETA.
//! - [`execute`]: one trial (commands, intents, recording, fault watch, metrics).
//! - [`report`]: the summary per condition and the comparison plots.
//! - [`stats`]: paired t, Wilcoxon, repeated-measures ANOVA, Friedman (pure, scipy's conventions).

pub mod analysis;
pub mod args;
pub mod bar;
pub mod bundles;
pub mod bus;
pub mod drive;
pub mod envelope;
pub mod execute;
pub mod intents;
pub mod lockstep;
pub mod metrics;
pub mod order;
pub mod progress;
pub mod protocol;
pub mod recorder;
pub mod report;
pub mod results;
pub mod runner;
pub mod spawn;
pub mod stats;

use std::process::ExitCode;

use clap::Parser;

use args::{TrialCli, TrialCommand};

/// `hsc-trial`'s `run()`.
pub fn run() -> anyhow::Result<ExitCode> {
    let cli = TrialCli::parse();
    cli.verbosity.init_tracing();
    let quiet = cli.verbosity.is_quiet();
    match cli.command {
        TrialCommand::Run(a) => runner::run(&runner::RunOptions {
            protocol: a.protocol,
            out: a.out,
            start_daemon: a.start_daemon,
            rehearse: a.rehearse,
            daemon_config: a.daemon_config,
            hscd: a.hscd,
            url: a.bus.lcm_url,
            quiet,
            no_report: a.no_report,
            retry_failed: a.retry_failed,
            view: a.view,
        }),
        TrialCommand::Report { dir } => {
            report::run(&dir, quiet)?;
            Ok(ExitCode::SUCCESS)
        }
    }
}
