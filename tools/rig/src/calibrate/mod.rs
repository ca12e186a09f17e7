//! `hsc-calibrate`: guided rig calibration writing the hardware driver's calibration file.
//!
//! - [`fit`]: the grip-force → K_H line with residuals and refusals, and the least-squares
//!   quadratic (pure).
//! - [`step_fit`]: the motor step's acceleration from the device's own sample times, and the
//!   torque constant it implies (pure).
//! - [`steps`]: the guided steps against the device through the hardware driver set.
//! - [`bus`]: the encoder and grip steps' raw values from a running hscd's HSC_WHEEL_STATE.
//! - [`run`]: the CLI (`rig`, `grip-fit`).

pub mod bus;
pub mod fit;
pub mod run;
pub mod step_fit;
pub mod steps;
