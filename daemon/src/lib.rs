//! hscd: the rig daemon. This crate holds its pure cores (no clock reads, no sockets, no
//! threads); the RT loop, bus bridge and the `hscd` binary build on them.
//!
//! - [`config`]: `hscd.toml` → strict raw sections → validated [`config::Config`] (the crate
//!   `hsc-daemon-config`, re-exported: tools read it without linking the loop).
//! - [`fault`]: fault kinds and sets (a leaf: the state machine and the safety stage share it).
//! - [`safety`]: the per-tick safety stage between the controller and the motor (design.md §4).
//! - [`state`]: the daemon state machine (Init, Idle, Armed, Running, Faulted, EStop).
//! - [`velocity`]: filtered wheel-rate estimate from the quantised encoder angle.
//! - [`runtime`]: the control-loop thread (clocks, tick pipeline, timing, realtime setup).
//! - [`bus`]: LCM inputs (decode, validate, forward) and outputs (publisher thread).
//! - [`app`]: wiring, lifecycle and shutdown of the `hscd` binary.
//! - [`cli`]: `hscd`'s command line (clap), for the binary, its man page and tests.
//! - [`doctor`]: `hscd --doctor`, where the bus would go (interface, route, ttl).
//! - [`replay`]: the loop re-executed offline on recorded inputs (`hsc-replay`).

#![warn(missing_docs)]

pub mod app;
pub mod bus;
pub mod cli;
/// `hscd.toml`: the crate `hsc-daemon-config`, under its old path.
pub use hsc_daemon_config as config;
pub mod doctor;
pub mod fault;
pub mod replay;
pub mod runtime;
pub mod safety;
pub mod state;
pub mod velocity;
