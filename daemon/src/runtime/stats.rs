//! Loop timing statistics, allocation-free after construction: a window of wake-up lateness
//! samples (percentiles for each HSC_STATUS), and a whole-run histogram with 1 µs bins (the
//! shutdown summary and the benchmark figures).

/// Whole-run histogram range: lateness beyond this lands in the last bin.
pub const HISTOGRAM_MAX_US: usize = 20_000;

/// p50 / p99 / max of a set of lateness samples, µs.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Percentiles {
    /// Samples the figures are over; 0 leaves every figure at 0.
    pub count: u64,
    /// Median lateness.
    pub p50_us: f64,
    /// 99th-percentile lateness.
    pub p99_us: f64,
    /// Largest lateness.
    pub max_us: f64,
}

/// Timing of the loop.
#[derive(Debug, Clone)]
pub struct TimingStats {
    window_ns: Vec<u64>,
    scratch: Vec<u64>,
    histogram: Vec<u64>,
    run_max_ns: u64,
    /// Ticks whose work did not finish before the next deadline.
    pub overruns: u64,
    /// Ticks that woke more than `late_limit_ns` after their deadline.
    pub late_ticks: u64,
    /// Overruns in a row right now.
    pub consecutive_overruns: u64,
    /// Longest tick work (wake to motor written and telemetry queued), ns.
    pub max_compute_ns: u64,
    /// Longest controller step, ns.
    pub max_mpc_ns: u64,
    late_limit_ns: u64,
}

impl TimingStats {
    /// `window_capacity`: most samples between two status messages (rate_hz / status_hz).
    pub fn new(window_capacity: usize, late_limit_ns: u64) -> Self {
        let cap = window_capacity.max(1);
        Self {
            window_ns: Vec::with_capacity(cap),
            scratch: Vec::with_capacity(cap),
            histogram: vec![0; HISTOGRAM_MAX_US + 1],
            run_max_ns: 0,
            overruns: 0,
            late_ticks: 0,
            consecutive_overruns: 0,
            max_compute_ns: 0,
            max_mpc_ns: 0,
            late_limit_ns,
        }
    }

    /// Records one tick's wake-up lateness.
    pub fn record_lateness(&mut self, lateness_ns: u64) {
        if self.window_ns.len() < self.window_ns.capacity() {
            self.window_ns.push(lateness_ns);
        }
        let bin = usize::try_from(lateness_ns / 1000)
            .unwrap_or(usize::MAX)
            .min(HISTOGRAM_MAX_US);
        self.histogram[bin] += 1;
        self.run_max_ns = self.run_max_ns.max(lateness_ns);
        if lateness_ns > self.late_limit_ns {
            self.late_ticks += 1;
        }
    }

    /// Records whether the tick's work overran the next deadline, and its compute time.
    pub fn record_work(&mut self, compute_ns: u64, overran: bool) {
        self.max_compute_ns = self.max_compute_ns.max(compute_ns);
        if overran {
            self.overruns += 1;
            self.consecutive_overruns += 1;
        } else {
            self.consecutive_overruns = 0;
        }
    }

    /// Percentiles of the window since the last call, then starts a new window.
    pub fn take_window(&mut self) -> Percentiles {
        self.scratch.clear();
        self.scratch.extend_from_slice(&self.window_ns);
        self.window_ns.clear();
        percentiles_of(&mut self.scratch)
    }

    /// Percentiles over the whole run (1 µs resolution; the max is exact).
    pub fn run_percentiles(&self) -> Percentiles {
        let count: u64 = self.histogram.iter().sum();
        if count == 0 {
            return Percentiles::default();
        }
        let at = |q: f64| {
            let rank = ((q * count as f64).ceil() as u64).clamp(1, count);
            let mut seen = 0;
            for (us, n) in self.histogram.iter().enumerate() {
                seen += n;
                if seen >= rank {
                    return us as f64;
                }
            }
            HISTOGRAM_MAX_US as f64
        };
        Percentiles {
            count,
            p50_us: at(0.5),
            p99_us: at(0.99),
            max_us: self.run_max_ns as f64 / 1000.0,
        }
    }
}

/// Nearest-rank percentiles; reorders `v`.
fn percentiles_of(v: &mut [u64]) -> Percentiles {
    if v.is_empty() {
        return Percentiles::default();
    }
    let n = v.len();
    let rank = |q: f64| ((q * n as f64).ceil() as usize).clamp(1, n) - 1;
    let mut pick = |i: usize| {
        let (_, x, _) = v.select_nth_unstable(i);
        *x as f64 / 1000.0
    };
    let p50 = pick(rank(0.5));
    let p99 = pick(rank(0.99));
    let max = pick(n - 1);
    Percentiles {
        count: n as u64,
        p50_us: p50,
        p99_us: p99,
        max_us: max,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_percentiles_are_nearest_rank_and_reset() {
        let mut s = TimingStats::new(1000, 250_000);
        for i in 1..=100u64 {
            s.record_lateness(i * 1000); // 1..=100 µs
        }
        let p = s.take_window();
        assert_eq!(p.count, 100);
        assert_eq!((p.p50_us, p.p99_us, p.max_us), (50.0, 99.0, 100.0));
        assert_eq!(s.take_window(), Percentiles::default());
        // The run histogram kept everything.
        let r = s.run_percentiles();
        assert_eq!(
            (r.count, r.p50_us, r.p99_us, r.max_us),
            (100, 50.0, 99.0, 100.0)
        );
    }

    #[test]
    fn window_is_bounded_and_late_ticks_counted() {
        let mut s = TimingStats::new(10, 5_000);
        for _ in 0..50 {
            s.record_lateness(6_000);
        }
        assert_eq!(s.take_window().count, 10);
        assert_eq!(s.late_ticks, 50);
        assert_eq!(s.run_percentiles().count, 50);
    }

    #[test]
    fn overruns_count_and_consecutive_resets() {
        let mut s = TimingStats::new(10, 1);
        s.record_work(10, true);
        s.record_work(30, true);
        assert_eq!((s.overruns, s.consecutive_overruns), (2, 2));
        s.record_work(5, false);
        assert_eq!(
            (s.overruns, s.consecutive_overruns, s.max_compute_ns),
            (2, 0, 30)
        );
    }
}
