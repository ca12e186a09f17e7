//! The daemon's runtime: the control-loop thread and what it needs.
//!
//! - [`clock`]: the `Clock` trait, `MonotonicClock` (absolute-deadline sleeps) and
//!   `ManualClock` (steps without sleeping; deterministic simulation).
//! - [`affinity`]: `--rt-cpu`, the loop thread alone on a CPU, the other threads off it.
//! - [`realtime`]: `--realtime` (SCHED_FIFO, mlockall, prefaulted stack, 1 ns timer slack) and
//!   the report of what was granted.
//! - [`io`]: the records and bounded queues between the bus and the loop.
//! - [`spsc`]: those queues — wait-free SPSC rings (`rtrb`) and latest-value slots — whose
//!   loop end never waits for another thread (no priority inversion under SCHED_FIFO).
//! - [`params`]: config → controller config, safety limits, simulated-rig config, loop
//!   parameters.
//! - [`intent`]: intent previews as functions of loop time (pure), and the loop's `Intents`.
//! - [`stats`]: lateness percentiles, overruns, compute times (allocation-free).
//! - [`core`]: `LoopCore`, the tick pipeline (design.md §3), composed of parts with their own
//!   files: `trial` (`TrialSlot`: scenario, running trial, controller state, timeline),
//!   `devices` (`Devices`: driver set, sensors, motor, world hook), `mpc` (`MpcSlot`: the
//!   controller slot, inline — see its docs), `intent` (`Intents`), `road` (`WorldInputs`),
//!   `telemetry` (`Telemetry`: outputs, journal, record seqs), `lockstep` (`Lockstep`),
//!   `estop` (`EStopLatch`: the E-stop flag acted on once);
//!   `commands` (trial commands, events) extends it.
//! - [`events`]: [`events::LoopEvent`], what the loop publishes on HSC_EVENT (its wire codes:
//!   `bus::codes::event_wire`).
//! - [`world`]: the driving world's inputs (road torque, simulated human): on arrival with a
//!   stale fade, or by tick coverage in lockstep (pure); `road`'s `WorldInputs` holds them in
//!   the loop.
//! - [`sim_hook`]: the simulated world the loop steps ([`SimWorld`]) and how a core reaches it
//!   inside its driver set ([`WorldHook`]; none on hardware).
//! - [`lockstep`]: `--lockstep`, daemon time waiting for the intent source and the driving
//!   world (manual clock).
//! - [`thread`]: the deadline loop and the loop thread.

pub mod affinity;
pub mod clock;
mod commands;
pub mod core;
mod devices;
mod estop;
pub mod events;
pub mod intent;
#[cfg(test)]
mod inversion_tests;
pub mod io;
pub mod lockstep;
mod mpc;
pub mod params;
pub mod realtime;
mod road;
#[cfg(test)]
mod seq_gap_tests;
pub mod sim_hook;
pub mod spsc;
pub mod stats;
mod telemetry;
#[cfg(test)]
mod test_core;
pub mod thread;
mod trial;
pub mod world;

pub use clock::{Clock, ClockMode, ManualClock, MonotonicClock};
pub use core::{LoopCore, LoopSummary};
pub use io::Shared;
pub use params::{LoopParams, controller_config, safety_limits, sim_config};
pub use sim_hook::{SimWorld, WorldHook};
pub use thread::{run_loop, spawn};
