//! The CLI shape every hsc tool shares: bus URL, verbosity, tracing setup, exit codes, the
//! shutdown flag, and the thin `main` that turns `run() -> anyhow::Result<ExitCode>` into a
//! process exit status. A crate of its own (clap, tracing-subscriber, signal-hook and nothing
//! else) so a small tool links it without the other tools' dependencies.
//!
//! Exit codes, the one table of every hsc binary (`hscd`, the tools, `lcm-gen`, `lcm-bench`;
//! documented in each one's `--help`, most via [`EXIT_CODES_HELP`]):
//!
//! | code | meaning |
//! |------|---------|
//! | 0 | success |
//! | 1 | runtime failure (I/O, simulation, bus, drivers) |
//! | 2 | usage error (bad command line or flag value; clap's own code, [`UsageError`]) |
//! | 3 | invalid input file or value (scenario, config, protocol, schema): the message names file:line:col ([`InvalidInput`]) |
//! | 130 | interrupted by a second SIGINT/SIGTERM ([`shutdown_flag`]) |
//!
//! A binary may add codes of its own above 3, documented in its `--help`: `hscd --doctor` 4
//! (the bus would leave the machine unallowed).

#![warn(missing_docs)]

use std::fmt;
use std::io::IsTerminal;
use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

use clap::Args;
use tracing_subscriber::EnvFilter;

/// The default LCM URL: the official default group and port, kept on this host (ttl=0). The
/// `lcm` crate owns it (and the parser).
pub use lcm::url::DEFAULT_URL as DEFAULT_LCM_URL;

/// Appended to every tool's `--help`.
pub const EXIT_CODES_HELP: &str = "Exit codes: 0 success, 1 runtime failure, 2 usage error, \
3 invalid input (file:line:col in the message), 130 interrupted (SIGINT/SIGTERM).";

/// Process exit codes shared by all tools (the table above).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
#[repr(u8)]
pub enum Exit {
    /// 0: success.
    Success = 0,
    /// 1: runtime failure.
    Failure = 1,
    /// 2: usage error.
    Usage = 2,
    /// 3: invalid input (file:line:col in the message).
    InvalidInput = 3,
    /// 130: a second SIGINT/SIGTERM (128 + SIGINT, as a shell reports it).
    Interrupted = 130,
}

impl From<Exit> for ExitCode {
    fn from(e: Exit) -> Self {
        ExitCode::from(e as u8)
    }
}

/// Wrap an error with this to make the tool exit with [`Exit::InvalidInput`] (the user's file or
/// value is wrong, not the machine). The message is shown as is.
#[derive(Debug)]
pub struct InvalidInput(pub String);

impl fmt::Display for InvalidInput {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for InvalidInput {}

/// Wrap an error with this to make the tool exit with [`Exit::Usage`]: a flag's value that
/// clap accepted but the tool cannot use (`--duration -1`, an unknown scenario name). The
/// message, which names the flag, is shown as is.
#[derive(Debug)]
pub struct UsageError(pub String);

impl fmt::Display for UsageError {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::error::Error for UsageError {}

/// `--lcm-url` for tools that talk to the bus.
#[derive(Debug, Clone, Args)]
pub struct BusArgs {
    /// LCM URL (official syntax, e.g. udpm://239.255.76.67:7667?ttl=0 or memq://).
    #[arg(long, env = "LCM_DEFAULT_URL", default_value = DEFAULT_LCM_URL)]
    pub lcm_url: String,
}

/// `-v` / `-q`, counted: the default shows warnings and info; `-v` debug, `-vv` trace, `-q`
/// warnings only, `-qq` errors only. `RUST_LOG`, when set, wins.
#[derive(Debug, Clone, Copy, Default, Args)]
pub struct Verbosity {
    /// More log output (-v debug, -vv trace).
    #[arg(short, long, action = clap::ArgAction::Count, global = true)]
    pub verbose: u8,
    /// Less output (-q: warnings only and no progress bars, -qq: errors only).
    #[arg(short, long, action = clap::ArgAction::Count, global = true, conflicts_with = "verbose")]
    pub quiet: u8,
}

impl Verbosity {
    /// The tracing level name this verbosity selects.
    pub fn level(&self) -> &'static str {
        match (self.verbose, self.quiet) {
            (0, 0) => "info",
            (1, _) => "debug",
            (v, _) if v >= 2 => "trace",
            (_, 1) => "warn",
            _ => "error",
        }
    }

    /// Whether progress bars and other chatter should be shown at all.
    pub fn is_quiet(&self) -> bool {
        self.quiet > 0
    }

    /// Install the global tracing subscriber (stderr, no colours unless a terminal). Calling it
    /// twice is harmless (the second call is ignored).
    pub fn init_tracing(&self) {
        let filter =
            EnvFilter::try_from_default_env().unwrap_or_else(|_| EnvFilter::new(self.level()));
        let _ = tracing_subscriber::fmt()
            .with_env_filter(filter)
            .with_writer(std::io::stderr)
            .with_ansi(std::io::stderr().is_terminal())
            .with_target(false)
            .try_init();
    }
}

/// A flag that the first SIGINT or SIGTERM sets, so the tool stops cleanly at its next check
/// (closing logs, disarming the rig); a second one ends the process at once with exit code
/// 130, for a tool that is stuck.
pub fn shutdown_flag() -> std::io::Result<Arc<AtomicBool>> {
    let flag = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(
            sig,
            Exit::Interrupted as i32,
            Arc::clone(&flag),
        )?;
        signal_hook::flag::register(sig, Arc::clone(&flag))?;
    }
    Ok(flag)
}

/// The exit code for an error that reached `main`.
pub fn exit_for(err: &anyhow::Error) -> Exit {
    if err.chain().any(|e| e.is::<InvalidInput>()) {
        Exit::InvalidInput
    } else if err.chain().any(|e| e.is::<UsageError>()) {
        Exit::Usage
    } else {
        Exit::Failure
    }
}

/// Whether the error is a closed stdout (`tool | head`): the reader left, nothing went wrong.
fn is_broken_pipe(err: &anyhow::Error) -> bool {
    err.chain().any(|e| {
        e.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// The body of every tool's `main`: run, print the error chain on failure, map to an exit code.
/// A broken pipe on output ends the tool quietly with success.
pub fn main_with(run: impl FnOnce() -> anyhow::Result<ExitCode>) -> ExitCode {
    match run() {
        Ok(code) => code,
        Err(err) if is_broken_pipe(&err) => Exit::Success.into(),
        Err(err) => {
            eprintln!("error: {err:#}");
            exit_for(&err).into()
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use anyhow::Context;

    #[test]
    fn verbosity_levels() {
        let v = |verbose, quiet| Verbosity { verbose, quiet }.level();
        assert_eq!(v(0, 0), "info");
        assert_eq!(v(1, 0), "debug");
        assert_eq!(v(3, 0), "trace");
        assert_eq!(v(0, 1), "warn");
        assert_eq!(v(0, 2), "error");
    }

    #[derive(Debug, clap::Parser)]
    struct Probe {
        #[command(flatten)]
        bus: BusArgs,
        #[command(flatten)]
        verbosity: Verbosity,
    }

    #[test]
    fn bus_url_flag_env_and_default() {
        use clap::Parser;
        let expected =
            std::env::var("LCM_DEFAULT_URL").unwrap_or_else(|_| DEFAULT_LCM_URL.to_string());
        assert_eq!(Probe::parse_from(["t"]).bus.lcm_url, expected);
        let p = Probe::parse_from(["t", "--lcm-url", "memq://", "-vv"]);
        assert_eq!(p.bus.lcm_url, "memq://");
        assert_eq!(p.verbosity.level(), "trace");
        assert!(
            Probe::try_parse_from(["t", "-v", "-q"]).is_err(),
            "-v and -q conflict"
        );
    }

    #[test]
    fn broken_pipe_is_recognised_through_context() {
        let e = anyhow::Error::new(std::io::Error::from(std::io::ErrorKind::BrokenPipe))
            .context("printing the table");
        assert!(is_broken_pipe(&e));
        assert!(!is_broken_pipe(&anyhow::anyhow!("other")));
    }

    #[test]
    fn usage_error_gives_code_2_and_the_table_holds() {
        let e = anyhow::Error::new(UsageError("--duration -1".into())).context("flags");
        assert_eq!(exit_for(&e), Exit::Usage);
        let codes = [
            Exit::Success,
            Exit::Failure,
            Exit::Usage,
            Exit::InvalidInput,
            Exit::Interrupted,
        ]
        .map(|e| e as u8);
        assert_eq!(codes, [0, 1, 2, 3, 130]);
    }

    #[test]
    fn invalid_input_anywhere_in_the_chain_gives_code_3() {
        let e = anyhow::Error::new(InvalidInput("s.toml:1:2: bad".into())).context("loading");
        assert_eq!(exit_for(&e), Exit::InvalidInput);
        let io: anyhow::Result<()> = Err(std::io::Error::other("disk")).context("writing");
        let Err(io) = io else { return };
        assert_eq!(exit_for(&io), Exit::Failure);
    }
}
