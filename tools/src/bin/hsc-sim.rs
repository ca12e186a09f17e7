//! `hsc-sim`: the paper's experiments offline (see `hsc-sim --help` and tools/README.md).

use std::process::ExitCode;

fn main() -> ExitCode {
    hsc_tools::cli::main_with(hsc_tools::sim::run)
}
