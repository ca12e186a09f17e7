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

use hsc_lcmtypes::channels;

// The channel names, spelled once in hsc-lcmtypes (typed there by their messages).
/// hscd publishes the wheel state every tick.
pub const WHEEL_STATE: &str = channels::WHEEL_STATE.name();
/// hscd publishes the authority split every controller step.
pub const AUTHORITY: &str = channels::AUTHORITY.name();
/// hscd publishes its status at 1–10 Hz (counters, timing, link statistics).
pub const STATUS: &str = channels::STATUS.name();
/// hscd publishes an event on a state change, a fault or a command reply.
pub const EVENT: &str = channels::EVENT.name();
/// hscd subscribes: the human's preview θ_H and Z_H.
pub const HUMAN_INTENT: &str = channels::HUMAN_INTENT.name();
/// hscd subscribes: the automation's preview θ_A.
pub const AUTOMATION_INTENT: &str = channels::AUTOMATION_INTENT.name();
/// hscd subscribes: arm, disarm, trials, conditions.
pub const TRIAL_CMD: &str = channels::TRIAL_CMD.name();
/// hscd subscribes: stop now.
pub const ESTOP: &str = channels::ESTOP.name();
/// hscd subscribes: the driving world's τ_V on the steering shaft (acted on only with
/// `[road] source = "bus"`).
pub const ROAD_TORQUE: &str = channels::ROAD_TORQUE.name();
/// hscd subscribes: the simulated participant's hands (acted on only by the simulated set).
pub const SIM_HUMAN: &str = channels::SIM_HUMAN.name();
/// Published by the driving world for everyone else; hscd does not subscribe to it.
pub const VEHICLE_STATE: &str = channels::VEHICLE_STATE.name();
