//! hsc-calibrate: guided rig calibration (see tools/docs/hardware.md).

use std::process::ExitCode;

use clap::Parser;
use hsc_cli::{Exit, main_with};
use hsc_rig_tools::calibrate::run::{Args, run};

fn main() -> ExitCode {
    main_with(|| {
        let args = Args::parse();
        args.verbosity.init_tracing();
        run(args)?;
        Ok(Exit::Success.into())
    })
}
