//! The command-line shape both binaries share: `--lcm-url`, `--fingerprints`, and the exit
//! codes 0 (every test passed / clean quit), 1 (a test failed, or a bus error), 2 (usage).

use std::process::ExitCode;

use anyhow::{Context, Result};
use clap::Parser;
use lcm::Lcm;

/// The URL when neither `--lcm-url` nor `$LCM_DEFAULT_URL` names one (kept on this host).
pub const DEFAULT_URL: &str = "udpm://239.255.76.67:7667?ttl=0";

/// Exit code of a failed test (and of a bus error).
pub const EXIT_FAILURE: u8 = 1;
/// Exit code of a bad command line.
pub const EXIT_USAGE: u8 = 2;

/// Appended to both binaries' `--help`.
pub const EXIT_CODES_HELP: &str =
    "Exit codes: 0 success, 1 test failure or bus error, 2 usage error.";

/// The options both binaries take, flattened into each one's command line.
#[derive(Debug, clap::Args)]
pub struct CommonArgs {
    /// LCM URL (default: $LCM_DEFAULT_URL, else udpm://239.255.76.67:7667?ttl=0).
    #[arg(long = "lcm-url", visible_alias = "url")]
    pub lcm_url: Option<String>,
    /// Print the fingerprint of every generated test type and exit.
    // Listed after each binary's own options in `--help`, where it stood before the split.
    #[arg(long, display_order = 100)]
    pub fingerprints: bool,
}

/// Parses the command line; `Err` carries the exit code of `--help`/`--version` (0, after
/// printing) or of a usage error (2, after printing clap's message).
pub fn parse<C: Parser>() -> Result<C, ExitCode> {
    C::try_parse().map_err(|e| {
        let _ = e.print();
        if e.use_stderr() {
            ExitCode::from(EXIT_USAGE)
        } else {
            ExitCode::SUCCESS
        }
    })
}

/// Opens the bus: `url`, else `$LCM_DEFAULT_URL`, else [`DEFAULT_URL`].
pub fn open_bus(url: Option<&str>) -> Result<Lcm> {
    let url = match url {
        Some(u) => u.to_owned(),
        None => std::env::var("LCM_DEFAULT_URL")
            .ok()
            .filter(|u| !u.is_empty())
            .unwrap_or_else(|| DEFAULT_URL.to_owned()),
    };
    Lcm::new(&url).with_context(|| format!("opening LCM URL {url}"))
}

/// `main` of both binaries: runs `run`, prints an error chain as `<name>: error: ...`.
pub fn main_with(name: &str, run: fn() -> Result<ExitCode>) -> ExitCode {
    match run() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("{name}: error: {e:#}");
            ExitCode::from(EXIT_FAILURE)
        }
    }
}

/// Prints `TYPE 0x<fingerprint>` for every generated type (the `lcm-gen --fingerprints`
/// format), so they can be compared with the official lcm-gen's.
pub fn print_fingerprints() -> ExitCode {
    for line in crate::suite::fingerprint_lines() {
        println!("{line}");
    }
    ExitCode::SUCCESS
}
