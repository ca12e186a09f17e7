//! Link statistics: command round trip (from sending a command to the first sample that reports
//! its seq as applied) and frame counters. [`RttTracker`] is pure; [`LinkCounters`] are the
//! atomics the IO thread updates and anyone may snapshot into [`LinkStats`].

use std::sync::atomic::{AtomicU64, Ordering};

const RING: usize = 256;

/// Matches applied seqs to send times (the newest 256 commands).
#[derive(Debug, Clone)]
pub struct RttTracker {
    sent: [(u32, u64); RING],
    last_applied: Option<u32>,
}

impl Default for RttTracker {
    fn default() -> Self {
        Self {
            sent: [(u32::MAX, 0); RING],
            last_applied: None,
        }
    }
}

impl RttTracker {
    /// Remembers that command `seq` went out at `now_us` (a ring: old entries are overwritten).
    pub fn sent(&mut self, seq: u32, now_us: u64) {
        self.sent[seq as usize % RING] = (seq, now_us);
    }

    /// A sample reported `last_seq` applied: the round trip of that command, once.
    pub fn applied(&mut self, last_seq: u32, now_us: u64) -> Option<u64> {
        if self.last_applied == Some(last_seq) {
            return None;
        }
        self.last_applied = Some(last_seq);
        let (seq, t) = self.sent[last_seq as usize % RING];
        (seq == last_seq).then(|| now_us.saturating_sub(t))
    }
}

/// Counters shared by the IO thread (writer) and readers.
#[derive(Debug, Default)]
pub struct LinkCounters {
    /// As [`LinkStats::frames_rx`].
    pub frames_rx: AtomicU64,
    /// As [`LinkStats::frames_tx`].
    pub frames_tx: AtomicU64,
    /// As [`LinkStats::crc_errors`].
    pub crc_errors: AtomicU64,
    /// As [`LinkStats::frame_errors`].
    pub frame_errors: AtomicU64,
    /// As [`LinkStats::samples`].
    pub samples: AtomicU64,
    /// As [`LinkStats::missing_samples`].
    pub missing_samples: AtomicU64,
    /// Port opens, the first one included ([`LinkStats::reconnects`] + 1).
    pub connects: AtomicU64,
    /// As [`LinkStats::rejects`].
    pub rejects: AtomicU64,
    /// As [`LinkStats::commands_dropped`].
    pub commands_dropped: AtomicU64,
    /// As [`LinkStats::rtt_samples`].
    pub rtt_count: AtomicU64,
    /// Sum of the round trips, µs (mean = sum / count).
    pub rtt_sum_us: AtomicU64,
    /// As [`LinkStats::rtt_last_us`].
    pub rtt_last_us: AtomicU64,
    /// As [`LinkStats::rtt_max_us`].
    pub rtt_max_us: AtomicU64,
    /// As [`LinkStats::fault_events`].
    pub fault_events: AtomicU64,
}

impl LinkCounters {
    /// Adds `n` to counter `c` (relaxed: the counters are statistics, not synchronisation).
    pub fn add(c: &AtomicU64, n: u64) {
        c.fetch_add(n, Ordering::Relaxed);
    }

    /// Records one measured command round trip, µs.
    pub fn rtt(&self, rtt_us: u64) {
        Self::add(&self.rtt_count, 1);
        Self::add(&self.rtt_sum_us, rtt_us);
        self.rtt_last_us.store(rtt_us, Ordering::Relaxed);
        self.rtt_max_us.fetch_max(rtt_us, Ordering::Relaxed);
    }

    /// The counters now as plain numbers.
    pub fn snapshot(&self) -> LinkStats {
        let g = |c: &AtomicU64| c.load(Ordering::Relaxed);
        let n = g(&self.rtt_count);
        LinkStats {
            frames_rx: g(&self.frames_rx),
            frames_tx: g(&self.frames_tx),
            crc_errors: g(&self.crc_errors),
            frame_errors: g(&self.frame_errors),
            samples: g(&self.samples),
            missing_samples: g(&self.missing_samples),
            reconnects: g(&self.connects).saturating_sub(1),
            rejects: g(&self.rejects),
            commands_dropped: g(&self.commands_dropped),
            rtt_samples: n,
            rtt_mean_us: if n == 0 {
                f64::NAN
            } else {
                g(&self.rtt_sum_us) as f64 / n as f64
            },
            rtt_last_us: g(&self.rtt_last_us),
            rtt_max_us: g(&self.rtt_max_us),
            fault_events: g(&self.fault_events),
        }
    }
}

/// A snapshot of the link's health, cumulative since the driver started.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LinkStats {
    /// Frames received intact.
    pub frames_rx: u64,
    /// Frames sent.
    pub frames_tx: u64,
    /// Frames dropped for a CRC mismatch.
    pub crc_errors: u64,
    /// Frames dropped for anything else (COBS, length, unknown type, overlong).
    pub frame_errors: u64,
    /// SAMPLEs received.
    pub samples: u64,
    /// Samples lost according to the device's sample sequence.
    pub missing_samples: u64,
    /// Port opens after the first (each one a reconnect).
    pub reconnects: u64,
    /// REJECTs received.
    pub rejects: u64,
    /// Commands the RT side could not queue (IO thread behind).
    pub commands_dropped: u64,
    /// Round trips measured (commands whose `last_seq` came back).
    pub rtt_samples: u64,
    /// Mean command round trip, µs (NaN before the first).
    pub rtt_mean_us: f64,
    /// The latest round trip, µs.
    pub rtt_last_us: u64,
    /// The longest round trip, µs.
    pub rtt_max_us: u64,
    /// Fault onsets, one-shot faults such as a sequence gap included ([`super::Link::fault_events`]).
    pub fault_events: u64,
}

impl core::fmt::Display for LinkStats {
    /// One line, `key=value` pairs (HSC_STATUS `driver` suffix and logs).
    fn fmt(&self, f: &mut core::fmt::Formatter<'_>) -> core::fmt::Result {
        write!(
            f,
            "rtt_mean_us={:.0} rtt_max_us={} rx={} tx={} crc_err={} frame_err={} missing={} reconnects={} faults={}",
            self.rtt_mean_us,
            self.rtt_max_us,
            self.frames_rx,
            self.frames_tx,
            self.crc_errors,
            self.frame_errors,
            self.missing_samples,
            self.reconnects,
            self.fault_events
        )
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rtt_matches_seq_once() {
        let mut r = RttTracker::default();
        r.sent(7, 1000);
        r.sent(8, 2000);
        assert_eq!(r.applied(7, 1500), Some(500));
        assert_eq!(r.applied(7, 1600), None);
        assert_eq!(r.applied(8, 2250), Some(250));
        // A seq overwritten in the ring (or never sent) gives no round trip.
        assert_eq!(r.applied(8 + RING as u32, 9000), None);
    }
}
