//! `hsc-spy`: lcm-spy style live monitoring of the bus.
//!
//! - [`args`]: the command line.
//! - [`stats`]: pure per-channel arrival statistics (count, windowed and overall rate, jitter,
//!   bandwidth) with injected times.
//! - [`fields`]: a decoded message as display rows; numeric field histories and sparklines.
//! - [`monitor`]: [`Monitor`], every channel's statistics plus decoding through the runtime
//!   schema registry ([`crate::schema`]); [`Snapshot`]s of it.
//! - [`status`]: the daemon's health from `HSC_STATUS` for the header.
//! - [`link`]: the serial bridge link from the status's `link_*` fields (header line, JSON).
//! - [`json`]: the `--once --json` document.
//! - [`render`]: one TUI frame (ratatui, any backend); [`tui`]: the terminal loop and keys.
//! - [`live`]: the bus shell (receive-thread handler feeding a shared monitor; the clock).
//! - [`official`], [`schemas`]: `--official`, the official lcm-spy with generated Java types.

pub mod args;
pub mod fields;
pub mod json;
pub mod link;
pub mod live;
pub mod monitor;
pub mod official;
pub mod render;
pub mod schemas;
pub mod stats;
pub mod status;
pub mod tui;

use std::io::Write;
use std::process::ExitCode;
use std::time::Duration;

use anyhow::Context;
use clap::Parser;

pub use monitor::{ChannelSnapshot, Monitor, Snapshot};

use crate::log::input::registry;

/// `hsc-spy` from the process arguments.
pub fn run() -> anyhow::Result<ExitCode> {
    let cli = args::SpyCli::parse();
    cli.verbosity.init_tracing();
    let url = cli.bus.lcm_url.as_str();
    if let Some(dir) = &cli.official_build_only {
        let tools = official::OfficialTools::locate()?;
        let jar = official::build_types_jar(&tools, cli.types.as_deref(), dir)?;
        println!("{}", jar.display());
        return Ok(ExitCode::SUCCESS);
    }
    if cli.official {
        return official::run_official_spy(cli.types.as_deref(), url);
    }
    let reg = registry(cli.types.as_deref())?;
    let window_us = (cli.window * 1e6).round() as i64;
    let live = live::LiveMonitor::start(url, Monitor::new(reg, window_us))?;
    if cli.once {
        std::thread::sleep(Duration::from_secs_f64(cli.seconds));
        let snap = live.lock().snapshot(lcm::utime_now());
        let doc = json::snapshot_json(&snap, url, cli.seconds, cli.window);
        let mut out = std::io::stdout().lock();
        serde_json::to_writer(&mut out, &doc).context("writing the snapshot")?;
        writeln!(out).context("writing the snapshot")?;
        out.flush().context("writing the snapshot")?;
        return Ok(ExitCode::SUCCESS);
    }
    tui::run(&live, url)?;
    Ok(ExitCode::SUCCESS)
}
