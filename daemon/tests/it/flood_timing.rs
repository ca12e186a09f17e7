//! The flood test's timing figures: wake-up lateness per phase from *every* tick
//! (`wheel_state_t.actual_ns - scheduled_ns`, assigned to a phase by the tick's own `utime`,
//! not by when our listener got it), the host's steal time per phase, and the comparison of
//! each flood phase with the unloaded phases of the same run.
//!
//! Why every tick and interleaved unloaded phases: a status window's p99 is the 2nd-largest of
//! 100 samples, and on a shared VM the unloaded figure itself drifts between minutes. With
//! unloaded phases between the floods (`HSC_FLOOD_INTERLEAVE=1`, `scripts/flood-hscd`), the
//! spread of the unloaded p99 is the host's noise floor, measured in the same run; a flood
//! phase is only called worse than unloaded when it leaves that spread.
//!
//! Reported, never asserted (the developers' guide: tests assert behaviour, not timings).

/// Lateness samples of one phase, ns.
#[derive(Debug, Default, Clone)]
pub struct Lateness {
    sorted_ns: Vec<u64>,
}

impl Lateness {
    pub fn new(mut ns: Vec<u64>) -> Self {
        ns.sort_unstable();
        Self { sorted_ns: ns }
    }

    /// Pools several phases (the unloaded ones) into one sample.
    pub fn pooled<'a>(parts: impl IntoIterator<Item = &'a Lateness>) -> Self {
        Self::new(
            parts
                .into_iter()
                .flat_map(|l| l.sorted_ns.iter().copied())
                .collect(),
        )
    }

    pub fn count(&self) -> usize {
        self.sorted_ns.len()
    }

    /// The q-quantile (nearest rank: the smallest sample with at least q of all at or below
    /// it), µs; NaN without samples.
    pub fn quantile_us(&self, q: f64) -> f64 {
        let n = self.sorted_ns.len();
        if n == 0 {
            return f64::NAN;
        }
        let rank = ((q * n as f64).ceil() as usize).clamp(1, n);
        self.sorted_ns[rank - 1] as f64 / 1000.0
    }

    pub fn p50_us(&self) -> f64 {
        self.quantile_us(0.50)
    }

    pub fn p99_us(&self) -> f64 {
        self.quantile_us(0.99)
    }

    pub fn max_us(&self) -> f64 {
        self.quantile_us(1.0)
    }
}

/// Lateness of the ticks whose `utime` (µs since the Unix epoch) lies in `[start_us, end_us)`.
pub fn lateness_between(ticks: &[(i64, u64)], start_us: i64, end_us: i64) -> Lateness {
    Lateness::new(
        ticks
            .iter()
            .filter(|(utime, _)| *utime >= start_us && *utime < end_us)
            .map(|(_, late)| *late)
            .collect(),
    )
}

/// How a flood phase's p99 compares with the unloaded phases of the same run.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Verdict {
    /// Flood p99 / pooled unloaded p99.
    pub ratio: f64,
    /// Within 10 % of the pooled unloaded p99 (the target), or better.
    pub within_10_percent: bool,
    /// Inside the range of the unloaded phases' own p99s: indistinguishable from the host's
    /// drift in this run.
    pub inside_unloaded_spread: bool,
}

/// `unloaded`: each unloaded phase's p99 (µs) and the pooled p99 of all of them.
pub fn verdict(flood_p99_us: f64, unloaded_p99s_us: &[f64], pooled_p99_us: f64) -> Verdict {
    let ratio = flood_p99_us / pooled_p99_us;
    let hi = unloaded_p99s_us
        .iter()
        .copied()
        .fold(f64::NEG_INFINITY, f64::max);
    Verdict {
        ratio,
        within_10_percent: ratio <= 1.10,
        inside_unloaded_spread: flood_p99_us <= hi,
    }
}

/// A CPU's steal time so far (the hypervisor ran something else on it), ms; `cpu` None: all
/// CPUs together. From /proc/stat (USER_HZ = 100, so 10 ms granules); None if unreadable.
pub fn steal_ms(cpu: Option<usize>) -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/stat").ok()?;
    parse_steal_ms(&stat, cpu)
}

fn parse_steal_ms(stat: &str, cpu: Option<usize>) -> Option<f64> {
    let name = cpu.map_or_else(|| "cpu".to_owned(), |c| format!("cpu{c}"));
    let line = stat
        .lines()
        .find(|l| l.split_whitespace().next() == Some(name.as_str()))?;
    // cpuN user nice system idle iowait irq softirq steal ...
    let steal: f64 = line.split_whitespace().nth(8)?.parse().ok()?;
    Some(steal * 10.0)
}

/// Interrupts taken so far by one CPU, from /proc/interrupts: the IPIs that can stop a thread
/// pinned there (RES rescheduling, CAL function call, TLB shootdown), the local timer (LOC),
/// and every device interrupt together ("dev"). Empty if unreadable.
pub fn interrupts(cpu: usize) -> Vec<(String, u64)> {
    std::fs::read_to_string("/proc/interrupts")
        .map(|t| parse_interrupts(&t, cpu))
        .unwrap_or_default()
}

fn parse_interrupts(table: &str, cpu: usize) -> Vec<(String, u64)> {
    let mut out: Vec<(String, u64)> = ["LOC", "RES", "CAL", "TLB", "dev"]
        .iter()
        .map(|n| ((*n).to_owned(), 0))
        .collect();
    for line in table.lines().skip(1) {
        let mut f = line.split_whitespace();
        let Some(name) = f.next().and_then(|n| n.strip_suffix(':')) else {
            continue;
        };
        let Some(count) = f.nth(cpu).and_then(|c| c.parse::<u64>().ok()) else {
            continue;
        };
        let slot = if name.chars().all(|c| c.is_ascii_digit()) {
            "dev"
        } else {
            name
        };
        if let Some(e) = out.iter_mut().find(|(n, _)| n == slot) {
            e.1 += count;
        }
    }
    out
}

/// `after - before`, as "LOC 3001 CAL 12 ..." (zeros left out).
pub fn interrupt_delta(before: &[(String, u64)], after: &[(String, u64)]) -> String {
    before
        .iter()
        .zip(after)
        .filter(|((_, b), (_, a))| a > b)
        .map(|((n, b), (_, a))| format!("{n} {}", a - b))
        .collect::<Vec<_>>()
        .join(" ")
}

/// Microseconds since the Unix epoch, the clock of `wheel_state_t.utime` (hscd's own).
pub use lcm::utime_now as unix_us;

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn nearest_rank_quantiles() {
        let l = Lateness::new((1..=100).rev().map(|us| us * 1000).collect());
        assert_eq!(l.p50_us(), 50.0);
        assert_eq!(l.p99_us(), 99.0);
        assert_eq!(l.max_us(), 100.0);
        assert_eq!(l.quantile_us(0.0), 1.0);
        assert!(Lateness::default().p99_us().is_nan());
        // 3000 ticks (a 3 s phase): p99 is the 2970th, i.e. 30 samples lie above it.
        let l = Lateness::new((0..3000).collect());
        assert_eq!(l.p99_us(), 2.969);
    }

    #[test]
    fn pooling_and_phase_assignment_by_utime() {
        let ticks: Vec<(i64, u64)> = (0..10).map(|t| (t, (t as u64) * 1000)).collect();
        let a = lateness_between(&ticks, 0, 5);
        let b = lateness_between(&ticks, 5, 10);
        assert_eq!((a.count(), b.count()), (5, 5));
        assert_eq!(a.max_us(), 4.0);
        assert_eq!(b.p50_us(), 7.0);
        let all = Lateness::pooled([&a, &b]);
        assert_eq!(all.count(), 10);
        assert_eq!(all.max_us(), 9.0);
        assert_eq!(all.p50_us(), 4.0);
    }

    #[test]
    fn verdict_against_the_unloaded_spread() {
        let v = verdict(105.0, &[90.0, 120.0, 100.0], 100.0);
        assert!(v.within_10_percent && v.inside_unloaded_spread);
        let v = verdict(115.0, &[90.0, 120.0, 100.0], 100.0);
        assert!(!v.within_10_percent && v.inside_unloaded_spread);
        let v = verdict(130.0, &[90.0, 120.0, 100.0], 100.0);
        assert!(!v.within_10_percent && !v.inside_unloaded_spread);
        assert!((v.ratio - 1.3).abs() < 1e-12);
    }

    #[test]
    fn interrupts_per_cpu() {
        let t = "           CPU0       CPU1\n  \
                 LOC:   10   20   Local timer interrupts\n  \
                 CAL:    1    5   Function call interrupts\n \
                 36:     0    7   PCI-MSIX virtio1-req.0\n \
                 37:     2    3   PCI-MSIX virtio2\n \
                 ERR:    0\n";
        let one = parse_interrupts(t, 1);
        assert_eq!(one[0], ("LOC".to_owned(), 20));
        assert_eq!(one[2], ("CAL".to_owned(), 5));
        assert_eq!(one[4], ("dev".to_owned(), 10));
        let zero = parse_interrupts(t, 0);
        assert_eq!(interrupt_delta(&zero, &one), "LOC 10 CAL 4 dev 8");
        assert!(!interrupts(0).is_empty());
    }

    #[test]
    fn steal_from_proc_stat() {
        let stat =
            "cpu  1 2 3 4 5 6 7 80 0 0\ncpu0 1 2 3 4 5 6 7 30 0 0\ncpu1 1 2 3 4 5 6 7 50 0 0\n";
        assert_eq!(parse_steal_ms(stat, None), Some(800.0));
        assert_eq!(parse_steal_ms(stat, Some(1)), Some(500.0));
        assert_eq!(parse_steal_ms(stat, Some(2)), None);
        assert!(
            steal_ms(None).is_some(),
            "this machine's /proc/stat has a steal column"
        );
    }
}
