//! The rig tools: what talks to the rig's hardware side (the serial bridge) rather than the
//! bus alone. A package of its own so the bus tools do not link the hardware driver set or the
//! pseudo-terminal code, and these two do not link the bus tools' schema decoder, TUI, Parquet
//! or MCAP writers.
//!
//! Module map:
//! - [`emu`]: `hsc-bridge-emu`, the rig's microcontroller on a pseudo-terminal.
//! - [`calibrate`]: `hsc-calibrate`, guided rig calibration writing the driver's calibration file.

#![warn(missing_docs)]

pub mod calibrate;
pub mod emu;
