//! `hsc-drive`: thin main (see the library for the parts).

use std::process::ExitCode;

use clap::Parser;
use hsc_drive_tool::args::{Cli, Command};
use hsc_drive_tool::{load, run};

fn main() -> ExitCode {
    hsc_cli::main_with(run)
}

fn run() -> anyhow::Result<ExitCode> {
    let cli = Cli::parse();
    cli.verbosity.init_tracing();
    match &cli.command {
        Command::Check { scenarios } => {
            for path in scenarios {
                let sc = load::scenario(path)?;
                println!("{sc}");
            }
            Ok(ExitCode::SUCCESS)
        }
        Command::Run(args) => run::run(args),
    }
}
