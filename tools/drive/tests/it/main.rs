//! hsc-drive's integration tests: one binary (ripgrep style), the fixtures in `support`.
//!
//! - `bridge`: lcmtypes/examples/external_simulator.py (official Python `lcm`) against hscd.
//! - `cli`: `check` on the examples and on bad files (exit 3 naming file, line and key).
//! - `e2e`: `hsc-drive run` against a real `hscd` on the simulated set over LCM, in the
//!   private network namespace scripts/test makes: a lockstep driving trial twice (the same
//!   vehicle states bit for bit), real time (rates, road torque taken in), the official Python
//!   module decoding `vehicle_state_t`.

mod bridge;
mod cli;
mod e2e;
mod support;
