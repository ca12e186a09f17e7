//! `hsc-sim`: the paper's experiments offline (see `hsc-sim --help` and tools/README.md).

use std::process::ExitCode;

fn main() -> ExitCode {
    hsc_cli::main_with(hsc_sim::run)
}
