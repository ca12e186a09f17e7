//! hscd: the rig daemon. Thin main: flags ([`hsc_daemon::cli::Cli`]) → config (searched:
//! `--config`, `$HSCD_CONFIG`, `/etc/hsc/hscd.toml`, the built-in defaults) → options, checked
//! → the bus and the signal handling → `hsc_daemon::app::run`.
//!
//! Exit codes (hsc-cli's table, also in `--help`): 0 ok, 1 runtime failure, 2 usage, 3 invalid
//! config, 130 a second SIGINT/SIGTERM; `--doctor` 4 = the bus would leave the machine.

use std::process::ExitCode;

use anyhow::Context;
use clap::Parser as _;
use hsc_cli::{InvalidInput, UsageError};
use hsc_daemon::app;
use hsc_daemon::cli::{Cli, ConfigSource, EXIT_DOCTOR_WOULD_LEAVE};
use hsc_daemon::config::{Config, ConfigError};
use hsc_daemon::doctor::Verdict;

/// A config that cannot be read is a runtime failure (1); one that is wrong is invalid input
/// (3), its message naming file:line:col and the key.
fn config_error(e: ConfigError) -> anyhow::Error {
    match e {
        ConfigError::Io { .. } => anyhow::Error::new(e),
        other => InvalidInput(other.to_string()).into(),
    }
}

/// `--doctor`. Reads only the `[lcm]` section, unvalidated: validation applies the ttl policy,
/// and a URL hscd would refuse is exactly what the doctor must be able to report.
fn doctor(cli: &Cli, source: &ConfigSource) -> anyhow::Result<ExitCode> {
    let lcm = match source.path() {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            toml::from_str::<hsc_daemon::config::RawConfig>(&text)
                .map_err(|e| InvalidInput(format!("{}: {e}", p.display())))?
                .lcm
        }
        None => Config::default().into_raw().lcm,
    };
    let url = cli.lcm_url.as_deref().or(lcm.url.as_deref());
    let env = std::env::var("LCM_DEFAULT_URL").ok();
    let d = hsc_daemon::doctor::run(url, lcm.allow_ttl_above_zero, env.as_deref());
    println!("config: {source}");
    print!("{}", d.text);
    Ok(ExitCode::from(match d.verdict {
        Verdict::Ok => 0,
        Verdict::Unusable => 1,
        Verdict::WouldLeaveMachine => EXIT_DOCTOR_WOULD_LEAVE,
    }))
}

fn run() -> anyhow::Result<ExitCode> {
    let cli = Cli::parse();
    let source = cli.config_source();
    if cli.doctor {
        return doctor(&cli, &source);
    }
    let cfg = cli.effective_config(&source).map_err(config_error)?;
    if cli.print_config {
        print!("{}", cfg.to_toml_string());
        return Ok(ExitCode::SUCCESS);
    }
    cli.verbosity.init_tracing();
    tracing::info!(config = %source, "configuration");
    let opts = cli.options(cfg).map_err(|e| UsageError(e.to_string()))?;
    opts.validate().map_err(|e| UsageError(e.to_string()))?;
    // The loop's stop flag: the first SIGINT/SIGTERM stops hscd cleanly, a second exits 130.
    let shutdown = hsc_cli::shutdown_flag().context("installing signal handlers")?;
    let url = opts
        .config
        .lcm()
        .url
        .clone()
        .context("lcm.url is resolved by effective_config")?;
    let bus = lcm::Lcm::new(&url).with_context(|| format!("opening the bus at {url}"))?;
    let report = app::run(opts, bus, shutdown)?;
    // One machine-readable line for scripts (scripts/bench-hscd).
    println!("{}", report.summary_json());
    tracing::info!("{}; shut down cleanly", report.summary.realtime.describe());
    Ok(ExitCode::SUCCESS)
}

fn main() -> ExitCode {
    hsc_cli::main_with(run)
}
