//! Both sides of the official LCM test suite's client/server exchange (lcm-proj/lcm `test/`),
//! on our runtime and the Rust our `lcm-gen` generates for the official test schemas.
//!
//! Module map:
//! - [`lcmtest`], [`lcmtest2`], [`lcmtest3`]: the generated types of `types/**/*.lcm`, copied
//!   verbatim from lcm-proj/lcm `test/types/` (their fingerprints are the protocol).
//! - [`suite`]: channels, iteration counts, timeout, and the fill/check rule of every field.
//! - [`client`], [`server`]: the two sides, as library functions writing their report lines.
//! - [`cli`]: what the `lcmtest-client` and `lcmtest-server` binaries share (exit codes, URL).

#![warn(missing_docs)]

pub use lcm::Message;

include!(concat!(env!("OUT_DIR"), "/lcmtest_types.rs"));

pub mod cli;
pub mod client;
pub mod server;
pub mod suite;
