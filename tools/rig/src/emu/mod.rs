//! `hsc-bridge-emu`: the rig's microcontroller emulated on a pseudo-terminal.
//!
//! - [`device`]: the device-side protocol rules and watchdog over the simulated plant (pure).
//! - [`faults`]: `--fault KIND@START[+DURATION]` link fault schedule (pure).
//! - [`pty`]: the pseudo-terminal (raw mode, non-blocking master, stable symlink).
//! - [`run`]: the CLI and the device loop.

pub mod device;
pub mod faults;
pub mod pty;
pub mod run;
