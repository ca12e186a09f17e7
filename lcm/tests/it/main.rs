//! lcm's integration tests: one binary (one link, shared fixtures in [`common`]), one module
//! per subject. The udpm tests open UDP multicast sockets (ttl=0) and must run in a private
//! network namespace with `HSC_NETNS=1` (`scripts/test` makes it); they fail outside one, never
//! skip.
//!
//! - [`memq`], [`udpm`]: one behaviour suite ([`common`]) against both transports, plus what
//!   only one of them does. (`lcm-bench`'s CLI test is in its own package, `lcm/bench`, so
//!   its 100 kB ping/pong runs in another test binary, never beside these.)
//! - [`from_env`]: `Lcm::from_env` and `LCM_DEFAULT_URL`, checked in a child process (the
//!   environment is never changed in this one).
//!
//! One module: `cargo test -p lcm --test it memq::`.

mod common;
mod from_env;
mod memq;
mod udpm;
