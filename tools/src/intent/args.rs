//! The `hsc-intent` command line.

use clap::Parser;

use crate::cli::{BusArgs, Verbosity};

const AFTER_HELP: &str = "\
Examples:
  hsc-intent tools/examples/intents/paper_noncoop.toml           # 100 Hz until the script ends
  hsc-intent paper-coop --loop --duration 120                    # a paper scenario by name
  hsc-intent control/scenarios/fig4.toml --start-at 8 --rate-hz 10
  hsc-intent tools/examples/intents/recorded.toml --dry-run --duration 1 | head -2
  hsc-intent paper-noncoop --lockstep                            # follow hscd's (manual) clock
  hsc-intent paper-noncoop --lockstep --wait-trial               # play the next trial's samples

SCRIPT is an hsc-intent script TOML, any scenario TOML hsc-control accepts, or a paper scenario
name (paper-coop, paper-noncoop, fig3_eps0.1, fig4, ...). Every message carries a preview of
Np + 4 samples at Ts spacing (one before the current sample, the horizon, two beyond). See
tools/docs/hsc-intent.md.

Exit codes: 0 success (also after SIGINT/SIGTERM), 1 runtime failure (bus, lockstep timeout),
2 usage error, 3 invalid script or value (file:line:col: field: message; CSV file:line: column).";

/// The whole `hsc-intent` command line (one script, its pacing, the bus).
#[derive(Debug, Parser)]
#[command(
    name = "hsc-intent",
    version,
    about = "Inject scripted human and automation intents onto the bus",
    after_help = AFTER_HELP
)]
pub struct IntentCli {
    /// Script TOML, scenario TOML, or paper scenario name.
    #[arg(value_name = "SCRIPT")]
    pub script: String,
    /// `--lcm-url` (and the shared bus options).
    #[command(flatten)]
    pub bus: BusArgs,
    /// `-v`/`-q` → tracing level.
    #[command(flatten)]
    pub verbosity: Verbosity,
    /// Messages per second on each channel (real-time mode).
    #[arg(long, value_name = "HZ", default_value_t = 100.0)]
    pub rate_hz: f64,
    /// Preview spacing Ts, s (default: the script's, else 0.1). Match the daemon's
    /// controller.ts_s.
    #[arg(long, value_name = "S")]
    pub ts: Option<f64>,
    /// Horizon Np (default: the script's, else 20). Match the daemon's controller.np.
    #[arg(long, value_name = "N")]
    pub np: Option<usize>,
    /// Stop after this many seconds (of script time from --start-at). Default: the script's
    /// length, or forever with --loop or a script without one.
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// Start again from time 0 at the end of the script (needs duration_s in the script).
    #[arg(long = "loop")]
    pub looping: bool,
    /// Begin this many seconds into the script.
    #[arg(long, value_name = "S", default_value_t = 0.0)]
    pub start_at: f64,
    /// Print the messages as JSON lines instead of publishing (no bus, no waiting).
    #[arg(long, conflicts_with = "lockstep")]
    pub dry_run: bool,
    /// Follow the daemon's clock from HSC_WHEEL_STATE instead of the wall clock: one message
    /// per channel for each new Ts sample of daemon time.
    #[arg(long)]
    pub lockstep: bool,
    /// With --lockstep: hold the script's first frame (re-sent once per Ts of daemon time)
    /// until a trial starts, play the script on that trial's samples, and stop when it ends.
    /// The way to drive `hscd --clock manual --lockstep` by hand.
    #[arg(long, requires = "lockstep")]
    pub wait_trial: bool,
    /// With --lockstep: give up (exit 1) after this long without a message from the daemon
    /// (wheel state; inside a trial, controller step), s.
    #[arg(long, value_name = "S", default_value_t = 5.0)]
    pub lockstep_timeout: f64,
    /// The messages' `source` (default "hsc-intent NAME"); the daemon checks seq per source.
    #[arg(long, value_name = "TEXT")]
    pub source: Option<String>,
}
