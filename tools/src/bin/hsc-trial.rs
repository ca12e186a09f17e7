//! `hsc-trial`: run the experiment's conditions against hscd, and report (see `hsc-trial
//! --help` and tools/docs/hsc-trial.md).

use std::process::ExitCode;

fn main() -> ExitCode {
    hsc_tools::cli::main_with(hsc_tools::trial::run)
}
