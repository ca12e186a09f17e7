//! Arrival statistics of one channel, pure: every time is a receive time in µs passed in by the
//! caller, nothing here reads a clock.
//!
//! The live figures (rate, bandwidth, jitter) cover a sliding window (2 s by default) so they
//! follow the bus as it changes and fall to zero when a channel goes quiet. Inter-arrival sums are
//! kept as exact integers (i128 of µs) so that evicting old arrivals never accumulates rounding.

use std::collections::VecDeque;

/// Arrivals kept per channel at most. At 1 kHz a 2 s window holds 2000; the cap bounds memory on
/// a flood, after which the window is effectively shorter (the figures stay correct for the span
/// still held).
pub const MAX_WINDOW_ARRIVALS: usize = 200_000;

#[derive(Debug, Clone, Copy)]
struct Arrival {
    utime: i64,
    bytes: usize,
    /// µs since the previous arrival on the channel (`None` for the first ever).
    gap_us: Option<i64>,
}

/// Counts and a window of recent arrivals for one channel.
#[derive(Debug, Clone)]
pub struct ChannelStats {
    window_us: i64,
    count: u64,
    bytes_total: u64,
    first_utime: Option<i64>,
    last_utime: Option<i64>,
    window: VecDeque<Arrival>,
    window_bytes: u64,
    /// Gaps of the arrivals in the window (excluding the oldest one's gap, which reaches back
    /// outside the window), summed exactly.
    gap_n: u64,
    gap_sum: i128,
    gap_sum_sq: i128,
}

/// The figures of one channel at a given time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RateFigures {
    /// Messages seen since the monitor started.
    pub count: u64,
    /// Payload bytes seen since the monitor started.
    pub bytes_total: u64,
    /// Messages per second over the window (0 once the channel is quiet for a whole window).
    pub rate_hz: f64,
    /// Mean messages per second between the first and the last arrival.
    pub overall_rate_hz: f64,
    /// Standard deviation of the inter-arrival time within the window, µs (0 with < 2 gaps).
    pub jitter_us: f64,
    /// Mean inter-arrival time within the window, µs (0 with no gap).
    pub mean_gap_us: f64,
    /// Payload bytes per second over the window.
    pub bandwidth_bps: f64,
    /// Receive time of the newest message, µs.
    pub last_utime: Option<i64>,
}

impl ChannelStats {
    /// Statistics whose live figures cover the last `window_us` µs (at least 1 µs).
    pub fn new(window_us: i64) -> Self {
        Self {
            window_us: window_us.max(1),
            count: 0,
            bytes_total: 0,
            first_utime: None,
            last_utime: None,
            window: VecDeque::new(),
            window_bytes: 0,
            gap_n: 0,
            gap_sum: 0,
            gap_sum_sq: 0,
        }
    }

    /// One message of `bytes_len` bytes received at `recv_utime`. Times going backwards (a
    /// clock step, or reordering between threads) count as a zero gap.
    pub fn observe(&mut self, bytes_len: usize, recv_utime: i64) {
        let gap_us = self.last_utime.map(|last| (recv_utime - last).max(0));
        let utime = self.last_utime.map_or(recv_utime, |l| recv_utime.max(l));
        self.count += 1;
        self.bytes_total += bytes_len as u64;
        self.first_utime.get_or_insert(utime);
        self.last_utime = Some(utime);
        // The gap of a newly arriving message counts only once an older arrival of the window
        // is still there to bound it.
        if let (Some(g), false) = (gap_us, self.window.is_empty()) {
            self.add_gap(g);
        }
        self.window.push_back(Arrival {
            utime,
            bytes: bytes_len,
            gap_us,
        });
        self.window_bytes += bytes_len as u64;
        if self.window.len() > MAX_WINDOW_ARRIVALS {
            self.evict_front();
        }
        self.expire(utime);
    }

    /// The figures as of `now_utime` (which should not be before the last observation).
    pub fn figures(&mut self, now_utime: i64) -> RateFigures {
        self.expire(now_utime);
        let n = self.window.len() as f64;
        let (rate_hz, bandwidth_bps) = match (self.window.front(), self.window.back()) {
            (Some(oldest), Some(newest)) => {
                let since_first = self.first_utime.map_or(0, |f| now_utime.saturating_sub(f));
                if since_first >= self.window_us && self.window.len() < MAX_WINDOW_ARRIVALS {
                    // A full window: what arrived in it, per second.
                    let w = self.window_us as f64 / 1e6;
                    (n / w, self.window_bytes as f64 / w)
                } else {
                    // Just started (or capped): the window is not full yet, so divide what arrived
                    // after the oldest arrival by the time since it.
                    let span_s = (newest.utime - oldest.utime) as f64 / 1e6;
                    if span_s > 0.0 {
                        let later_bytes = self.window_bytes - oldest.bytes as u64;
                        ((n - 1.0) / span_s, later_bytes as f64 / span_s)
                    } else {
                        (0.0, 0.0)
                    }
                }
            }
            _ => (0.0, 0.0),
        };
        let overall_rate_hz = match (self.first_utime, self.last_utime) {
            (Some(f), Some(l)) if l > f => (self.count - 1) as f64 / ((l - f) as f64 / 1e6),
            _ => 0.0,
        };
        let (mean_gap_us, jitter_us) = self.gap_moments();
        RateFigures {
            count: self.count,
            bytes_total: self.bytes_total,
            rate_hz,
            overall_rate_hz,
            jitter_us,
            mean_gap_us,
            bandwidth_bps,
            last_utime: self.last_utime,
        }
    }

    fn gap_moments(&self) -> (f64, f64) {
        if self.gap_n == 0 {
            return (0.0, 0.0);
        }
        let n = self.gap_n as i128;
        let mean = self.gap_sum as f64 / n as f64;
        if self.gap_n < 2 {
            return (mean, 0.0);
        }
        // Population variance from exact sums: (n·Σx² − (Σx)²) / n², non-negative by construction.
        let num = n * self.gap_sum_sq - self.gap_sum * self.gap_sum;
        let var = num.max(0) as f64 / (n * n) as f64;
        (mean, var.sqrt())
    }

    fn add_gap(&mut self, g: i64) {
        self.gap_n += 1;
        self.gap_sum += i128::from(g);
        self.gap_sum_sq += i128::from(g) * i128::from(g);
    }

    fn remove_gap(&mut self, g: i64) {
        self.gap_n -= 1;
        self.gap_sum -= i128::from(g);
        self.gap_sum_sq -= i128::from(g) * i128::from(g);
    }

    /// Drops arrivals at or before `now - window`.
    fn expire(&mut self, now_utime: i64) {
        let cutoff = now_utime.saturating_sub(self.window_us);
        while self.window.front().is_some_and(|a| a.utime <= cutoff) {
            self.evict_front();
        }
    }

    fn evict_front(&mut self) {
        let Some(old) = self.window.pop_front() else {
            return;
        };
        self.window_bytes -= old.bytes as u64;
        // The new oldest arrival's gap reached back to `old`, outside the window now.
        if let Some(g) = self.window.front().and_then(|a| a.gap_us) {
            self.remove_gap(g);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const W: i64 = 2_000_000;

    fn close(a: f64, b: f64, tol: f64) -> bool {
        (a - b).abs() <= tol
    }

    #[test]
    fn steady_100_hz_full_window() {
        let mut s = ChannelStats::new(W);
        // 5 s at exactly 100 Hz, 50 bytes each, starting at t = 1 s.
        for i in 0..500 {
            s.observe(50, 1_000_000 + i * 10_000);
        }
        let f = s.figures(1_000_000 + 499 * 10_000);
        assert_eq!(f.count, 500);
        assert_eq!(f.bytes_total, 25_000);
        assert!(close(f.rate_hz, 100.0, 1e-9), "{f:?}");
        assert!(close(f.bandwidth_bps, 5000.0, 1e-9), "{f:?}");
        assert!(close(f.overall_rate_hz, 100.0, 1e-9), "{f:?}");
        assert!(close(f.mean_gap_us, 10_000.0, 1e-9), "{f:?}");
        assert_eq!(f.jitter_us, 0.0);
    }

    #[test]
    fn rate_before_the_window_fills_uses_the_elapsed_span() {
        let mut s = ChannelStats::new(W);
        for i in 0..11 {
            s.observe(10, i * 20_000); // 50 Hz for 0.2 s
        }
        let f = s.figures(200_000);
        assert!(close(f.rate_hz, 50.0, 1e-9), "{f:?}");
        assert!(close(f.bandwidth_bps, 500.0, 1e-9), "{f:?}");
        // One message alone has no rate.
        let mut one = ChannelStats::new(W);
        one.observe(10, 5);
        assert_eq!(one.figures(5).rate_hz, 0.0);
    }

    #[test]
    fn jitter_is_the_std_dev_of_gaps_in_the_window() {
        let mut s = ChannelStats::new(W);
        let mut t = 0;
        // Gaps alternate 5 ms and 15 ms: mean 10 ms, std-dev 5 ms.
        for i in 0..101 {
            s.observe(1, t);
            t += if i % 2 == 0 { 5_000 } else { 15_000 };
        }
        let f = s.figures(t - 5_000);
        assert!(close(f.mean_gap_us, 10_000.0, 1.0), "{f:?}");
        assert!(close(f.jitter_us, 5_000.0, 1.0), "{f:?}");
    }

    #[test]
    fn old_gaps_leave_the_window() {
        let mut s = ChannelStats::new(W);
        // An irregular start, then 3 s of perfectly regular 10 ms gaps.
        for t in [0, 1_000, 90_000, 91_000] {
            s.observe(1, t);
        }
        let mut t = 100_000;
        while t < 3_200_000 {
            s.observe(1, t);
            t += 10_000;
        }
        let f = s.figures(t - 10_000);
        assert_eq!(f.jitter_us, 0.0, "{f:?}");
        assert!(close(f.mean_gap_us, 10_000.0, 1e-9), "{f:?}");
    }

    #[test]
    fn a_quiet_channel_decays_to_zero() {
        let mut s = ChannelStats::new(W);
        for i in 0..100 {
            s.observe(8, i * 10_000);
        }
        let f = s.figures(990_000 + 2_500_000);
        assert_eq!(f.rate_hz, 0.0);
        assert_eq!(f.bandwidth_bps, 0.0);
        assert_eq!(f.count, 100, "totals stay");
        assert_eq!(f.last_utime, Some(990_000));
        assert!(close(f.overall_rate_hz, 100.0, 1e-9));
    }

    #[test]
    fn time_going_backwards_is_a_zero_gap() {
        let mut s = ChannelStats::new(W);
        s.observe(1, 1_000_000);
        s.observe(1, 999_000);
        let f = s.figures(1_000_000);
        assert_eq!(f.count, 2);
        assert_eq!(f.mean_gap_us, 0.0);
        assert_eq!(f.last_utime, Some(1_000_000));
    }
}
