//! hsc-rig-tools' integration tests: one binary, one module per tool. Each runs the built
//! binaries (`CARGO_BIN_EXE_*`, and `hscd` from the shared target dir: `cargo build
//! --workspace` first, as scripts/test does); the bus tests need a private network namespace
//! (`HSC_NETNS=1`, ttl=0; `scripts/test` makes it) and use their own ports.
//!
//! - [`bridge_emu`], [`calibrate`]: the hardware bridge emulator and hsc-calibrate.
//! - [`first_steps`]: the hardware guide's first commands, as written, on the emulator.
//! - [`support`]: what the modules share (crate `hsc-testkit`).
//!
//! Run one module: `cargo test -p hsc-rig-tools --test it calibrate::`.

mod bridge_emu;
mod calibrate;
mod first_steps;
mod support;
