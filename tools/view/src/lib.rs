//! `hsc-view`: the participant's driving screen and the experimenter's live view, served to a
//! browser. It reads the bus (HSC_VEHICLE_STATE, HSC_WHEEL_STATE, HSC_AUTHORITY, HSC_STATUS,
//! HSC_EVENT; HSC_TRIAL_CMD only for the participant's name) and the drive scenario, and
//! writes one thing: HSC_ESTOP, from the experimenter's E-stop button.
//!
//! Module map:
//! - [`args`]: the command line.
//! - [`scene`]: the scenario as the pages draw it (centreline, lanes, paths, obstacles), pure.
//! - [`state`]: the latest bus state and what each page has seen of it (coalescing), pure.
//! - [`auth`]: who may E-stop (the token policy), pure.
//! - [`assets`]: the pages, embedded (no build step, nothing fetched at run time).
//! - [`server`]: the bus thread, the HTTP server and the pages' WebSocket tasks.

#![warn(missing_docs)]

use std::path::Path;

use hsc_cli::InvalidInput;
use hsc_drive::{LoadError, Scenario};

pub mod args;
pub mod assets;
pub mod auth;
pub mod scene;
pub mod server;
pub mod state;

/// Reads and validates a scenario (track files it names are read beside it); errors are
/// [`InvalidInput`] naming file, line, column and key.
pub fn load_scenario(path: &Path) -> anyhow::Result<Scenario> {
    Scenario::from_path(path).map_err(|e| match e {
        LoadError::Invalid(e) => InvalidInput(e.to_string()).into(),
        read => anyhow::Error::new(read),
    })
}
