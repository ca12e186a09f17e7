//! hsc-sim's integration tests: one binary. They run the built `hsc-sim` on real files (no
//! bus, no network namespace needed).
//!
//! - [`hsc_sim`]: the paper's runs, user scenarios, sweeps, the solver comparison, figures and
//!   the command line.
//!
//! Run them: `cargo test -p hsc-sim --test it`.

mod hsc_sim;
