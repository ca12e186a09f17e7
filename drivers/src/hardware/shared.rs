//! What the IO thread and the device handles share: the latest sample (seqlock), the link's
//! condition and fault-event counter (atomics), the command queue to the IO thread (bounded,
//! lock-free) and its wake-up pipe.

use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};

use crossbeam_queue::ArrayQueue;

use super::link::LinkFault;
use super::slot::SeqSlot;
use super::stats::LinkCounters;

/// Commands from the handles; the IO thread numbers them (seq) as it sends them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    Enable,
    Disable,
    Current { current_ma: i32 },
}

/// Commands queued at most (a few ticks' worth: the IO thread drains it every wake-up).
pub const COMMAND_QUEUE: usize = 64;

/// The latest sample as published by the IO thread.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Latest {
    /// Encoder count unwrapped to 64 bits (raw, before calibration).
    pub raw_count: i64,
    pub grip_adc: u16,
    pub current_ma: i32,
    pub fault_bits: u16,
    pub flags: u8,
    pub sample_seq: u32,
    pub device_time_us: u32,
}

impl Latest {
    fn pack(&self) -> [u64; 3] {
        [
            self.raw_count as u64,
            u64::from(self.grip_adc)
                | u64::from(self.fault_bits) << 16
                | u64::from(self.flags) << 32,
            u64::from(self.current_ma as u32) | u64::from(self.sample_seq) << 32,
        ]
    }
}

/// Encodes a fault for an atomic (0 = none).
pub fn fault_to_word(f: Option<LinkFault>) -> u64 {
    let (code, detail): (u64, u64) = match f {
        None => (0, 0),
        Some(LinkFault::NotConnected) => (1, 0),
        Some(LinkFault::Disconnected) => (2, 0),
        Some(LinkFault::VersionMismatch { device }) => (3, u64::from(device)),
        Some(LinkFault::SampleTimeout) => (4, 0),
        Some(LinkFault::CrcErrors) => (5, 0),
        Some(LinkFault::SequenceGap { missing }) => (6, u64::from(missing)),
        Some(LinkFault::Device { bits }) => (7, u64::from(bits)),
        Some(LinkFault::Rejected { reason }) => (8, u64::from(reason)),
    };
    code << 32 | detail
}

/// Inverse of [`fault_to_word`].
pub fn word_to_fault(w: u64) -> Option<LinkFault> {
    let detail = (w & 0xFFFF_FFFF) as u32;
    Some(match w >> 32 {
        1 => LinkFault::NotConnected,
        2 => LinkFault::Disconnected,
        3 => LinkFault::VersionMismatch {
            device: detail as u16,
        },
        4 => LinkFault::SampleTimeout,
        5 => LinkFault::CrcErrors,
        6 => LinkFault::SequenceGap { missing: detail },
        7 => LinkFault::Device {
            bits: detail as u16,
        },
        8 => LinkFault::Rejected {
            reason: detail as u8,
        },
        _ => return None,
    })
}

#[derive(Debug)]
pub struct Shared {
    latest: SeqSlot<3>,
    device_time: AtomicU64,
    /// Current condition ([`fault_to_word`]).
    pub condition: AtomicU64,
    /// Fault onsets so far and the newest one.
    pub events: AtomicU64,
    pub last_event: AtomicU64,
    /// Latching device fault bits.
    pub device_bits: AtomicU64,
    pub counters: LinkCounters,
    pub commands: ArrayQueue<Command>,
    pub stop: AtomicBool,
    wake_rx: OwnedFd,
    wake_tx: OwnedFd,
}

impl Shared {
    pub fn new() -> std::io::Result<Self> {
        let mut fds = [0i32; 2];
        // SAFETY: pipe2 writes two descriptors into the array we own.
        let r = unsafe { libc::pipe2(fds.as_mut_ptr(), libc::O_NONBLOCK | libc::O_CLOEXEC) };
        if r != 0 {
            return Err(std::io::Error::last_os_error());
        }
        // SAFETY: both descriptors were just created and are owned by nobody else.
        let (wake_rx, wake_tx) =
            unsafe { (OwnedFd::from_raw_fd(fds[0]), OwnedFd::from_raw_fd(fds[1])) };
        Ok(Self {
            latest: SeqSlot::default(),
            device_time: AtomicU64::new(0),
            condition: AtomicU64::new(fault_to_word(Some(LinkFault::NotConnected))),
            events: AtomicU64::new(0),
            last_event: AtomicU64::new(0),
            device_bits: AtomicU64::new(0),
            counters: LinkCounters::default(),
            commands: ArrayQueue::new(COMMAND_QUEUE),
            stop: AtomicBool::new(false),
            wake_rx,
            wake_tx,
        })
    }

    pub fn publish(&self, l: &Latest) {
        self.device_time
            .store(u64::from(l.device_time_us), Ordering::Relaxed);
        self.latest.write(l.pack());
    }

    /// The newest sample, None before the first.
    pub fn latest(&self) -> Option<Latest> {
        let (w, version) = self.latest.read();
        (version > 0).then(|| Latest {
            raw_count: w[0] as i64,
            grip_adc: (w[1] & 0xFFFF) as u16,
            fault_bits: ((w[1] >> 16) & 0xFFFF) as u16,
            flags: ((w[1] >> 32) & 0xFF) as u8,
            current_ma: (w[2] & 0xFFFF_FFFF) as u32 as i32,
            sample_seq: (w[2] >> 32) as u32,
            device_time_us: self.device_time.load(Ordering::Relaxed) as u32,
        })
    }

    pub fn condition(&self) -> Option<LinkFault> {
        word_to_fault(self.condition.load(Ordering::Acquire))
    }

    pub fn events(&self) -> u64 {
        self.events.load(Ordering::Acquire)
    }

    pub fn last_event(&self) -> Option<LinkFault> {
        word_to_fault(self.last_event.load(Ordering::Acquire))
    }

    /// Queues a command and wakes the IO thread. `force`: replace the oldest command when full
    /// (for DISABLE, which must never be lost). Returns false when it could not be queued.
    pub fn send(&self, cmd: Command, force: bool) -> bool {
        let queued = if force {
            self.commands.force_push(cmd);
            true
        } else {
            self.commands.push(cmd).is_ok()
        };
        if !queued {
            LinkCounters::add(&self.counters.commands_dropped, 1);
        }
        self.wake();
        queued
    }

    /// Wakes the IO thread (a non-blocking one-byte write; a full pipe already means "awake").
    pub fn wake(&self) {
        let b = [1u8];
        // SAFETY: writing one byte from a live buffer to a descriptor we own.
        let _ = unsafe { libc::write(self.wake_tx.as_raw_fd(), b.as_ptr().cast(), 1) };
    }

    pub fn wake_fd(&self) -> i32 {
        self.wake_rx.as_raw_fd()
    }

    /// Empties the wake pipe.
    pub fn drain_wake(&self) {
        let mut buf = [0u8; 64];
        // SAFETY: reading into a live buffer of the given length from a descriptor we own.
        while unsafe { libc::read(self.wake_rx.as_raw_fd(), buf.as_mut_ptr().cast(), buf.len()) }
            > 0
        {}
    }
}
