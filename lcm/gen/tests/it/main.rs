//! lcm-gen's integration tests: one binary (one link, shared fixtures in [`common`]), one
//! module per subject. No network; fixtures and golden files are found from
//! `CARGO_MANIFEST_DIR` (`tests/fixtures/`, `tests/golden/` and the workspace's
//! `tests/fixtures/lcm/`), so they stay where they are.
//!
//! - [`fingerprints`]: the spec 4.3 table and hashing details against official lcm-gen `-d`.
//! - [`parse_errors`]: error positions and wording, semantic checks, no input panics.
//! - [`golden`], [`roundtrip`]: the emitter's output pinned in `tests/golden/`, and that code
//!   compiled into this binary and exercised.
//! - [`cli`]: the `lcm-gen` binary and the `compile` build helper from the outside.
//!
//! One module: `cargo test -p lcm-gen --test it golden::`.

mod cli;
mod common;
mod fingerprints;
mod golden;
mod parse_errors;
mod roundtrip;
