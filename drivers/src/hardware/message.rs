//! The bridge protocol's messages and their packet layout (drivers/PROTOCOL.md §3–§5).
//!
//! A packet is `type: u8`, the payload (fixed length per type, little endian), then the
//! CRC-16/CCITT-FALSE of type and payload, little endian. Framing (COBS + 0x00) is in
//! `frame.rs`; this module only maps packets to messages and back, without any IO.

use thiserror::Error;

use super::crc::crc16_ccitt_false;

/// The protocol version this host speaks (HELLO / HELLO_REPLY).
pub const PROTOCOL_VERSION: u16 = 1;
/// Longest packet (type + payload + CRC) either side may send, bytes.
pub const MAX_PACKET: usize = 64;

/// Device fault bits (SAMPLE.fault_bits, FAULT.fault_bits).
pub mod fault_bits {
    /// No valid MOTOR_CURRENT within the watchdog timeout while enabled.
    pub const WATCHDOG: u16 = 1 << 0;
    /// Measured current above the configured limit (amplifier trip).
    pub const OVERCURRENT: u16 = 1 << 1;
    /// Encoder signal lost (A/B error, index missing).
    pub const ENCODER: u16 = 1 << 2;
    /// Grip ADC saturated or disconnected.
    pub const GRIP: u16 = 1 << 3;
    /// Amplifier reported a fault (over-temperature, under-voltage, ...).
    pub const AMPLIFIER: u16 = 1 << 4;
    /// The device received frames with bad CRC (informational, not latched).
    pub const RX_CRC: u16 = 1 << 5;
    /// Faults that stop torque and stay latched until ENABLE.
    pub const LATCHING: u16 = WATCHDOG | OVERCURRENT | ENCODER | AMPLIFIER;
}

/// SAMPLE.flags bits.
pub mod sample_flags {
    /// The amplifier is enabled.
    pub const ENABLED: u8 = 1 << 0;
    /// A CONFIG has been applied since the last reset.
    pub const CONFIGURED: u8 = 1 << 1;
}

/// REJECT.reason codes.
pub mod reject_reason {
    /// ENABLE before any CONFIG.
    pub const NOT_CONFIGURED: u8 = 1;
    /// ENABLE while the cause of a latching fault is still present.
    pub const FAULT_ACTIVE: u8 = 2;
    /// A CONFIG value outside its range (nothing changed).
    pub const OUT_OF_RANGE: u8 = 3;
    /// A command before the handshake (listed in PROTOCOL.md §3; §5.1 has a device ignore such
    /// commands rather than reject them).
    pub const NO_HANDSHAKE: u8 = 4;
    /// CONFIG while enabled.
    pub const BUSY: u8 = 5;
}

/// Host → device.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum HostMsg {
    /// 0x01: start (or restart) the handshake; the device answers HELLO_REPLY.
    Hello {
        /// The host's protocol version ([`PROTOCOL_VERSION`]).
        version: u16,
        /// Chosen per handshake; the reply echoes it, so a stale reply is recognised.
        nonce: u32,
    },
    /// 0x02: limits and watchdog. Only accepted while disabled.
    Config {
        /// The command number (PROTOCOL.md §3: +1 per host command, wrapping).
        seq: u32,
        /// Current limit, mA (at most the device's `max_current_ma`).
        current_limit_ma: u32,
        /// Command watchdog, ms, 1..=1000.
        watchdog_ms: u16,
        /// Sample period, µs, 250..=4000.
        sample_period_us: u32,
    },
    /// 0x03: enable the amplifier at zero current; clears latched faults whose cause is gone.
    Enable {
        /// The command number (PROTOCOL.md §3: +1 per host command, wrapping).
        seq: u32,
    },
    /// 0x04: disable the amplifier (current 0). Always accepted.
    Disable {
        /// The command number (PROTOCOL.md §3: +1 per host command, wrapping).
        seq: u32,
    },
    /// 0x05: motor current set-point, mA (signed: positive = the device's positive direction).
    MotorCurrent {
        /// The command number (PROTOCOL.md §3: +1 per host command, wrapping).
        seq: u32,
        /// The set-point, mA (clamped by the device to ±`current_limit_ma`).
        current_ma: i32,
    },
    /// 0x06: keeps the link measured while no current is commanded; no other effect.
    Heartbeat {
        /// The command number (PROTOCOL.md §3: +1 per host command, wrapping).
        seq: u32,
    },
}

/// Device → host.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DeviceMsg {
    /// 0x81: answer to HELLO.
    HelloReply {
        /// The device's protocol version (the host refuses any other than its own).
        version: u16,
        /// The HELLO's nonce, unchanged.
        nonce: u32,
        /// Free-form firmware build number (logged).
        firmware: u32,
        /// The device's sample period now, µs.
        sample_period_us: u32,
        /// The largest current limit the amplifier accepts, mA.
        max_current_ma: u32,
    },
    /// 0x82: one sample per device loop period.
    Sample(Sample),
    /// 0x83: sent once when a latching fault starts.
    Fault {
        /// Device clock when the fault started, µs since reset (wrapping).
        device_time_us: u32,
        /// Active and latched fault bits ([`fault_bits`]).
        fault_bits: u16,
        /// seq of the last host command the device processed.
        last_seq: u32,
    },
    /// 0x84: a command that was received intact but refused.
    Reject {
        /// The refused command's seq.
        seq: u32,
        /// Why ([`reject_reason`]).
        reason: u8,
    },
}

/// The periodic sample (SAMPLE, 0x82).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Sample {
    /// +1 per sample since reset (wrapping); a jump is a lost sample.
    pub sample_seq: u32,
    /// Device clock, µs since reset (wrapping).
    pub device_time_us: u32,
    /// Raw encoder count (wrapping, quadrature counts).
    pub encoder_count: i32,
    /// Raw grip-force ADC value.
    pub grip_adc: u16,
    /// Measured motor current, mA.
    pub current_ma: i32,
    /// Active and latched fault bits ([`fault_bits`]).
    pub fault_bits: u16,
    /// [`sample_flags`].
    pub flags: u8,
    /// seq of the last host command the device processed.
    pub last_seq: u32,
}

/// A packet that is not a valid message.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Error)]
pub enum DecodeError {
    /// Fewer bytes than a type and a CRC (the length).
    #[error("packet of {0} bytes is too short")]
    TooShort(usize),
    /// The CRC does not match: damaged on the wire.
    #[error("CRC mismatch (got {got:#06x}, computed {computed:#06x})")]
    Crc {
        /// The CRC in the packet.
        got: u16,
        /// The CRC of its type and payload.
        computed: u16,
    },
    /// A type byte this side does not know (the byte).
    #[error("unknown message type {0:#04x}")]
    UnknownType(u8),
    /// A known type with the wrong payload length.
    #[error("message type {ty:#04x} needs {want} payload bytes, got {got}")]
    Length {
        /// The type byte.
        ty: u8,
        /// The type's payload length.
        want: usize,
        /// The packet's payload length.
        got: usize,
    },
}

impl DecodeError {
    /// Whether the packet was damaged on the wire (as opposed to well-formed but unknown).
    pub fn is_crc(&self) -> bool {
        matches!(self, DecodeError::Crc { .. })
    }
}

/// Little-endian payload writer.
struct Put<'a>(&'a mut Vec<u8>);
impl Put<'_> {
    fn u8(&mut self, v: u8) -> &mut Self {
        self.0.push(v);
        self
    }
    fn u16(&mut self, v: u16) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn u32(&mut self, v: u32) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
    fn i32(&mut self, v: i32) -> &mut Self {
        self.0.extend_from_slice(&v.to_le_bytes());
        self
    }
}

/// Little-endian payload reader over a payload whose length was already checked.
struct Get<'a>(&'a [u8]);
impl Get<'_> {
    fn take<const N: usize>(&mut self) -> [u8; N] {
        let mut a = [0u8; N];
        let n = N.min(self.0.len());
        a[..n].copy_from_slice(&self.0[..n]);
        self.0 = &self.0[n..];
        a
    }
    fn u8(&mut self) -> u8 {
        self.take::<1>()[0]
    }
    fn u16(&mut self) -> u16 {
        u16::from_le_bytes(self.take())
    }
    fn u32(&mut self) -> u32 {
        u32::from_le_bytes(self.take())
    }
    fn i32(&mut self) -> i32 {
        i32::from_le_bytes(self.take())
    }
}

/// Payload length of each message type, or None for an unknown type.
pub fn payload_len(ty: u8) -> Option<usize> {
    Some(match ty {
        0x01 => 6,
        0x02 => 14,
        0x03 | 0x04 | 0x06 => 4,
        0x05 => 8,
        0x81 => 18,
        0x82 => 27,
        0x83 => 10,
        0x84 => 5,
        _ => return None,
    })
}

fn finish(out: &mut Vec<u8>, start: usize) {
    let crc = crc16_ccitt_false(&out[start..]);
    out.extend_from_slice(&crc.to_le_bytes());
}

/// Splits a packet into (type, payload) after checking the CRC and the length.
fn open(packet: &[u8]) -> Result<(u8, &[u8]), DecodeError> {
    if packet.len() < 3 {
        return Err(DecodeError::TooShort(packet.len()));
    }
    let (body, crc) = packet.split_at(packet.len() - 2);
    let got = u16::from_le_bytes([crc[0], crc[1]]);
    let computed = crc16_ccitt_false(body);
    if got != computed {
        return Err(DecodeError::Crc { got, computed });
    }
    let ty = body[0];
    let payload = &body[1..];
    let want = payload_len(ty).ok_or(DecodeError::UnknownType(ty))?;
    if payload.len() != want {
        return Err(DecodeError::Length {
            ty,
            want,
            got: payload.len(),
        });
    }
    Ok((ty, payload))
}

impl HostMsg {
    /// The seq a command carries (HELLO has none).
    pub fn seq(&self) -> Option<u32> {
        match *self {
            HostMsg::Hello { .. } => None,
            HostMsg::Config { seq, .. }
            | HostMsg::Enable { seq }
            | HostMsg::Disable { seq }
            | HostMsg::MotorCurrent { seq, .. }
            | HostMsg::Heartbeat { seq } => Some(seq),
        }
    }

    /// Appends the packet (type, payload, CRC) to `out`.
    pub fn encode_into(&self, out: &mut Vec<u8>) {
        let start = out.len();
        let mut p = Put(out);
        match *self {
            HostMsg::Hello { version, nonce } => {
                p.u8(0x01).u16(version).u32(nonce);
            }
            HostMsg::Config {
                seq,
                current_limit_ma,
                watchdog_ms,
                sample_period_us,
            } => {
                p.u8(0x02)
                    .u32(seq)
                    .u32(current_limit_ma)
                    .u16(watchdog_ms)
                    .u32(sample_period_us);
            }
            HostMsg::Enable { seq } => {
                p.u8(0x03).u32(seq);
            }
            HostMsg::Disable { seq } => {
                p.u8(0x04).u32(seq);
            }
            HostMsg::MotorCurrent { seq, current_ma } => {
                p.u8(0x05).u32(seq).i32(current_ma);
            }
            HostMsg::Heartbeat { seq } => {
                p.u8(0x06).u32(seq);
            }
        }
        finish(out, start);
    }

    /// Parses a packet (CRC included).
    pub fn decode(packet: &[u8]) -> Result<Self, DecodeError> {
        let (ty, payload) = open(packet)?;
        let mut g = Get(payload);
        Ok(match ty {
            0x01 => HostMsg::Hello {
                version: g.u16(),
                nonce: g.u32(),
            },
            0x02 => HostMsg::Config {
                seq: g.u32(),
                current_limit_ma: g.u32(),
                watchdog_ms: g.u16(),
                sample_period_us: g.u32(),
            },
            0x03 => HostMsg::Enable { seq: g.u32() },
            0x04 => HostMsg::Disable { seq: g.u32() },
            0x05 => HostMsg::MotorCurrent {
                seq: g.u32(),
                current_ma: g.i32(),
            },
            0x06 => HostMsg::Heartbeat { seq: g.u32() },
            other => return Err(DecodeError::UnknownType(other)),
        })
    }
}

impl DeviceMsg {
    /// Appends the packet (type, payload, CRC) to `out`.
    pub fn encode_into(&self, out: &mut Vec<u8>) {
        let start = out.len();
        let mut p = Put(out);
        match *self {
            DeviceMsg::HelloReply {
                version,
                nonce,
                firmware,
                sample_period_us,
                max_current_ma,
            } => {
                p.u8(0x81)
                    .u16(version)
                    .u32(nonce)
                    .u32(firmware)
                    .u32(sample_period_us)
                    .u32(max_current_ma);
            }
            DeviceMsg::Sample(s) => {
                p.u8(0x82)
                    .u32(s.sample_seq)
                    .u32(s.device_time_us)
                    .i32(s.encoder_count)
                    .u16(s.grip_adc)
                    .i32(s.current_ma)
                    .u16(s.fault_bits)
                    .u8(s.flags)
                    .u32(s.last_seq)
                    .u16(0); // reserved, must be 0
            }
            DeviceMsg::Fault {
                device_time_us,
                fault_bits,
                last_seq,
            } => {
                p.u8(0x83).u32(device_time_us).u16(fault_bits).u32(last_seq);
            }
            DeviceMsg::Reject { seq, reason } => {
                p.u8(0x84).u32(seq).u8(reason);
            }
        }
        finish(out, start);
    }

    /// Parses a packet (CRC included).
    pub fn decode(packet: &[u8]) -> Result<Self, DecodeError> {
        let (ty, payload) = open(packet)?;
        let mut g = Get(payload);
        Ok(match ty {
            0x81 => DeviceMsg::HelloReply {
                version: g.u16(),
                nonce: g.u32(),
                firmware: g.u32(),
                sample_period_us: g.u32(),
                max_current_ma: g.u32(),
            },
            0x82 => DeviceMsg::Sample(Sample {
                sample_seq: g.u32(),
                device_time_us: g.u32(),
                encoder_count: g.i32(),
                grip_adc: g.u16(),
                current_ma: g.i32(),
                fault_bits: g.u16(),
                flags: g.u8(),
                last_seq: g.u32(),
            }),
            0x83 => DeviceMsg::Fault {
                device_time_us: g.u32(),
                fault_bits: g.u16(),
                last_seq: g.u32(),
            },
            0x84 => DeviceMsg::Reject {
                seq: g.u32(),
                reason: g.u8(),
            },
            other => return Err(DecodeError::UnknownType(other)),
        })
    }
}
