//! `hsc-view`: thin main (see the library for the parts).

use std::process::ExitCode;

use clap::Parser;
use hsc_view_tool::args::Cli;

fn main() -> ExitCode {
    hsc_cli::main_with(run)
}

fn run() -> anyhow::Result<ExitCode> {
    let cli = Cli::parse();
    cli.verbosity.init_tracing();
    hsc_view_tool::server::run(&cli)
}
