//! hsc-calibrate: guided rig calibration (see tools/docs/hardware.md).

use std::process::ExitCode;

use clap::Parser;
use hsc_tools::calibrate::run::{Args, run};
use hsc_tools::cli::{Exit, main_with};

fn main() -> ExitCode {
    main_with(|| {
        let args = Args::parse();
        args.verbosity.init_tracing();
        run(args)?;
        Ok(Exit::Success.into())
    })
}
