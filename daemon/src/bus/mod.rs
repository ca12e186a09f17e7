//! The bus side of hscd: subscribe, decode, validate and forward inputs to the loop (tokio
//! tasks); publish the loop's outputs (a thread of its own).
//!
//! - [`codes`]: daemon enums ↔ the `hsc` schemas' constants.
//! - [`validate`]: pure input validation (finite values, ranges, preview length, sequence
//!   numbers per sender; the fingerprint is checked by decoding).
//! - [`inputs`]: one task per input channel.
//! - [`link`]: the hardware bridge's link statistics as HSC_STATUS `link_*` fields.
//! - [`publish`]: the publisher thread (records → messages), the replay journal.
//!
//! The channel names are `hsc_lcmtypes::channels` (typed by their messages; `channels::names`
//! as `&str` consts for tables and match arms): hscd publishes HSC_WHEEL_STATE (every tick),
//! HSC_AUTHORITY (every controller step), HSC_STATUS (1–10 Hz) and HSC_EVENT (on a change); it
//! subscribes to the intents, HSC_TRIAL_CMD, HSC_ESTOP, HSC_ROAD_TORQUE (acted on only with
//! `[road] source = "bus"`) and HSC_SIM_HUMAN (only by the simulated set), not to
//! HSC_VEHICLE_STATE.

pub mod codes;
pub mod inputs;
pub mod link;
pub mod publish;
pub mod validate;
