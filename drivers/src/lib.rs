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
//! - [`hardware`]: the hardware set ([`hardware::HardwareSet`]): a serial bridge to the rig's
//!   microcontroller (protocol in `drivers/PROTOCOL.md`), calibration file, link statistics.
//!
//! One tick of the loop on the simulated set (read, compute, write, step):
//!
//! ```
//! use hsc_control::Impedance;
//! use hsc_drivers::{DriverSet, Encoder, GripForce, Motor, SimConfig, SimRig};
//!
//! # fn main() -> Result<(), Box<dyn std::error::Error>> {
//! let mut rig = SimRig::new(&SimConfig::default())?;
//! rig.motor().enable()?;
//! rig.set_human_target(0.2, 0.0, Impedance::new(0.01, 1.0))?;
//! for _ in 0..1000 {
//!     let angle_rad = rig.encoder().read()?.angle_rad;
//!     let _grip_n = rig.grip().read_n()?;
//!     rig.motor().set_torque_nm(1.0 * (0.0 - angle_rad))?; // K_A = 1 toward theta_A = 0
//!     rig.step(1e-3)?;
//! }
//! assert_eq!(rig.tick(), 1000);
//! assert!(rig.wheel_state().angle_rad > 0.0); // pulled toward the human's 0.2 rad
//! # Ok(())
//! # }
//! ```

#![warn(missing_docs)]

pub mod calibration;
pub mod error;
pub mod hardware;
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
