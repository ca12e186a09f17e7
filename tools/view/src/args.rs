//! The command line (clap derive, the shape every hsc tool shares).

use std::net::SocketAddr;
use std::path::PathBuf;

use clap::Parser;
use hsc_cli::{BusArgs, Verbosity};

/// The default address: this machine only.
pub const DEFAULT_BIND: &str = "127.0.0.1:8460";

/// The participant's driving screen and the experimenter's live view, in a browser: reads the
/// bus (vehicle, wheel, authority, status, events) and the drive scenario; nothing on the pages
/// can arm, start or change a condition. The one thing they can do is E-stop (HSC_ESTOP).
#[derive(Debug, Parser)]
#[command(name = "hsc-view", version, after_help = EXAMPLES)]
pub struct Cli {
    /// The drive scenario TOML (the same file `hsc-drive run` is given).
    pub scenario: PathBuf,
    /// Address to serve on. Anything but a loopback address (a second screen on the lab
    /// network) makes the E-stop endpoint require a token (`--token`, or one generated and
    /// printed at start).
    #[arg(long, default_value = DEFAULT_BIND, value_name = "ADDR")]
    pub bind: SocketAddr,
    /// The E-stop token (at least 16 characters of [A-Za-z0-9_-]); given, it is required on
    /// loopback too.
    #[arg(
        long,
        env = "HSC_VIEW_TOKEN",
        value_name = "TOKEN",
        hide_env_values = true
    )]
    pub token: Option<String>,
    /// State frames per second to each page (each frame carries the newest state; a page that
    /// cannot keep up skips states, the bus side never waits).
    #[arg(long, default_value_t = 60.0, value_name = "HZ")]
    pub rate_hz: f64,
    /// Show the authority share on the driver's view (an experimental variable: off unless
    /// the protocol turns it on).
    #[arg(long)]
    pub driver_authority: bool,
    /// Most WebSocket clients at once (more are refused with 503).
    #[arg(long, default_value_t = 16, value_name = "N")]
    pub max_clients: usize,
    /// A page whose socket accepts nothing for this long is disconnected (it reconnects).
    #[arg(long, default_value_t = 5.0, value_name = "S")]
    pub stall_timeout_s: f64,
    /// `--lcm-url` (and the shared bus options).
    #[command(flatten)]
    pub bus: BusArgs,
    /// `-v`/`-q` → tracing level.
    #[command(flatten)]
    pub verbosity: Verbosity,
}

const EXAMPLES: &str = "Pages:
  http://127.0.0.1:8460/               the driver's view (full screen: F11); ?debug=1 shows fps and
                                       frame age, ?speedometer=0 hides the speed, ?fov=DEG
  http://127.0.0.1:8460/experimenter   the experimenter's view (map, charts, daemon, E-stop; Space)

Examples:
  hsc-view drive/examples/scenarios/curvy-coop.toml
  hsc-view SCENARIO --bind 0.0.0.0:8460          # a second screen: prints the E-stop token

Exit codes: 0 success, 1 runtime failure, 2 usage error, 3 invalid input (file:line:col in the \
message), 130 interrupted twice.";
