//! The host's link state machine (drivers/PROTOCOL.md §6): handshake, sample timeout, sample
//! sequence gaps, CRC-error threshold, device fault bits. Pure: every call gets `now_us` (host
//! monotonic µs) and returns what to send; the IO thread does the sending.
//!
//! Two kinds of trouble come out of it:
//! - a **condition** ([`Link::condition`]) holds while it lasts (not connected, no samples, CRC
//!   errors over the threshold, incompatible device);
//! - an **event** counter ([`Link::fault_events`]) moves at the onset of every fault (including
//!   one-shot faults such as a sequence gap), so that a reader polling at its own pace cannot
//!   miss a fault that came and went between two reads.

use std::collections::VecDeque;

use crate::error::ErrorKind;

use super::frame::FrameError;
use super::message::{DeviceMsg, HostMsg, PROTOCOL_VERSION, Sample, fault_bits};

/// Host-side link limits.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkConfig {
    /// HELLO is repeated this often until a matching HELLO_REPLY arrives, µs.
    pub hello_interval_us: u64,
    /// No SAMPLE for this long once up → [`LinkFault::SampleTimeout`], µs.
    pub sample_timeout_us: u64,
    /// Window of the CRC-error threshold, µs.
    pub crc_window_us: u64,
    /// More than this many bad frames within the window → [`LinkFault::CrcErrors`].
    pub crc_max_in_window: u32,
    /// More than this many samples missing in one gap → [`LinkFault::SequenceGap`].
    pub max_sample_gap: u32,
}

impl Default for LinkConfig {
    fn default() -> Self {
        Self {
            hello_interval_us: 100_000,
            sample_timeout_us: 50_000,
            crc_window_us: 1_000_000,
            crc_max_in_window: 10,
            max_sample_gap: 2,
        }
    }
}

/// What is wrong with the link, device-independently mapped to an [`ErrorKind`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
pub enum LinkFault {
    /// The port is closed or the handshake has not completed.
    #[error("bridge not connected (port closed or handshake pending)")]
    NotConnected,
    /// The port went away (unplugged, read error); it is reopened by name.
    #[error("bridge disconnected")]
    Disconnected,
    /// The device speaks another protocol version: refused for good.
    #[error("bridge speaks protocol version {device}, host speaks {PROTOCOL_VERSION}")]
    VersionMismatch {
        /// The device's version.
        device: u16,
    },
    /// No SAMPLE within the link's sample timeout.
    #[error("no sample from the bridge within the timeout")]
    SampleTimeout,
    /// More CRC errors in the window than the link tolerates.
    #[error("CRC errors on the bridge link over the threshold")]
    CrcErrors,
    /// More samples lost at once than the link tolerates.
    #[error("{missing} samples missing in the bridge's sequence")]
    SequenceGap {
        /// Samples lost before the last one received.
        missing: u32,
    },
    /// The device reports a latching fault.
    #[error("bridge reports fault bits {bits:#06x}")]
    Device {
        /// Its fault bits ([`super::message::fault_bits`]).
        bits: u16,
    },
    /// The device sent a REJECT.
    #[error("bridge refused a command (reason {reason})")]
    Rejected {
        /// The reason code ([`super::message::reject_reason`]).
        reason: u8,
    },
}

impl LinkFault {
    /// The device-independent kind the daemon's fault logic acts on.
    pub fn kind(&self) -> ErrorKind {
        match self {
            LinkFault::NotConnected | LinkFault::Disconnected => ErrorKind::Disconnected,
            LinkFault::SampleTimeout => ErrorKind::Timeout,
            LinkFault::VersionMismatch { .. }
            | LinkFault::CrcErrors
            | LinkFault::SequenceGap { .. }
            | LinkFault::Rejected { .. } => ErrorKind::Other,
            LinkFault::Device { .. } => ErrorKind::Fault,
        }
    }
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Phase {
    Closed,
    Handshaking {
        nonce: u32,
        last_hello_us: Option<u64>,
    },
    Up {
        last_sample_us: u64,
        last_seq: Option<u32>,
    },
    Incompatible {
        device: u16,
    },
}

/// What a received message meant.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Received {
    /// The handshake completed: send CONFIG now.
    HandshakeDone {
        /// HELLO_REPLY's sample period, µs.
        sample_period_us: u32,
        /// HELLO_REPLY's largest current limit, mA.
        max_current_ma: u32,
        /// HELLO_REPLY's firmware build number.
        firmware: u32,
    },
    /// A sample to publish; `missing` samples were lost before it.
    Sample {
        /// The sample.
        sample: Sample,
        /// Samples lost between the previous one and this one.
        missing: u32,
    },
    /// Nothing to do (stray reply, fault report already folded into the state, ...).
    Nothing,
}

/// The link state machine.
#[derive(Debug, Clone)]
pub struct Link {
    cfg: LinkConfig,
    phase: Phase,
    crc_times_us: VecDeque<u64>,
    crc_over: bool,
    timed_out: bool,
    device_bits: u16,
    events: u64,
    last_event: Option<LinkFault>,
    nonce: u32,
}

impl Link {
    /// A closed link (no port yet) supervised by `cfg`.
    pub fn new(cfg: LinkConfig) -> Self {
        Self {
            crc_times_us: VecDeque::with_capacity(cfg.crc_max_in_window as usize + 1),
            cfg,
            phase: Phase::Closed,
            crc_over: false,
            timed_out: false,
            device_bits: 0,
            events: 0,
            last_event: None,
            nonce: 0x4853_4300,
        }
    }

    /// The supervision settings.
    pub fn config(&self) -> &LinkConfig {
        &self.cfg
    }

    fn event(&mut self, f: LinkFault) {
        self.events += 1;
        self.last_event = Some(f);
    }

    /// The port was (re)opened: start a handshake with a fresh nonce.
    pub fn connected(&mut self) {
        self.nonce = self.nonce.wrapping_add(1);
        self.phase = Phase::Handshaking {
            nonce: self.nonce,
            last_hello_us: None,
        };
        self.timed_out = false;
        self.crc_over = false;
        self.crc_times_us.clear();
        self.device_bits = 0;
    }

    /// The port failed or closed.
    pub fn disconnected(&mut self) {
        let was_open = self.phase != Phase::Closed;
        self.phase = Phase::Closed;
        if was_open {
            self.event(LinkFault::Disconnected);
        }
    }

    /// Whether the handshake is done and samples flow (or are expected to).
    pub fn is_up(&self) -> bool {
        matches!(self.phase, Phase::Up { .. })
    }

    /// Time has passed: returns a HELLO to send when one is due; detects the sample timeout and
    /// the end of a CRC burst.
    pub fn poll(&mut self, now_us: u64) -> Option<HostMsg> {
        self.expire_crc(now_us);
        match &mut self.phase {
            Phase::Handshaking {
                nonce,
                last_hello_us,
            } => {
                let due = last_hello_us
                    .is_none_or(|t| now_us.saturating_sub(t) >= self.cfg.hello_interval_us);
                if due {
                    *last_hello_us = Some(now_us);
                    return Some(HostMsg::Hello {
                        version: PROTOCOL_VERSION,
                        nonce: *nonce,
                    });
                }
            }
            Phase::Up { last_sample_us, .. } => {
                let late = now_us.saturating_sub(*last_sample_us) > self.cfg.sample_timeout_us;
                if late && !self.timed_out {
                    self.timed_out = true;
                    self.event(LinkFault::SampleTimeout);
                }
            }
            Phase::Closed | Phase::Incompatible { .. } => {}
        }
        None
    }

    fn expire_crc(&mut self, now_us: u64) {
        while let Some(&t) = self.crc_times_us.front() {
            if now_us.saturating_sub(t) > self.cfg.crc_window_us {
                self.crc_times_us.pop_front();
            } else {
                break;
            }
        }
        if self.crc_over && self.crc_times_us.len() as u64 <= u64::from(self.cfg.crc_max_in_window)
        {
            self.crc_over = false;
        }
    }

    /// A frame was dropped (CRC mismatch, bad COBS, bad length, unknown type): all count
    /// against the threshold, since each is a frame the device sent and we lost.
    pub fn frame_error(&mut self, _err: &FrameError, now_us: u64) {
        self.crc_times_us.push_back(now_us);
        self.expire_crc(now_us);
        let over = self.crc_times_us.len() as u64 > u64::from(self.cfg.crc_max_in_window);
        if over && !self.crc_over {
            self.crc_over = true;
            self.event(LinkFault::CrcErrors);
        }
        // Bounded memory: only the newest max+1 timestamps matter for the threshold.
        while self.crc_times_us.len() > self.cfg.crc_max_in_window as usize + 1 {
            self.crc_times_us.pop_front();
        }
    }

    /// A message arrived intact.
    pub fn received(&mut self, msg: &DeviceMsg, now_us: u64) -> Received {
        match (*msg, self.phase) {
            (
                DeviceMsg::HelloReply {
                    version,
                    nonce,
                    firmware,
                    sample_period_us,
                    max_current_ma,
                },
                Phase::Handshaking { nonce: want, .. },
            ) if nonce == want => {
                if version != PROTOCOL_VERSION {
                    self.phase = Phase::Incompatible { device: version };
                    self.event(LinkFault::VersionMismatch { device: version });
                    return Received::Nothing;
                }
                self.phase = Phase::Up {
                    last_sample_us: now_us,
                    last_seq: None,
                };
                Received::HandshakeDone {
                    sample_period_us,
                    max_current_ma,
                    firmware,
                }
            }
            (DeviceMsg::Sample(s), Phase::Up { last_seq, .. }) => {
                let missing = match last_seq {
                    Some(prev) => s.sample_seq.wrapping_sub(prev).wrapping_sub(1),
                    None => 0,
                };
                self.phase = Phase::Up {
                    last_sample_us: now_us,
                    last_seq: Some(s.sample_seq),
                };
                self.timed_out = false;
                if missing > self.cfg.max_sample_gap {
                    self.event(LinkFault::SequenceGap { missing });
                }
                self.device_bits_seen(s.fault_bits);
                Received::Sample { sample: s, missing }
            }
            (DeviceMsg::Fault { fault_bits, .. }, Phase::Up { .. }) => {
                self.device_bits_seen(fault_bits);
                Received::Nothing
            }
            (DeviceMsg::Reject { reason, .. }, Phase::Up { .. }) => {
                self.event(LinkFault::Rejected { reason });
                Received::Nothing
            }
            // Before the handshake (or from an incompatible device) nothing is trusted.
            _ => Received::Nothing,
        }
    }

    fn device_bits_seen(&mut self, bits: u16) {
        let latching = bits & fault_bits::LATCHING;
        let new = latching & !self.device_bits;
        self.device_bits = latching;
        if new != 0 {
            self.event(LinkFault::Device { bits: latching });
        }
    }

    /// The fault that holds now, if any (device fault bits are reported separately, per
    /// device, by [`Link::device_bits`]).
    pub fn condition(&self) -> Option<LinkFault> {
        match self.phase {
            Phase::Closed | Phase::Handshaking { .. } => Some(LinkFault::NotConnected),
            Phase::Incompatible { device } => Some(LinkFault::VersionMismatch { device }),
            Phase::Up { .. } if self.timed_out => Some(LinkFault::SampleTimeout),
            Phase::Up { .. } if self.crc_over => Some(LinkFault::CrcErrors),
            Phase::Up { .. } => None,
        }
    }

    /// Latching device fault bits from the newest sample or fault report.
    pub fn device_bits(&self) -> u16 {
        self.device_bits
    }

    /// Number of fault onsets so far (see the module doc).
    pub fn fault_events(&self) -> u64 {
        self.events
    }

    /// The newest fault onset.
    pub fn last_event(&self) -> Option<LinkFault> {
        self.last_event
    }
}
