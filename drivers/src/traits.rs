//! The device traits. Synchronous on purpose: the RT loop calls them once per tick and must
//! never await. Every call is fallible; errors carry an [`ErrorKind`](crate::ErrorKind).

use crate::error::ErrorType;

/// The steering motor, commanded in wheel torque (the driver owns the transmission).
pub trait Motor: ErrorType {
    /// Commands a torque on the steering shaft, N*m. The driver converts it through its
    /// transmission and limits it; a disabled motor produces no torque.
    fn set_torque_nm(&mut self, wheel_torque_nm: f64) -> Result<(), Self::Error>;
    /// Enables the amplifier; torque starts from zero.
    fn enable(&mut self) -> Result<(), Self::Error>;
    /// Disables the amplifier (torque 0). Must work whenever the device is reachable, even
    /// while it reports a fault: this is the safe action.
    fn disable(&mut self) -> Result<(), Self::Error>;
}

/// One encoder sample: raw counts and the angle they mean.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct EncoderReading {
    /// Signed counts since the zero position.
    pub counts: i64,
    /// `counts` converted to an angle, rad.
    pub angle_rad: f64,
}

/// The steering-shaft angle encoder.
pub trait Encoder: ErrorType {
    /// The newest reading (non-blocking: the RT loop calls it once per tick).
    fn read(&mut self) -> Result<EncoderReading, Self::Error>;
}

/// The grip-force sensor on the wheel rim.
pub trait GripForce: ErrorType {
    /// Grip force, N.
    fn read_n(&mut self) -> Result<f64, Self::Error>;
}

impl<T: Motor + ?Sized> Motor for &mut T {
    fn set_torque_nm(&mut self, wheel_torque_nm: f64) -> Result<(), Self::Error> {
        T::set_torque_nm(self, wheel_torque_nm)
    }
    fn enable(&mut self) -> Result<(), Self::Error> {
        T::enable(self)
    }
    fn disable(&mut self) -> Result<(), Self::Error> {
        T::disable(self)
    }
}

impl<T: Encoder + ?Sized> Encoder for &mut T {
    fn read(&mut self) -> Result<EncoderReading, Self::Error> {
        T::read(self)
    }
}

impl<T: GripForce + ?Sized> GripForce for &mut T {
    fn read_n(&mut self) -> Result<f64, Self::Error> {
        T::read_n(self)
    }
}
