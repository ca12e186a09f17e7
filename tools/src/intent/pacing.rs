//! Absolute-deadline pacing (pure): frame j is due at j / rate after the start, whatever the
//! previous wake-ups were, so lateness never accumulates into drift. A wake-up more than one
//! period late skips the frames it missed (counted) instead of sending a burst.

/// The deadline schedule of one run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Pacer {
    rate_hz: f64,
    next: u64,
    missed: u64,
}

impl Pacer {
    /// `rate_hz` must be finite and > 0 (checked by the caller).
    pub fn new(rate_hz: f64) -> Self {
        Self {
            rate_hz,
            next: 0,
            missed: 0,
        }
    }

    /// Nominal time of frame `j` after the start, s.
    pub fn elapsed_s(&self, j: u64) -> f64 {
        j as f64 / self.rate_hz
    }

    /// When frame `j` is due, ns after the start.
    pub fn deadline_ns(&self, j: u64) -> u64 {
        (j as f64 * 1e9 / self.rate_hz).round() as u64
    }

    /// The frame to wait for next.
    pub fn next_frame(&self) -> u64 {
        self.next
    }

    /// Frames skipped because a wake-up came more than a period late.
    pub fn missed(&self) -> u64 {
        self.missed
    }

    /// Called on waking at `now_ns` for [`Self::next_frame`]: the frame to send now (the
    /// latest one due, skipping any missed by more than a period) and the schedule advanced
    /// past it.
    pub fn take(&mut self, now_ns: u64) -> u64 {
        let due = self.next;
        let period_ns = 1e9 / self.rate_hz;
        let latest = (now_ns as f64 / period_ns).floor() as u64;
        let j = if latest > due { latest } else { due };
        self.missed += j - due;
        self.next = j + 1;
        j
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn deadlines_are_absolute_and_late_wakeups_skip() {
        let mut p = Pacer::new(100.0);
        assert_eq!((p.deadline_ns(0), p.deadline_ns(3)), (0, 30_000_000));
        assert_eq!(p.take(0), 0);
        // Slightly late: still frame 1, no skip.
        assert_eq!(p.take(10_500_000), 1);
        assert_eq!(p.missed(), 0);
        // 35 ms: frames 2 is missed, 3 is due now.
        assert_eq!(p.take(35_000_000), 3);
        assert_eq!((p.missed(), p.next_frame()), (1, 4));
        assert!((p.elapsed_s(4) - 0.04).abs() < 1e-15);
        // Early (spurious) wake-up: the due frame, never one from the past.
        assert_eq!(p.take(1), 4);
    }
}
