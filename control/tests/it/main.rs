//! hsc-control's integration tests: one binary (one link, shared fixtures in [`common`]), one
//! module per subject. All pure: no network, no clock, no files but `scenarios/`.
//!
//! - [`worked_examples`], [`pitfalls`]: spec §6 to its tolerance, spec §7 pinned.
//! - [`paper_claims`], [`simulator`]: the paper's section IV on the 12 built-in runs
//!   (`--nocapture` prints the table), the offline simulator.
//! - [`scenario_toml`]: TOML scenarios and the shipped `scenarios/` examples.
//! - [`properties`]: proptest (saved cases in `properties.proptest-regressions`, beside it:
//!   [`common::persist_beside_module`]).
//! - [`alloc_free`]: no allocation in `Controller::step`; its counting global allocator is the
//!   binary's, but counts only on the armed thread, so it holds beside the other modules.
//!
//! One module: `cargo test -p hsc-control --test it paper_claims::`.

mod alloc_free;
mod common;
mod paper_claims;
mod pitfalls;
mod properties;
mod scenario_toml;
mod simulator;
mod worked_examples;
