//! `hsc-intent`: scripted human and automation intents onto the bus, with the preview the
//! daemon's controller needs, paced by the wall clock or in lockstep with the daemon's clock.
//!
//! Module map:
//! - [`args`]: the clap command line.
//! - `raw`: the script TOML as written (strict raw structs, spans kept).
//! - [`script`]: validated [`script::Script`] from a script TOML, a scenario TOML or a paper
//!   scenario name; `file:line:col: field: message` errors.
//! - [`validate`]: raw structs → `Script`, each problem located at its key.
//! - [`table`]: CSV time tables (recorded paths, K_H/B_H over time); `file:line: column` errors.
//! - [`plan`]: the messages for one script time (pure): preview layout, hold and loop.
//! - [`pacing`]: absolute-deadline schedule (pure).
//! - [`lockstep`]: script time from the daemon's HSC_WHEEL_STATE ticks (pure).
//! - [`follow`]: `--lockstep` as a whole (pure): wheel states outside trials, the trial's
//!   controller samples inside one, `--wait-trial`.
//! - `follow_bus`: `--lockstep` on the bus (wheel states, trial events, controller steps).
//! - [`output`]: `--dry-run` JSON lines.
//! - [`send`]: the dry-run and real-time loops, the bus sender.

pub mod args;
pub mod follow;
mod follow_bus;
pub mod lockstep;
pub mod output;
pub mod pacing;
pub mod plan;
mod raw;
pub mod script;
pub mod send;
pub mod table;
pub mod validate;

use std::process::ExitCode;

use clap::Parser;

use crate::cli::InvalidInput;

/// Ts when neither the command line nor the script names it (the paper's), s.
pub const DEFAULT_TS_S: f64 = 0.1;
/// Np (preview samples) when neither the command line nor the script names it (the paper's).
pub const DEFAULT_NP: usize = 20;
/// Highest `--rate-hz` accepted.
pub const MAX_RATE_HZ: f64 = 10_000.0;

/// `hsc-intent`'s `run()`: parse, load the script, send.
pub fn run() -> anyhow::Result<ExitCode> {
    let cli = args::IntentCli::parse();
    cli.verbosity.init_tracing();
    let job = send::Job::from_cli(&cli)?;
    if cli.dry_run {
        send::dry_run(&job)?;
    } else {
        send::publish(&job, &cli.bus.lcm_url)?;
    }
    Ok(ExitCode::SUCCESS)
}

/// A bad command-line value: exit code 3, like a bad file.
fn bad_value(message: String) -> anyhow::Error {
    InvalidInput(message).into()
}
