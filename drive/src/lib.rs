//! The driving world of hsc-rig, pure: no I/O, no clock reads (time is passed in), and no
//! allocation per step once a world is built.
//!
//! Module map:
//! - [`track`]: the centreline (arc length, heading, curvature), lanes and the closest-point
//!   query; [`track::build`] makes tracks from TOML segments, CSV and JOAN trajectories.
//!
//! Frame everywhere: right-handed plane, x east, y north, heading counter-clockwise from +x,
//! curvature and lateral offsets positive to the left.

pub mod track;

pub use track::{CentrePoint, Lanes, Projection, Station, Track, TrackError};
