//! The driver set of a hardware session's replay: each tick's encoder reading and grip force
//! as the recorded HSC_WHEEL_STATE of that tick says (the motor's answer is the recorded wheel
//! state; torque commands are accepted and not used). A tick without a recorded sample reads
//! as a missed sample (timeout), as the hardware set reports one.

use hsc_drivers::{
    DriverSet, Encoder, EncoderReading, Error, ErrorKind, ErrorType, GripForce, Motor,
};

/// No recorded sample for this tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("no recorded sample for this tick")]
pub struct NoSample;

impl Error for NoSample {
    fn kind(&self) -> ErrorKind {
        ErrorKind::Timeout
    }
}

/// The recorded samples, one tick at a time ([`PlaybackSet::set`]).
#[derive(Debug, Default)]
pub struct PlaybackSet {
    motor: PlayMotor,
    encoder: PlayEncoder,
    grip: PlayGrip,
}

impl PlaybackSet {
    /// The next tick's samples (None: missed).
    pub fn set(&mut self, encoder: Option<EncoderReading>, grip_n: Option<f64>) {
        self.encoder.0 = encoder;
        self.grip.0 = grip_n;
    }
}

/// The motor: accepts every torque command and does nothing with it.
#[derive(Debug, Default)]
pub struct PlayMotor;
/// The encoder: this tick's recorded reading, or a missed sample.
#[derive(Debug, Default)]
pub struct PlayEncoder(Option<EncoderReading>);
/// The grip sensor: this tick's recorded force (N), or a missed sample.
#[derive(Debug, Default)]
pub struct PlayGrip(Option<f64>);

impl ErrorType for PlayMotor {
    type Error = NoSample;
}
impl ErrorType for PlayEncoder {
    type Error = NoSample;
}
impl ErrorType for PlayGrip {
    type Error = NoSample;
}

impl Motor for PlayMotor {
    fn set_torque_nm(&mut self, _wheel_torque_nm: f64) -> Result<(), NoSample> {
        Ok(())
    }
    fn enable(&mut self) -> Result<(), NoSample> {
        Ok(())
    }
    fn disable(&mut self) -> Result<(), NoSample> {
        Ok(())
    }
}

impl Encoder for PlayEncoder {
    fn read(&mut self) -> Result<EncoderReading, NoSample> {
        self.0.ok_or(NoSample)
    }
}

impl GripForce for PlayGrip {
    fn read_n(&mut self) -> Result<f64, NoSample> {
        self.0.ok_or(NoSample)
    }
}

impl DriverSet for PlaybackSet {
    type Motor = PlayMotor;
    type Encoder = PlayEncoder;
    type Grip = PlayGrip;

    fn motor(&mut self) -> &mut PlayMotor {
        &mut self.motor
    }
    fn encoder(&mut self) -> &mut PlayEncoder {
        &mut self.encoder
    }
    fn grip(&mut self) -> &mut PlayGrip {
        &mut self.grip
    }
    /// As the hardware set calls itself (`status_t.driver`).
    fn name(&self) -> &'static str {
        "hardware"
    }
}
