//! hsc-lcmtypes' integration tests: one binary (one link, shared fixtures in [`common`]), one
//! module per subject, both against the official LCM 1.5.3 peer found through the `HSC_LCM_*`
//! variables (`scripts/test` exports them; missing ones fail loudly, never skip).
//!
//! - [`official_lcmgen`]: the schemas pass official lcm-gen unchanged; its C, Python and Java
//!   output builds and round-trips.
//! - [`python_client`]: `examples/python_client.py`; its `--self-test` opens UDP multicast
//!   (ttl=0) and needs a private network namespace with `HSC_NETNS=1`.
//!
//! The two heavy tests (the compile one, the bus self-test) hold [`common::serial`], as when
//! each module was its own binary. One module: `cargo test -p hsc-lcmtypes --test it
//! python_client::`.

mod common;
mod official_lcmgen;
mod python_client;
