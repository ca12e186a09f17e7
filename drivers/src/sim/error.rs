//! The error every simulated device returns.

use crate::error::{Error, ErrorKind};

/// Why a simulated device call failed; each maps to the [`ErrorKind`] a real device's failure
/// of that sort would have, so the daemon's fault logic is exercised as on the rig.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    /// An injected encoder dropout is active.
    #[error("encoder did not answer (injected dropout)")]
    EncoderDropout,
    /// An injected motor fault is active.
    #[error("motor amplifier fault (injected)")]
    MotorFault,
    /// An injected grip-sensor fault is active.
    #[error("grip-force reading out of range (injected)")]
    GripOutOfRange,
    /// A torque command that is NaN or infinite (the value, N·m).
    #[error("torque command {0} N*m is not finite")]
    NonFiniteTorque(f64),
    /// The integrated wheel state became NaN or infinite.
    #[error("the simulated wheel state is not finite")]
    NonFinitePlant,
    /// A step length that is not finite and positive (the value, s).
    #[error("step of {0} s: must be finite and positive")]
    InvalidStep(f64),
    /// A simulated-human target with a non-finite value or a negative impedance.
    #[error("human target is not finite or has a negative impedance")]
    InvalidHumanTarget,
}

impl Error for SimError {
    fn kind(&self) -> ErrorKind {
        match self {
            SimError::EncoderDropout => ErrorKind::Timeout,
            SimError::MotorFault | SimError::NonFinitePlant => ErrorKind::Fault,
            SimError::GripOutOfRange
            | SimError::NonFiniteTorque(_)
            | SimError::InvalidStep(_)
            | SimError::InvalidHumanTarget => ErrorKind::OutOfRange,
        }
    }
}
