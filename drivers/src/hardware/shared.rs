//! What the IO thread and the device handles share: the latest sample (seqlock), the link's
//! condition and fault-event counter (atomics), the command queue to the IO thread and its
//! wake-up pipe.
//!
//! The command queue is a wait-free single-producer single-consumer ring (`rtrb`), not an MPMC
//! `ArrayQueue`: the producer is the motor handle on hscd's loop thread (SCHED_FIFO with
//! `--realtime`), the consumer this crate's IO thread (SCHED_OTHER). An `ArrayQueue::push` can
//! wait for a pop that was preempted half-way, and a FIFO thread waiting on its own CPU for a
//! SCHED_OTHER one is a priority inversion (hscd's input queues showed 100–220 ms ticks from
//! exactly that, RELIABILITY.md finding 3). Each end sits in its own mutex only to make the
//! sharing sound — one thread uses each end — and the handles' end is taken with `try_lock`
//! only, so sending never waits. A DISABLE must never be lost: when it finds the ring full (or
//! its end held) it sets [`Shared::send_disable`]'s flag instead, which the IO thread serves
//! before anything queued.

use std::os::fd::{AsRawFd, FromRawFd, OwnedFd};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::{Mutex, PoisonError, TryLockError};

use rtrb::{Consumer, Producer, RingBuffer};

use super::link::LinkFault;
use super::slot::SeqSlot;
use super::stats::LinkCounters;

/// Commands from the handles; the IO thread numbers them (seq) as it sends them.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Command {
    /// ENABLE the amplifier (at zero current).
    Enable,
    /// DISABLE the amplifier (current 0 at once).
    Disable,
    /// MOTOR_CURRENT.
    Current {
        /// The set-point, mA, already converted from torque by the calibration.
        current_ma: i32,
    },
}

/// Commands queued at most (a few ticks' worth: the IO thread drains it every wake-up).
pub const COMMAND_QUEUE: usize = 64;

/// The latest sample as published by the IO thread.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Latest {
    /// Encoder count unwrapped to 64 bits (raw, before calibration).
    pub raw_count: i64,
    /// As [`super::Sample::grip_adc`].
    pub grip_adc: u16,
    /// As [`super::Sample::current_ma`].
    pub current_ma: i32,
    /// As [`super::Sample::fault_bits`].
    pub fault_bits: u16,
    /// As [`super::Sample::flags`].
    pub flags: u8,
    /// As [`super::Sample::sample_seq`].
    pub sample_seq: u32,
    /// As [`super::Sample::device_time_us`].
    pub device_time_us: u32,
}

impl Latest {
    fn pack(&self) -> [u64; 4] {
        [
            self.raw_count as u64,
            u64::from(self.grip_adc)
                | u64::from(self.fault_bits) << 16
                | u64::from(self.flags) << 32,
            u64::from(self.current_ma as u32) | u64::from(self.sample_seq) << 32,
            u64::from(self.device_time_us),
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

/// The state the IO thread and the device handles share (one per hardware set, in an `Arc`).
#[derive(Debug)]
pub struct Shared {
    /// The newest sample; the device time is inside the seqlock too, so that a reader pairing
    /// it with the count (hsc-calibrate's torque-step fit) never gets the next sample's time.
    latest: SeqSlot<4>,
    /// Current condition ([`fault_to_word`]).
    pub condition: AtomicU64,
    /// Fault onsets so far and the newest one.
    pub events: AtomicU64,
    /// The newest fault onset ([`fault_to_word`]).
    pub last_event: AtomicU64,
    /// Latching device fault bits.
    pub device_bits: AtomicU64,
    /// The link statistics, written by the IO thread.
    pub counters: LinkCounters,
    /// The handles' end of the command ring (`try_lock` only: sending never waits).
    commands_tx: Mutex<Producer<Command>>,
    /// The IO thread's end.
    commands_rx: Mutex<Consumer<Command>>,
    /// A DISABLE that could not be queued: served before the queue, which it voids.
    disable_pending: AtomicBool,
    /// Set to make the IO thread exit (with the amplifier disabled).
    pub stop: AtomicBool,
    wake_rx: OwnedFd,
    wake_tx: OwnedFd,
}

impl Shared {
    /// Fresh shared state: no sample yet, condition `NotConnected`, an empty command ring and
    /// the wake-up pipe (the only fallible part).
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
        let (tx, rx) = RingBuffer::new(COMMAND_QUEUE);
        Ok(Self {
            latest: SeqSlot::default(),
            condition: AtomicU64::new(fault_to_word(Some(LinkFault::NotConnected))),
            events: AtomicU64::new(0),
            last_event: AtomicU64::new(0),
            device_bits: AtomicU64::new(0),
            counters: LinkCounters::default(),
            commands_tx: Mutex::new(tx),
            commands_rx: Mutex::new(rx),
            disable_pending: AtomicBool::new(false),
            stop: AtomicBool::new(false),
            wake_rx,
            wake_tx,
        })
    }

    /// Publishes the newest sample (IO thread only: the slot has a single writer).
    pub fn publish(&self, l: &Latest) {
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
            device_time_us: (w[3] & 0xFFFF_FFFF) as u32,
        })
    }

    /// The link's condition now (None: healthy).
    pub fn condition(&self) -> Option<LinkFault> {
        word_to_fault(self.condition.load(Ordering::Acquire))
    }

    /// Fault onsets so far (a handle compares it with the count it saw last).
    pub fn events(&self) -> u64 {
        self.events.load(Ordering::Acquire)
    }

    /// The newest fault onset, if any.
    pub fn last_event(&self) -> Option<LinkFault> {
        word_to_fault(self.last_event.load(Ordering::Acquire))
    }

    /// Queues a command and wakes the IO thread; false (counted in `commands_dropped`) when the
    /// ring is full. Never waits. For DISABLE use [`Self::send_disable`].
    pub fn send(&self, cmd: Command) -> bool {
        let queued = match self.commands_tx.try_lock() {
            Ok(mut tx) => tx.push(cmd).is_ok(),
            Err(TryLockError::Poisoned(p)) => p.into_inner().push(cmd).is_ok(),
            // Another thread is sending at this instant (the handles are used from one thread;
            // a drop on another can overlap): as full, never a wait.
            Err(TryLockError::WouldBlock) => false,
        };
        if !queued {
            LinkCounters::add(&self.counters.commands_dropped, 1);
        }
        self.wake();
        queued
    }

    /// Queues a DISABLE, which is never lost: when the ring is full it is flagged instead, and
    /// the IO thread sends it before anything still queued (and voids that: commands that
    /// waited behind a DISABLE are stale, and none may re-enable the motor). Never waits.
    pub fn send_disable(&self) {
        let queued = match self.commands_tx.try_lock() {
            Ok(mut tx) => tx.push(Command::Disable).is_ok(),
            Err(TryLockError::Poisoned(p)) => p.into_inner().push(Command::Disable).is_ok(),
            Err(TryLockError::WouldBlock) => false,
        };
        if !queued {
            self.disable_pending.store(true, Ordering::Release);
        }
        self.wake();
    }

    /// The next command for the device (IO thread): a flagged DISABLE first (voiding the
    /// queue), then the queue in order.
    pub fn next_command(&self) -> Option<Command> {
        let mut rx = self
            .commands_rx
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        if self.disable_pending.swap(false, Ordering::AcqRel) {
            while rx.pop().is_ok() {}
            return Some(Command::Disable);
        }
        rx.pop().ok()
    }

    /// Voids every queued command and a flagged DISABLE (IO thread, on a fresh device: nothing
    /// meant for the old one may reach it).
    pub fn clear_commands(&self) {
        let mut rx = self
            .commands_rx
            .lock()
            .unwrap_or_else(PoisonError::into_inner);
        self.disable_pending.store(false, Ordering::Release);
        while rx.pop().is_ok() {}
    }

    /// Wakes the IO thread (a non-blocking one-byte write; a full pipe already means "awake").
    pub fn wake(&self) {
        let b = [1u8];
        // SAFETY: writing one byte from a live buffer to a descriptor we own.
        let _ = unsafe { libc::write(self.wake_tx.as_raw_fd(), b.as_ptr().cast(), 1) };
    }

    /// The wake pipe's read end, for the IO thread's `poll`.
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

#[cfg(test)]
mod tests {
    use std::sync::Barrier;
    use std::time::{Duration, Instant};

    use super::*;

    fn drain(s: &Shared) -> Vec<Command> {
        std::iter::from_fn(|| s.next_command()).collect()
    }

    #[test]
    fn a_published_sample_reads_back_whole_with_its_device_time() {
        let s = Shared::new().unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.latest(), None);
        let l = Latest {
            raw_count: -(1 << 40),
            grip_adc: 0xFFFF,
            current_ma: -20_000,
            fault_bits: 0x8001,
            flags: 0x03,
            sample_seq: u32::MAX,
            device_time_us: 0xFFFF_FFFE,
        };
        s.publish(&l);
        assert_eq!(s.latest(), Some(l));
    }

    #[test]
    fn commands_keep_their_order_and_a_full_ring_refuses_and_counts() {
        let s = Shared::new().unwrap_or_else(|e| panic!("{e}"));
        assert!(s.send(Command::Enable));
        s.send_disable();
        assert_eq!(drain(&s), [Command::Enable, Command::Disable]);
        for i in 0..COMMAND_QUEUE {
            assert!(s.send(Command::Current {
                current_ma: i as i32
            }));
        }
        assert!(!s.send(Command::Current { current_ma: -1 }), "full");
        assert_eq!(s.counters.commands_dropped.load(Ordering::Relaxed), 1);
        assert_eq!(drain(&s).len(), COMMAND_QUEUE);
    }

    #[test]
    fn a_disable_on_a_full_ring_is_never_lost_and_goes_first() {
        let s = Shared::new().unwrap_or_else(|e| panic!("{e}"));
        assert!(s.send(Command::Enable));
        while s.send(Command::Current { current_ma: 5 }) {}
        s.send_disable();
        // Served before the queue, which it voids (no stale ENABLE or current after it).
        assert_eq!(drain(&s), [Command::Disable]);
        // A fresh device voids a flagged DISABLE too (the IO thread then sends its own).
        while s.send(Command::Current { current_ma: 5 }) {}
        s.send_disable();
        s.clear_commands();
        assert_eq!(s.next_command(), None);
    }

    /// Sending never waits for the other side: with the IO thread's end held, a send lands at
    /// once; with the sending end itself held elsewhere, it fails at once (and a DISABLE is
    /// flagged) instead of waiting.
    #[test]
    fn sending_never_waits_for_another_thread() {
        let s = Shared::new().unwrap_or_else(|e| panic!("{e}"));
        let (held, release) = (Barrier::new(2), Barrier::new(2));
        for end in ["rx", "tx"] {
            std::thread::scope(|sc| {
                sc.spawn(|| {
                    let _g = if end == "rx" {
                        (Some(s.commands_rx.lock()), None)
                    } else {
                        (None, Some(s.commands_tx.lock()))
                    };
                    held.wait();
                    release.wait();
                });
                held.wait();
                let t = Instant::now();
                let sent = s.send(Command::Current { current_ma: 1 });
                s.send_disable();
                let took = t.elapsed();
                release.wait();
                assert!(took < Duration::from_millis(50), "{end}: took {took:?}");
                assert_eq!(sent, end == "rx", "{end}");
            });
        }
        // rx held: both queued; tx held: the DISABLE was flagged and goes first.
        assert_eq!(drain(&s), [Command::Disable]);
    }
}
