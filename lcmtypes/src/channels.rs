//! The channels of the hsc bus, each typed by its message, so a publisher cannot put the wrong
//! type on a channel and every crate spells the names once (design.md §5).
//!
//! ```
//! use hsc_lcmtypes::channels;
//! assert_eq!(channels::WHEEL_STATE.name(), "HSC_WHEEL_STATE");
//! assert_eq!(channels::WHEEL_STATE.type_name(), "hsc.wheel_state_t");
//! ```

use std::fmt;
use std::marker::PhantomData;

use lcm::{Lcm, Message, PublishError};

use crate::hsc;

/// A channel name and the message type it carries.
pub struct Channel<M> {
    name: &'static str,
    message: PhantomData<fn() -> M>,
}

impl<M> Clone for Channel<M> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<M> Copy for Channel<M> {}

impl<M> fmt::Debug for Channel<M> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name)
    }
}

impl<M: Message> Channel<M> {
    /// A channel carrying `M`.
    pub const fn new(name: &'static str) -> Self {
        Self {
            name,
            message: PhantomData,
        }
    }

    /// The channel name on the bus.
    pub const fn name(&self) -> &'static str {
        self.name
    }

    /// The LCM type name (`hsc.wheel_state_t`).
    pub fn type_name(&self) -> &'static str {
        M::TYPE_NAME
    }

    /// Publishes `msg` on this channel.
    pub fn publish(&self, lcm: &Lcm, msg: &M) -> Result<(), PublishError> {
        lcm.publish_message(self.name, msg)
    }
}

/// hscd → bus, every tick.
pub const WHEEL_STATE: Channel<hsc::wheel_state_t> = Channel::new("HSC_WHEEL_STATE");
/// hscd → bus, every controller step.
pub const AUTHORITY: Channel<hsc::authority_t> = Channel::new("HSC_AUTHORITY");
/// hscd → bus, 1–10 Hz.
pub const STATUS: Channel<hsc::status_t> = Channel::new("HSC_STATUS");
/// hscd → bus, on change.
pub const EVENT: Channel<hsc::event_t> = Channel::new("HSC_EVENT");
/// → hscd: the human's preview θ_H (and Z_H).
pub const HUMAN_INTENT: Channel<hsc::human_intent_t> = Channel::new("HSC_HUMAN_INTENT");
/// → hscd: the automation's preview θ_A.
pub const AUTOMATION_INTENT: Channel<hsc::automation_intent_t> =
    Channel::new("HSC_AUTOMATION_INTENT");
/// → hscd: arm, disarm, trials, conditions.
pub const TRIAL_CMD: Channel<hsc::trial_cmd_t> = Channel::new("HSC_TRIAL_CMD");
/// → hscd: stop now.
pub const ESTOP: Channel<hsc::estop_t> = Channel::new("HSC_ESTOP");
/// World → bus, ≥ 100 Hz.
pub const VEHICLE_STATE: Channel<hsc::vehicle_state_t> = Channel::new("HSC_VEHICLE_STATE");
/// World → hscd: τ_V on the steering shaft.
pub const ROAD_TORQUE: Channel<hsc::road_torque_t> = Channel::new("HSC_ROAD_TORQUE");
/// World → hscd (simulated set only): the simulated participant's hands.
pub const SIM_HUMAN: Channel<hsc::sim_human_t> = Channel::new("HSC_SIM_HUMAN");

/// Every channel: (name, LCM type name).
pub const ALL: [(&str, &str); 11] = [
    (WHEEL_STATE.name, hsc::wheel_state_t::TYPE_NAME),
    (AUTHORITY.name, hsc::authority_t::TYPE_NAME),
    (STATUS.name, hsc::status_t::TYPE_NAME),
    (EVENT.name, hsc::event_t::TYPE_NAME),
    (HUMAN_INTENT.name, hsc::human_intent_t::TYPE_NAME),
    (AUTOMATION_INTENT.name, hsc::automation_intent_t::TYPE_NAME),
    (TRIAL_CMD.name, hsc::trial_cmd_t::TYPE_NAME),
    (ESTOP.name, hsc::estop_t::TYPE_NAME),
    (VEHICLE_STATE.name, hsc::vehicle_state_t::TYPE_NAME),
    (ROAD_TORQUE.name, hsc::road_torque_t::TYPE_NAME),
    (SIM_HUMAN.name, hsc::sim_human_t::TYPE_NAME),
];

/// The channel names as plain `&str` consts, for the places a typed [`Channel`] cannot go:
/// `match` arms on a received channel name, tables of names, journal lines. Each is the name
/// of the typed channel of the same name above, so the spelling stays in one place.
///
/// ```
/// use hsc_lcmtypes::channels::{self, names};
/// let kind = |ch: &str| match ch {
///     names::WHEEL_STATE => "wheel",
///     names::TRIAL_CMD => "command",
///     _ => "other",
/// };
/// assert_eq!(kind(channels::WHEEL_STATE.name()), "wheel");
/// ```
pub mod names {
    /// [`super::WHEEL_STATE`]'s name.
    pub const WHEEL_STATE: &str = super::WHEEL_STATE.name();
    /// [`super::AUTHORITY`]'s name.
    pub const AUTHORITY: &str = super::AUTHORITY.name();
    /// [`super::STATUS`]'s name.
    pub const STATUS: &str = super::STATUS.name();
    /// [`super::EVENT`]'s name.
    pub const EVENT: &str = super::EVENT.name();
    /// [`super::HUMAN_INTENT`]'s name.
    pub const HUMAN_INTENT: &str = super::HUMAN_INTENT.name();
    /// [`super::AUTOMATION_INTENT`]'s name.
    pub const AUTOMATION_INTENT: &str = super::AUTOMATION_INTENT.name();
    /// [`super::TRIAL_CMD`]'s name.
    pub const TRIAL_CMD: &str = super::TRIAL_CMD.name();
    /// [`super::ESTOP`]'s name.
    pub const ESTOP: &str = super::ESTOP.name();
    /// [`super::VEHICLE_STATE`]'s name.
    pub const VEHICLE_STATE: &str = super::VEHICLE_STATE.name();
    /// [`super::ROAD_TORQUE`]'s name.
    pub const ROAD_TORQUE: &str = super::ROAD_TORQUE.name();
    /// [`super::SIM_HUMAN`]'s name.
    pub const SIM_HUMAN: &str = super::SIM_HUMAN.name();

    /// The daemon's outputs (hscd → bus).
    pub const DAEMON_OUTPUTS: [&str; 4] = [WHEEL_STATE, AUTHORITY, STATUS, EVENT];
    /// The driving world's messages to hscd (the vehicle state goes to the views, not to it).
    pub const WORLD_TO_DAEMON: [&str; 2] = [ROAD_TORQUE, SIM_HUMAN];
}
