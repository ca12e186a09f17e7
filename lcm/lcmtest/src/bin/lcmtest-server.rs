//! `lcmtest-server`: our side of the official LCM test suite's server (lcm-proj/lcm
//! `test/c/server.c`), for any client of that suite on the bus: echoes `TEST_ECHO` on
//! `TEST_ECHO_REPLY`, answers `test_<package>_<type>` with the fill of count + 1 on
//! `test_<package>_<type>_reply` (counts reset by a `primitives_t` whose `i64` is 0), and quits
//! on `TEST_QUIT`. Prints `READY` once subscribed. With `--check-requests` it also checks every
//! request field and exits 1 at the first wrong one.

use std::process::ExitCode;

use anyhow::Result;
use clap::Parser;
use lcm_lcmtest::{cli, server};

#[derive(Debug, Parser)]
#[command(
    name = "lcmtest-server",
    version,
    about = "Server side of the official LCM test suite's exchange",
    after_help = cli::EXIT_CODES_HELP
)]
struct Cli {
    /// --lcm-url, --fingerprints.
    #[command(flatten)]
    common: cli::CommonArgs,
    /// Also check every request against the fill rule of the client's iteration and stop at
    /// the first wrong field. Off by default, as in the official server: the official Java
    /// client's requests do not follow the rules (zero `ranges`, list items' `i16 = -100k`).
    #[arg(long)]
    check_requests: bool,
}

fn run() -> Result<ExitCode> {
    let args = match cli::parse::<Cli>() {
        Ok(a) => a,
        Err(code) => return Ok(code),
    };
    if args.common.fingerprints {
        return Ok(cli::print_fingerprints());
    }
    let lcm = cli::open_bus(args.common.lcm_url.as_deref())?;
    let opts = server::ServerOptions {
        check_requests: args.check_requests,
    };
    let mut out = std::io::stdout().lock();
    Ok(match server::run(&lcm, opts, &mut out)? {
        server::Outcome::Quit => ExitCode::SUCCESS,
        server::Outcome::Failed(_) => ExitCode::from(cli::EXIT_FAILURE),
    })
}

fn main() -> ExitCode {
    cli::main_with("lcmtest-server", run)
}
