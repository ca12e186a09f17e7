//! The hardware driver set: a serial bridge to the rig's microcontroller (drivers/PROTOCOL.md).
//!
//! Pure, sans-IO layers (unit- and property-tested):
//! - [`crc`]: CRC-16/CCITT-FALSE; [`cobs`]: COBS stuffing;
//! - [`message`]: host and device messages, packet layout, encode/decode;
//! - [`frame`]: COBS + 0x00 framing and the resynchronising [`frame::Deframer`];
//! - [`link`]: the host's link state machine (handshake, timeouts, gaps, CRC threshold);
//! - [`stats`]: round-trip tracking and link counters;
//! - [`calibration`]: the calibration file (every unit and scale).
//!
//! The thin layers around them:
//! - [`slot`] and [`shared`]: the lock-free latest-sample slot and command queue;
//! - [`io`]: the IO thread, the only code that touches the port;
//! - [`driver`]: [`HardwareSet`] and the handles [`HwMotor`], [`HwEncoder`], [`HwGrip`].

pub mod calibration;
pub mod cobs;
pub mod crc;
pub mod driver;
pub mod frame;
pub mod io;
pub mod link;
pub mod message;
pub mod shared;
pub mod slot;
pub mod stats;

pub use calibration::{CalibrationError, EncoderCal, GripAdcCal, HardwareCalibration, MotorCal};
pub use driver::{
    HardwareConfig, HardwareSet, HwEncoder, HwError, HwGrip, HwMotor, LinkStatsHandle,
};
pub use link::{Link, LinkConfig, LinkFault};
pub use message::{DeviceMsg, HostMsg, PROTOCOL_VERSION, Sample};
pub use stats::LinkStats;
