//! Framing on the byte stream: each packet is COBS-coded and followed by one 0x00. The
//! [`Deframer`] takes bytes as they come (any chunking) and yields decoded messages or the reason
//! a frame was dropped; after garbage it resynchronises at the next 0x00. Sans-IO.

use super::cobs::{self, CobsError};
use super::message::{DecodeError, DeviceMsg, HostMsg, MAX_PACKET};

/// Longest COBS block accepted before the delimiter (one code byte per 254 data bytes + 1).
pub const MAX_BLOCK: usize = MAX_PACKET + MAX_PACKET / 254 + 1;

/// Appends a complete frame (COBS block and delimiter) for a host message.
pub fn encode_host(msg: &HostMsg, out: &mut Vec<u8>) {
    let mut packet = Vec::with_capacity(MAX_PACKET);
    msg.encode_into(&mut packet);
    cobs::encode_into(&packet, out);
    out.push(0);
}

/// Appends a complete frame for a device message.
pub fn encode_device(msg: &DeviceMsg, out: &mut Vec<u8>) {
    let mut packet = Vec::with_capacity(MAX_PACKET);
    msg.encode_into(&mut packet);
    cobs::encode_into(&packet, out);
    out.push(0);
}

/// Why a frame was dropped.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum FrameError {
    /// More than [`MAX_BLOCK`] bytes without a delimiter: dropped up to the next 0x00.
    #[error("frame longer than {MAX_BLOCK} bytes")]
    Overlong,
    /// The block is not valid COBS.
    #[error(transparent)]
    Cobs(#[from] CobsError),
    /// The packet is not a valid message (CRC, type, length).
    #[error(transparent)]
    Decode(#[from] DecodeError),
}

impl FrameError {
    /// A CRC mismatch (the link's CRC error counter); everything else is a framing error.
    pub fn is_crc(&self) -> bool {
        matches!(self, FrameError::Decode(d) if d.is_crc())
    }
}

/// Byte-stream reassembler for one direction.
#[derive(Debug, Default)]
pub struct Deframer {
    block: Vec<u8>,
    packet: Vec<u8>,
    /// In an overlong frame: drop bytes up to the next delimiter.
    skipping: bool,
}

impl Deframer {
    /// An empty deframer, its buffers preallocated to the largest frame.
    pub fn new() -> Self {
        Self {
            block: Vec::with_capacity(MAX_BLOCK),
            packet: Vec::with_capacity(MAX_PACKET),
            skipping: false,
        }
    }

    /// Feeds bytes; calls `on_packet` with each complete packet (CRC still included, not yet
    /// checked) or the framing error of a dropped frame. Empty frames (two 0x00 in a row) are
    /// ignored: a sender may send a lone 0x00 to flush a receiver's partial frame.
    pub fn push(&mut self, bytes: &[u8], mut on_packet: impl FnMut(Result<&[u8], FrameError>)) {
        for &b in bytes {
            if b != 0 {
                if self.skipping {
                    continue;
                }
                if self.block.len() == MAX_BLOCK {
                    self.skipping = true;
                    self.block.clear();
                    on_packet(Err(FrameError::Overlong));
                    continue;
                }
                self.block.push(b);
                continue;
            }
            if self.skipping {
                self.skipping = false;
                continue;
            }
            if self.block.is_empty() {
                continue;
            }
            let r = cobs::decode_into(&self.block, &mut self.packet, MAX_PACKET);
            self.block.clear();
            match r {
                Ok(()) => on_packet(Ok(&self.packet)),
                Err(e) => on_packet(Err(e.into())),
            }
        }
    }

    /// Feeds bytes and decodes device messages (the host side).
    pub fn push_device(
        &mut self,
        bytes: &[u8],
        mut on_msg: impl FnMut(Result<DeviceMsg, FrameError>),
    ) {
        self.push(bytes, |r| {
            on_msg(r.and_then(|p| DeviceMsg::decode(p).map_err(FrameError::from)))
        });
    }

    /// Feeds bytes and decodes host messages (the device side).
    pub fn push_host(&mut self, bytes: &[u8], mut on_msg: impl FnMut(Result<HostMsg, FrameError>)) {
        self.push(bytes, |r| {
            on_msg(r.and_then(|p| HostMsg::decode(p).map_err(FrameError::from)))
        });
    }
}
