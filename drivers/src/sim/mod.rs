//! The simulated driver set: the default, and the rig every test and offline run uses.
//!
//! Module map:
//! - [`config`]: [`SimConfig`] and its parts (serde, `deny_unknown_fields`, validated).
//! - [`fault`]: [`FaultPlan`], faults scheduled at a tick for a number of ticks.
//! - [`rig`]: [`SimRig`], the single owner of the plant and of the three device handles; it
//!   implements [`DriverSet`](crate::DriverSet).
//! - [`encoder`], [`motor`], [`grip`]: the device models behind [`SimEncoder`], [`SimMotor`],
//!   [`SimGrip`].
//! - [`error`]: [`SimError`], shared by the three handles.
//!
//! Single owner, no locks: the rig owns the handles as plain fields. Sensors hold the value the
//! rig last latched into them (as real sensors sample a moving shaft), the motor holds the
//! command the rig reads while integrating, so nothing is shared and the whole set is `Send`.

pub mod config;
pub mod encoder;
pub mod error;
pub mod fault;
pub mod grip;
pub mod motor;
pub mod rig;

pub use config::{EncoderConfig, GripConfig, MotorConfig, SimConfig, SimConfigError};
pub use encoder::SimEncoder;
pub use error::SimError;
pub use fault::{Fault, FaultPlan, ScheduledFault};
pub use grip::SimGrip;
pub use motor::SimMotor;
pub use rig::{HumanTarget, SimRig};
