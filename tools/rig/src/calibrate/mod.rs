//! `hsc-calibrate`: guided rig calibration writing the hardware driver's calibration file.
//!
//! - [`fit`]: the grip-force → K_H line with residuals and refusals, the torque-step
//!   quadratic (pure).
//! - [`steps`]: the guided steps against the device through the hardware driver set.
//! - [`bus`]: the encoder and grip steps' raw values from a running hscd's HSC_WHEEL_STATE.
//! - [`run`]: the CLI (`rig`, `grip-fit`).

pub mod bus;
pub mod fit;
pub mod run;
pub mod steps;
