//! The command line (clap derive, the shape every hsc tool shares).

use std::path::PathBuf;

use clap::{Parser, Subcommand};
use hsc_cli::{BusArgs, EXIT_CODES_HELP, Verbosity};

/// The driving world on the bus: a vehicle on a road, road feel on the wheel, the automation's
/// planner and a simulated participant, for hscd (or instead of an external simulator).
#[derive(Debug, Parser)]
#[command(name = "hsc-drive", version, after_help = EXAMPLES)]
pub struct Cli {
    /// What to do.
    #[command(subcommand)]
    pub command: Command,
    /// `-v`/`-q`: the tracing level.
    #[command(flatten)]
    pub verbosity: Verbosity,
}

const EXAMPLES: &str = "Examples:
  hsc-drive check drive/examples/scenarios/curvy-coop.toml
  hscd --config drive.toml &      # [road] source = \"bus\", [sim_human] source = \"bus\"
  hsc-drive run drive/examples/scenarios/curvy-coop.toml
  hsc-drive run SCENARIO --lockstep --exit-after-trials 1 --metrics-out m.jsonl

Exit codes: 0 success, 1 runtime failure, 2 usage error, 3 invalid input (file:line:col in the \
message), 130 interrupted twice.";

/// `hsc-drive`'s subcommands.
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Validate scenario files and print what they describe (track, speed, paths, obstacles).
    #[command(after_help = EXIT_CODES_HELP)]
    Check {
        /// Drive scenario TOML files.
        #[arg(required = true)]
        scenarios: Vec<PathBuf>,
    },
    /// Run the world against hscd's wheel states until interrupted (or `--exit-after-trials`).
    /// Prints `ready` on stdout once subscribed (in real time: once its first road torque and
    /// hands are sent, so an ARM after it finds them in force).
    #[command(after_help = EXIT_CODES_HELP)]
    Run(RunArgs),
}

/// `hsc-drive run`.
#[derive(Debug, clap::Args)]
pub struct RunArgs {
    /// The drive scenario TOML.
    pub scenario: PathBuf,
    /// Lockstep with `hscd --clock manual --lockstep`: bit-exact, as fast as the machine allows.
    #[arg(long)]
    pub lockstep: bool,
    /// A TOML file with a `[participant]` table: this participant instead of the scenario's
    /// nominal one.
    #[arg(long, value_name = "FILE", conflicts_with = "participant_index")]
    pub participant: Option<PathBuf>,
    /// Draw participant N from the scenario's `[participant_spread]` with `--seed`.
    #[arg(long, value_name = "N")]
    pub participant_index: Option<u64>,
    /// Cut the scenario to this many seconds (a protocol's trial length). In lockstep the
    /// world sends nothing past it, so hscd waits there for the trial driver's stop.
    #[arg(long, value_name = "S")]
    pub duration_s: Option<f64>,
    /// Seed of the participant draw and of the motor noise.
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// hscd's loop rate, Hz.
    #[arg(long, default_value_t = crate::link::DEFAULT_TICK_HZ)]
    pub tick_hz: f64,
    /// The controller period Ts, s.
    #[arg(long, default_value_t = 0.1)]
    pub ts_s: f64,
    /// The controller horizon Np (intents carry Np + 1 samples).
    #[arg(long, default_value_t = 20)]
    pub np: usize,
    /// Ticks per road-torque/hands block (10 at 1 kHz: 100 Hz).
    #[arg(long, default_value_t = crate::link::DEFAULT_BLOCK_TICKS)]
    pub block_ticks: u64,
    /// Ticks between HSC_VEHICLE_STATE messages (10 at 1 kHz: 100 Hz).
    #[arg(long, default_value_t = crate::link::DEFAULT_VEHICLE_EVERY)]
    pub vehicle_every: u64,
    /// Exit after this many trials have ended.
    #[arg(long, value_name = "N")]
    pub exit_after_trials: Option<u64>,
    /// Append each finished trial's driving metrics to FILE as a JSON line.
    #[arg(long, value_name = "FILE")]
    pub metrics_out: Option<PathBuf>,
    /// The LCM bus (`--lcm-url`, ttl).
    #[command(flatten)]
    pub bus: BusArgs,
}
