//! The clap command line of `hsc-trial`.

use std::path::PathBuf;

use clap::{Parser, Subcommand};

use crate::cli::{BusArgs, Verbosity};

/// hsc-cli's exit-code table, with what each code means for a study.
const AFTER_HELP: &str = "Exit codes: 0 every trial done, 1 a trial failed (fault, E-stop, \
rejected command, daemon gone) or a runtime error, 2 usage error, 3 invalid protocol or an \
envelope violation (file:line:col: key in the message), 130 interrupted by SIGINT/SIGTERM (the \
trial in progress is stopped and set aside; rerun the same command to continue).";

/// The whole `hsc-trial` command line.
#[derive(Debug, Parser)]
#[command(
    name = "hsc-trial",
    version,
    about = "Run the experiment's conditions against hscd: protocol, counterbalancing, logs, \
             metrics, resumable; and the report.",
    after_help = AFTER_HELP
)]
pub struct TrialCli {
    /// `run` or `report`.
    #[command(subcommand)]
    pub command: TrialCommand,
    /// `-v`/`-q` → tracing level (`-q` also hides the progress bar).
    #[command(flatten)]
    pub verbosity: Verbosity,
}

/// The subcommands (their `--help` text is on each variant).
#[derive(Debug, Subcommand)]
pub enum TrialCommand {
    /// Run (or continue) a protocol: one folder per participant and trial, results table.
    Run(RunArgs),
    /// Print the summary per condition and write the comparison plots for a finished DIR.
    Report {
        /// The output folder of `hsc-trial run`.
        dir: PathBuf,
    },
}

/// `hsc-trial run`'s arguments.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// The protocol TOML.
    pub protocol: PathBuf,
    /// Output folder (created; an existing one with progress.json is continued).
    #[arg(long)]
    pub out: PathBuf,
    /// Start hscd (next to this binary) on the simulated driver set with a generated config.
    #[arg(long)]
    pub start_daemon: bool,
    /// Dress rehearsal, no rest between trials. With --start-daemon: hscd on the manual clock
    /// in lockstep, full-length trials as fast as the machine allows; against a running daemon:
    /// real time, each trial cut to the protocol's `rehearse_trial_s` (see the docs).
    #[arg(long)]
    pub rehearse: bool,
    /// The config file the already running hscd was started with (for the envelope check).
    #[arg(long, value_name = "FILE", conflicts_with = "start_daemon")]
    pub daemon_config: Option<PathBuf>,
    /// The hscd binary for --start-daemon (default: next to hsc-trial).
    #[arg(long, value_name = "PATH")]
    pub hscd: Option<PathBuf>,
    /// Also rerun trials that failed (fault, E-stop) in an earlier run; their folders are
    /// moved aside first.
    #[arg(long)]
    pub retry_failed: bool,
    /// Serve the participant's screen and the experimenter's view (hsc-view, next to this
    /// binary) for the drive trials, on ADDR (default 127.0.0.1:8460; off loopback the
    /// E-stop needs the token: set HSC_VIEW_TOKEN). Restarted with each trial's scenario.
    #[arg(long, value_name = "ADDR", num_args = 0..=1, default_missing_value = "127.0.0.1:8460")]
    pub view: Option<String>,
    /// Do not write the report plots at the end.
    #[arg(long)]
    pub no_report: bool,
    /// `--lcm-url` (and the shared bus options).
    #[command(flatten)]
    pub bus: BusArgs,
}
