//! The driver bundle the daemon runs on.
//!
//! [`DriverSet`] is the generic form: the RT loop is monomorphised over it, so every device call
//! is static and allocation-free. [`DynDriverSet`] is the object-safe form (blanket-implemented
//! for every `DriverSet`) for code that picks the set at run time and boxes it; its errors are
//! erased into [`AnyError`], which remembers the device and the kind.
//!
//! The sets know nothing of a simulated world: the simulated set (`SimRig`) is its own world
//! and has its own methods for it; the daemon's loop steps it through a hook it is given.

use crate::error::{Error, ErrorKind, ErrorType};
use crate::traits::{Encoder, EncoderReading, GripForce, Motor};

/// A motor, an encoder and a grip sensor that belong to one rig. `Send` so the set can be moved
/// onto the RT thread; it is then used from that thread only (single owner, no locks).
pub trait DriverSet: Send {
    /// The rig's motor.
    type Motor: Motor;
    /// The wheel's encoder.
    type Encoder: Encoder;
    /// The grip-force sensor.
    type Grip: GripForce;

    /// The motor.
    fn motor(&mut self) -> &mut Self::Motor;
    /// The encoder.
    fn encoder(&mut self) -> &mut Self::Encoder;
    /// The grip-force sensor.
    fn grip(&mut self) -> &mut Self::Grip;

    /// Short name for telemetry (`status_t.driver`), for example "sim".
    fn name(&self) -> &'static str;
}

/// Which device an [`AnyError`] came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Device {
    /// The motor.
    Motor,
    /// The encoder.
    Encoder,
    /// The grip-force sensor.
    Grip,
}

impl core::fmt::Display for Device {
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        f.write_str(match self {
            Device::Motor => "motor",
            Device::Encoder => "encoder",
            Device::Grip => "grip sensor",
        })
    }
}

/// A device error with its concrete type erased.
#[derive(Debug, thiserror::Error)]
#[error("{device}: {source}")]
pub struct AnyError {
    /// The device that failed.
    pub device: Device,
    /// What kind of failure.
    pub kind: ErrorKind,
    /// The device's own error.
    pub source: Box<dyn std::error::Error + Send + Sync + 'static>,
}

impl Error for AnyError {
    fn kind(&self) -> ErrorKind {
        self.kind
    }
}

fn erase<E: Error>(device: Device) -> impl FnOnce(E) -> AnyError {
    move |e| AnyError {
        device,
        kind: e.kind(),
        source: Box::new(e),
    }
}

/// Object-safe view of a [`DriverSet`], for `Box<dyn DynDriverSet>`.
pub trait DynDriverSet: Send {
    /// [`Motor::set_torque_nm`].
    fn set_torque_nm(&mut self, wheel_torque_nm: f64) -> Result<(), AnyError>;
    /// [`Motor::enable`].
    fn enable_motor(&mut self) -> Result<(), AnyError>;
    /// [`Motor::disable`].
    fn disable_motor(&mut self) -> Result<(), AnyError>;
    /// [`Encoder::read`].
    fn read_encoder(&mut self) -> Result<EncoderReading, AnyError>;
    /// [`GripForce::read_n`].
    fn read_grip_n(&mut self) -> Result<f64, AnyError>;
    /// [`DriverSet::name`].
    fn name(&self) -> &'static str;
}

impl<S: DriverSet> DynDriverSet for S {
    fn set_torque_nm(&mut self, wheel_torque_nm: f64) -> Result<(), AnyError> {
        self.motor()
            .set_torque_nm(wheel_torque_nm)
            .map_err(erase::<<S::Motor as ErrorType>::Error>(Device::Motor))
    }
    fn enable_motor(&mut self) -> Result<(), AnyError> {
        self.motor()
            .enable()
            .map_err(erase::<<S::Motor as ErrorType>::Error>(Device::Motor))
    }
    fn disable_motor(&mut self) -> Result<(), AnyError> {
        self.motor()
            .disable()
            .map_err(erase::<<S::Motor as ErrorType>::Error>(Device::Motor))
    }
    fn read_encoder(&mut self) -> Result<EncoderReading, AnyError> {
        self.encoder()
            .read()
            .map_err(erase::<<S::Encoder as ErrorType>::Error>(Device::Encoder))
    }
    fn read_grip_n(&mut self) -> Result<f64, AnyError> {
        self.grip()
            .read_n()
            .map_err(erase::<<S::Grip as ErrorType>::Error>(Device::Grip))
    }
    fn name(&self) -> &'static str {
        DriverSet::name(self)
    }
}
