//! The error every simulated device returns.

use crate::error::{Error, ErrorKind};

#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum SimError {
    #[error("encoder did not answer (injected dropout)")]
    EncoderDropout,
    #[error("motor amplifier fault (injected)")]
    MotorFault,
    #[error("grip-force reading out of range (injected)")]
    GripOutOfRange,
    #[error("torque command {0} N*m is not finite")]
    NonFiniteTorque(f64),
    #[error("the simulated wheel state is not finite")]
    NonFinitePlant,
    #[error("step of {0} s: must be finite and positive")]
    InvalidStep(f64),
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
