//! The driving world of hsc-rig, pure: no I/O (but [`load`]), no clock reads (time is passed
//! in), and no allocation per step once a world is built.
//!
//! Module map:
//! - [`track`]: the centreline (arc length, heading, curvature), lanes and the closest-point
//!   query; [`track::build`] makes tracks from TOML segments, CSV and JOAN trajectories.
//! - [`path`]: an agent's path (a lane plus a smooth lateral-offset profile along s).
//! - [`profile`]: a value along s (constant or piecewise linear): speed, a participant's K_H.
//! - [`vehicle`]: the linear single-track model, blended into a kinematic one at walking speed.
//! - [`road_feel`]: τ_V, the self-aligning torque through the steering ratio to the wheel.
//! - [`planner`]: the path-following steering planner and its preview over the horizon.
//! - [`participant`]: simulated participants (preview, gain, delay, motor noise, K_H profile)
//!   and how they differ (seeded draws).
//! - [`events`]: obstacles and footprints (collisions, clearance, lateral extent).
//! - [`metrics`]: a trial's driving metrics (deviations, departures, TLC, reversals, ...).
//! - [`rng`]: the seeded random source (SplitMix64, Box–Muller).
//! - [`scenario`]: the drive scenario TOML (track, speed, paths, participant, obstacles, ...).
//! - [`load`]: a scenario read from its file, its track files beside it (the one I/O piece).
//! - [`world`]: a scenario stepped tick by tick from the wheel: vehicle, τ_V, the simulated
//!   participant's hands, both intents' previews, events and metrics.
//!
//! Frame everywhere: right-handed plane, x east, y north, heading counter-clockwise from +x,
//! curvature and lateral offsets positive to the left.

#![warn(missing_docs)]

pub mod events;
pub mod load;
pub mod metrics;
pub mod participant;
pub mod path;
pub mod planner;
pub mod profile;
pub mod rng;
pub mod road_feel;
pub mod scenario;
pub mod track;
pub mod vehicle;
pub mod world;

pub use load::LoadError;
pub use scenario::{Scenario, ScenarioError};
pub use track::{CentrePoint, Lanes, Projection, Station, Track, TrackError};
pub use world::{VehicleReport, World};
