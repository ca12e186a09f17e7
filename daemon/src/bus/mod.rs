//! The bus side of hscd: subscribe, decode, validate and forward inputs to the loop (tokio
//! tasks); publish the loop's outputs (a thread of its own).
//!
//! - [`codes`]: daemon enums ↔ the `hsc` schemas' constants.
//! - [`validate`]: pure input validation (finite values, ranges, preview length, sequence
//!   numbers per sender; the fingerprint is checked by decoding).
//! - [`inputs`]: one task per input channel.
//! - [`link`]: the hardware bridge's link statistics as HSC_STATUS `link_*` fields.
//! - [`publish`]: the publisher thread (records → messages), the replay journal.

pub mod codes;
pub mod inputs;
pub mod link;
pub mod publish;
pub mod validate;

pub const WHEEL_STATE: &str = "HSC_WHEEL_STATE";
pub const AUTHORITY: &str = "HSC_AUTHORITY";
pub const STATUS: &str = "HSC_STATUS";
pub const EVENT: &str = "HSC_EVENT";
pub const HUMAN_INTENT: &str = "HSC_HUMAN_INTENT";
pub const AUTOMATION_INTENT: &str = "HSC_AUTOMATION_INTENT";
pub const TRIAL_CMD: &str = "HSC_TRIAL_CMD";
pub const ESTOP: &str = "HSC_ESTOP";
pub const ROAD_TORQUE: &str = "HSC_ROAD_TORQUE";
pub const SIM_HUMAN: &str = "HSC_SIM_HUMAN";
/// Published by the driving world for everyone else; hscd does not subscribe to it.
pub const VEHICLE_STATE: &str = "HSC_VEHICLE_STATE";
