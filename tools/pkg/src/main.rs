//! `hsc-pkg`: writes the man pages and shell completions of every hsc binary (see the library).

use std::path::PathBuf;
use std::process::ExitCode;

use clap::Parser;
use hsc_cli::{EXIT_CODES_HELP, Exit, Verbosity, main_with};

/// Writes man/man1/*.1 and completions/{bash,zsh,fish}/… for every hsc binary, from their clap
/// definitions (run at packaging time by scripts/package-deb).
#[derive(Debug, Parser)]
#[command(name = "hsc-pkg", version, after_help = EXIT_CODES_HELP)]
struct Cli {
    /// Output folder (created).
    #[arg(long, value_name = "DIR")]
    out: PathBuf,
    #[command(flatten)]
    verbosity: Verbosity,
}

fn main() -> ExitCode {
    main_with(|| {
        let cli = Cli::parse();
        cli.verbosity.init_tracing();
        let w = hsc_pkg::generate(&cli.out)?;
        if !cli.verbosity.is_quiet() {
            for p in w.man_pages.iter().chain(&w.completions) {
                println!("{}", p.display());
            }
        }
        Ok(Exit::Success.into())
    })
}
