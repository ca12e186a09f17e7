//! `hsc-log`: record, inspect, export and replay sessions (see `hsc-log --help` and
//! tools/docs/hsc-log.md).

use std::process::ExitCode;

fn main() -> ExitCode {
    hsc_tools::cli::main_with(hsc_tools::log::run)
}
