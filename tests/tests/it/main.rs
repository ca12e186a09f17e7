//! The one integration-test binary of hsc-tests (one binary links once; see ripgrep's layout).
//!
//! Conformance against the official LCM 1.5.3 peers (`HSC_LCM_*` variables, see `support`):
//! every test that needs a peer panics when it is missing, and every multicast test panics
//! outside the private network namespace (`HSC_NETNS=1`). Each multicast test takes its own
//! port from `support::fresh_port`, so they run in parallel.
//!
//! Modules:
//! - `support`: peer locations, namespace guard, fresh URLs, child-process guard.
//! - `fingerprints`: ours vs official lcm-gen for every schema in the repository.
//! - `codec_vs_python`: random values, byte-identical to the official generated Python.
//! - `udpm_interop`: our transport vs liblcm (Python bindings), both directions, up to 1 MiB.
//! - `java_fragments`: lcm.jar's 64000-byte fragments reassembled by us.
//! - `adversarial`: hostile datagrams over real UDP and into the pure reassembler.
//! - `logs`: lcm-logger, lcm-logplayer and `lcm.EventLog` against our log reader/writer.
//! - `bench_c_peer`: the liblcm benchmark peer of `scripts/bench-lcm` compiles and runs.
//! - `lcmtest_exchange`: the official test suite's client/server exchange, our `lcm-lcmtest`
//!   binaries against each other and against Python peers on the official module.

mod adversarial;
mod bench_c_peer;
mod codec_vs_python;
mod fingerprints;
mod java_fragments;
mod lcmtest_exchange;
mod logs;
mod support;
mod udpm_interop;
