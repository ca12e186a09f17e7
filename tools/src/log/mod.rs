//! `hsc-log`: sessions on disk, in the official LCM event-log format.
//!
//! Module map:
//! - [`args`]: the clap command line (`record`, `info`, `export`, `play`).
//! - [`record`]: subscribe, write on a dedicated thread, stop on signal or `--duration`.
//! - [`sink`]: the open log part: writing, rotation, fsync, manifests.
//! - [`rotation`]: when to start a new part and what parts are called (pure).
//! - [`manifest`]: `<log>.manifest.json`, counted per channel (pure) and written atomically.
//! - [`info`]: channels, types, counts, rates, gaps, truncated tail (pure summary + rendering).
//! - [`export`]: CSV per channel and type, JSON lines per channel.
//! - [`play`]: replay with scaled timing, loop, filter, remap.
//! - [`input`]: reading a session of several files, the channel filter, `--types`.
//! - [`batch`]: a session read in batches, worked on in parallel, consumed in order (export).
//! - `spill` (crate-private): the CSV rows of types with variable arrays, formatted once and
//!   padded as they are written (export).
//! - [`formats`]: Parquet, MCAP and Foxglove (views, live relay), plots.
//! - [`synth`]: the deterministic synthetic session the bench script exports (hidden command).

pub mod args;
pub mod batch;
pub mod export;
pub mod formats;
pub mod info;
pub mod input;
pub mod manifest;
pub mod play;
pub mod record;
pub mod rotation;
pub mod sink;
pub(crate) mod spill;
pub mod synth;

use std::process::ExitCode;

use clap::Parser;

/// `hsc-log`'s `run()`: parse the command line, set up logging, dispatch.
pub fn run() -> anyhow::Result<ExitCode> {
    let cli = args::LogCli::parse();
    cli.verbosity.init_tracing();
    let quiet = cli.verbosity.is_quiet();
    match &cli.command {
        args::Command::Record(a) => record::run(a, quiet),
        args::Command::Info(a) => info::run(a),
        args::Command::Export(a) => formats::export::run(a, cli.scenario.as_deref(), quiet),
        args::Command::Play(a) => play::run(a, quiet),
        args::Command::Plot(a) => formats::plot::run(a),
        args::Command::Live(a) => formats::live::run(a, cli.scenario.as_deref(), quiet),
        args::Command::Synth(a) => synth::run(a),
    }
}
