//! hsc-daemon's integration tests: one binary (one link, shared fixtures in [`common`]), one
//! module per subject. The `e2e_*` and `hardening_*` modules run the built `hscd` on a private
//! bus (`HSC_NETNS=1`, ttl=0; `scripts/test` makes the namespace) and fail outside one; the
//! others run the loop, the state machine and the safety stage in-process.
//!
//! - [`loop_core`], [`loop_scenarios`], [`lockstep`], [`alloc_free`]: the loop in-process
//!   (faults, scenarios, `--lockstep`, no allocation per tick — [`alloc_free`]'s counting
//!   global allocator watches only the thread that sets its flag, so it holds for the whole
//!   binary without counting other tests).
//! - [`state_table`], [`safety_props`], [`fuzz_regressions`]: the state machine against its
//!   table, the safety stage's properties, the crashes `fuzz/` found.
//! - [`cli`], [`default_config`]: the command line and the shipped config, no network.
//! - [`e2e_commands`], [`e2e_faults`], [`e2e_python`], [`e2e_sim`], [`e2e_status`]: hscd over
//!   LCM, with our types and with the official Python peer.
//! - [`hardening_confinement`], [`hardening_flood`], [`hardening_kill`]: multicast confinement,
//!   input floods (alone on the machine: [`common::bus_alone`]), kills mid-trial.
//!
//! One module: `cargo test -p hsc-daemon --test it e2e_sim::`.

mod alloc_free;
mod cli;
mod common;
mod default_config;
mod e2e_commands;
mod e2e_faults;
mod e2e_python;
mod e2e_sim;
mod e2e_status;
mod flood_timing;
mod fuzz_regressions;
mod hardening_confinement;
mod hardening_flood;
mod hardening_kill;
mod lockstep;
mod loop_core;
mod loop_scenarios;
mod road;
mod safety_props;
mod state_table;
