//! hsc-tools' integration tests: one binary (one link, shared fixtures), one module per tool.
//! Each module runs the built binaries (`CARGO_BIN_EXE_*`); the bus tests need a private
//! network namespace (`HSC_NETNS=1`, ttl=0; `scripts/test` makes it) and use their own ports.
//!
//! - [`hsc_intent`], [`hsc_log`], [`hsc_spy`], [`hsc_trial`]: the experimenter's bus tools,
//!   against the official LCM where the issue asks for it (hsc-sim's tests are in tools/sim, the
//!   bridge emulator's and hsc-calibrate's in tools/rig).
//! - [`hsc_log_formats`]: hsc-log's Parquet and MCAP exports against pyarrow, the Python
//!   `mcap` reader and `jsonschema`.
//! - [`trial_stats`]: hsc-trial report's statistics against scipy.
//! - [`support`]: what the modules share.
//!
//! Run one module: `cargo test -p hsc-tools --test it hsc_trial::`.

mod hsc_intent;
mod hsc_log;
mod hsc_log_formats;
mod hsc_spy;
mod hsc_trial;
mod hsc_trial_drive;
mod support;
mod trial_stats;
