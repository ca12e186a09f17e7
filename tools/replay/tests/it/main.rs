//! hsc-replay against real sessions, one test binary with shared fixtures (`support`):
//! - `sessions`: bundles of `hsc-trial --start-daemon` (a lockstep rehearsal, a real-time run)
//!   and of `hsc-log record --bundle` (the simulated set, the hardware set on hsc-bridge-emu):
//!   verify, its failures, refusals, counterfactuals and sweeps;
//! - `drive`: driving trials (hsc-drive as the world);
//! - `clips`: a mid-session recording's clip counters (a session made in process, no bus).
//!
//! The sessions run hscd on UDP multicast: only inside a private network namespace
//! (`HSC_NETNS=1`, ttl=0; `scripts/test` makes it), ports 17961–17967, one daemon session at a
//! time ([`support::serial`]).

mod clips;
mod drive;
mod sessions;
mod support;
