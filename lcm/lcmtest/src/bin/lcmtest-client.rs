//! `lcmtest-client`: our side of the official LCM test suite's client (lcm-proj/lcm
//! `test/python/client.py`, `test/c/client.c`, `test/cpp/client.cpp`), against any server of
//! that suite on the bus: the echo test, then `primitives_t`, `primitives_list_t`, `node_t`,
//! `multidim_array_t` and `cross_package_t`, every reply field checked. One line per test;
//! exit 1 at the first missing or wrong reply.

use std::process::ExitCode;
use std::time::{Duration, SystemTime, UNIX_EPOCH};

use anyhow::Result;
use clap::Parser;
use lcm_lcmtest::{cli, client, suite};

const _: () = assert!(
    suite::REPLY_TIMEOUT.as_millis() == 500,
    "--timeout-ms default"
);

#[derive(Debug, Parser)]
#[command(
    name = "lcmtest-client",
    version,
    about = "Client side of the official LCM test suite's exchange",
    after_help = cli::EXIT_CODES_HELP
)]
struct Cli {
    /// --lcm-url, --fingerprints.
    #[command(flatten)]
    common: cli::CommonArgs,
    /// How long to wait for each reply, in ms (the official clients wait 500).
    #[arg(long, default_value_t = 500, value_parser = clap::value_parser!(u64).range(1..=600_000))]
    timeout_ms: u64,
    /// Seed of the echo payloads (default: from the clock, as the official clients do).
    #[arg(long)]
    seed: Option<u64>,
}

fn run() -> Result<ExitCode> {
    let args = match cli::parse::<Cli>() {
        Ok(a) => a,
        Err(code) => return Ok(code),
    };
    if args.common.fingerprints {
        return Ok(cli::print_fingerprints());
    }
    let seed = args.seed.unwrap_or_else(|| {
        SystemTime::now()
            .duration_since(UNIX_EPOCH)
            .map_or(1, |d| d.as_nanos() as u64)
    });
    let lcm = cli::open_bus(args.common.lcm_url.as_deref())?;
    let opts = client::ClientOptions {
        timeout: Duration::from_millis(args.timeout_ms),
        seed,
    };
    let mut out = std::io::stdout().lock();
    Ok(match client::run(&lcm, &opts, &mut out)? {
        client::Outcome::Passed => ExitCode::SUCCESS,
        client::Outcome::Failed(_) => ExitCode::from(cli::EXIT_FAILURE),
    })
}

fn main() -> ExitCode {
    cli::main_with("lcmtest-client", run)
}
