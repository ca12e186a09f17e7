//! hsc-drivers' integration tests: one binary (one link, shared fixtures in [`common`]), one
//! module per subject. All in-process with time passed in: no network, no serial port, no clock.
//!
//! - [`encoder`], [`motor`], [`grip`], [`faults`], [`rig`], [`config`]: the simulated set
//!   (counts, belt and lag, the grip calibration and its noise, scheduled faults, the shared
//!   plant against hsc-control's RK4, `SimConfig` parsing and validation).
//! - [`hardware_codec`], [`hardware_link`], [`hardware_calibration`]: the serial bridge's
//!   codec against PROTOCOL.md (proptest, saved cases in `hardware_codec.proptest-regressions`
//!   beside it: [`common::persist_beside_module`]), the link state machine, the calibration
//!   file.
//!
//! One module: `cargo test -p hsc-drivers --test it hardware_link::`.

mod common;
mod config;
mod encoder;
mod faults;
mod grip;
mod hardware_calibration;
mod hardware_codec;
mod hardware_link;
mod motor;
mod rig;
