//! Motor, encoder and grip-force driver traits with simulated and hardware sets.
//!
//! Module map:
//! - [`error`]: [`ErrorKind`] and the [`Error`] trait every driver error implements.
//! - [`traits`]: the device traits [`Motor`], [`Encoder`], [`GripForce`] (small, synchronous,
//!   fallible, device-agnostic, in the spirit of embedded-hal).
//! - [`set`]: [`DriverSet`], the bundle the daemon's RT loop is generic over, and
//!   [`DynDriverSet`], its object-safe twin for `Box<dyn DynDriverSet>`.
//! - [`calibration`]: the grip-force calibration line K_H = k0 + k1 * F.
//! - [`sim`]: the simulated set ([`SimRig`]): one wheel plant, a simulated human, a quantising
//!   encoder, a belted motor with torque limit and current lag, a noisy grip sensor, and
//!   scheduled fault injection ([`FaultPlan`]).
//!
//! The hardware serial set is a later issue (see `drivers/README.md`).

pub mod calibration;
pub mod error;
pub mod set;
pub mod sim;
pub mod traits;

pub use calibration::GripCalibration;
pub use error::{Error, ErrorKind, ErrorType};
pub use set::{AnyError, Device, DriverSet, DynDriverSet};
pub use sim::{
    EncoderConfig, Fault, FaultPlan, GripConfig, HumanTarget, MotorConfig, ScheduledFault,
    SimConfig, SimConfigError, SimEncoder, SimError, SimGrip, SimMotor, SimRig,
};
pub use traits::{Encoder, EncoderReading, GripForce, Motor};
