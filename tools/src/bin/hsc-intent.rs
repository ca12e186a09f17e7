//! `hsc-intent`: scripted human and automation intents onto the bus (see `hsc-intent --help`
//! and tools/docs/hsc-intent.md).

use std::process::ExitCode;

fn main() -> ExitCode {
    hsc_tools::cli::main_with(hsc_tools::intent::run)
}
