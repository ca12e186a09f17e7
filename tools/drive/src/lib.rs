//! `hsc-drive`: the driving world (the `hsc-drive` library crate) as a process on the bus.
//!
//! Module map:
//! - [`link`]: the bus contract, sans-IO (wheel states and events in, messages out; real time
//!   and lockstep).
//! - [`args`]: the command line.
//! - [`load`]: scenario and participant files → validated values (located errors, exit 3).
//! - [`run`]: `hsc-drive run`, the link on a socket.

#![warn(missing_docs)]

pub mod args;
pub mod link;
pub mod load;
pub mod run;
