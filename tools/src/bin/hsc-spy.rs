//! `hsc-spy`: lcm-spy style live monitoring of the bus (see `hsc-spy --help` and
//! tools/docs/hsc-spy.md).

use std::process::ExitCode;

fn main() -> ExitCode {
    hsc_tools::cli::main_with(hsc_tools::spy::run)
}
