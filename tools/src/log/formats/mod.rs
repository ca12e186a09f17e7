//! The lab's formats beside CSV and JSON lines: Parquet (`export --format parquet`), MCAP
//! (`export --format mcap`) with the Foxglove views of the driving world, the Foxglove WebSocket
//! relay (`hsc-log live`) and plots of any numeric field (`hsc-log plot`).
//!
//! Every message is decoded by the schema decoder's one walk ([`crate::schema::walk`]): into a
//! [`crate::schema::Value`] laid out in the CSV export's columns ([`columns`]) for Parquet and
//! plots, into the JSON-lines object for MCAP and Foxglove.
//!
//! - [`docs`]: member comments of the schemas (JSON Schema descriptions, plot units).
//! - [`columns`]: the flat columns of a (channel, type) and a message's cells in them.
//! - [`session`]: reading the logs with borrowed events; the first pass that learns the shapes.
//! - [`parquet_out`]: one Parquet file per channel and type, streamed in row groups.
//! - [`jsonschema`]: JSON Schemas of our types from the IR (MCAP and Foxglove channels).
//! - [`mcap_out`]: the MCAP export (one file per session or per trial of a run folder).
//! - [`foxglove`]: the vehicle as foxglove.PoseInFrame, FrameTransform and SceneUpdate.
//! - [`scene`]: the drive scenario (road, lanes, paths, obstacles) as a foxglove.SceneUpdate.
//! - [`live`]: `hsc-log live`, the Foxglove WebSocket relay of the bus.
//! - [`plot`]: `hsc-log plot`.
//! - [`export`]: `hsc-log export`'s dispatch to these writers and the CSV/JSON-lines one.

pub mod columns;
pub mod docs;
pub mod export;
pub mod foxglove;
pub mod jsonschema;
pub mod live;
pub mod mcap_out;
pub mod parquet_out;
pub mod plot;
pub mod scene;
pub mod session;
