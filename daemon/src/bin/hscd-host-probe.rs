//! hscd-host-probe: does this machine take a CPU away from a thread that has it to itself?
//!
//! One thread spins on CPU N reading CLOCK_MONOTONIC; every gap between two reads longer than
//! 100 µs is time the thread did not run (an interrupt, or the hypervisor running something
//! else on that vCPU). Measured twice in one run, side by side: with the other CPUs idle, then
//! with a spinning thread on each of them. On dedicated hardware (or `isolcpus`) the two agree;
//! on an oversubscribed VM the second shows stalls of milliseconds that no code inside the
//! guest causes, and which `hscd --rt-cpu N` cannot avoid either (RELIABILITY.md, "Loop timing
//! under flood"). Not a test: it prints figures (`scripts/flood-hscd` runs it first).

use std::process::ExitCode;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use clap::Parser;
use hsc_daemon::runtime::affinity;

/// Stalls of a thread alone on a CPU, with the other CPUs idle and then busy.
#[derive(Debug, Parser)]
#[command(version, about)]
struct Cli {
    /// Seconds per measurement.
    #[arg(long, default_value_t = 5.0)]
    seconds: f64,
    /// The CPU to measure (default: the last one this process may use).
    #[arg(long, value_name = "N")]
    cpu: Option<usize>,
}

/// Gaps between consecutive clock reads of a spinning thread.
#[derive(Debug, Default, Clone, Copy, PartialEq)]
struct Gaps {
    over_100us: u64,
    over_1ms: u64,
    stalled_ns: u64,
    max_ns: u64,
    span_ns: u64,
}

impl Gaps {
    /// Folds one read-to-read interval in.
    fn add(&mut self, gap_ns: u64) {
        self.span_ns += gap_ns;
        self.max_ns = self.max_ns.max(gap_ns);
        if gap_ns > 100_000 {
            self.over_100us += 1;
            self.stalled_ns += gap_ns;
        }
        if gap_ns > 1_000_000 {
            self.over_1ms += 1;
        }
    }

    fn describe(&self) -> String {
        format!(
            "gaps > 100 µs {:>5}, > 1 ms {:>4}, stalled {:>7.1} ms of {:.0} ms ({:.2} %), \
             longest {:.2} ms",
            self.over_100us,
            self.over_1ms,
            self.stalled_ns as f64 / 1e6,
            self.span_ns as f64 / 1e6,
            100.0 * self.stalled_ns as f64 / (self.span_ns.max(1)) as f64,
            self.max_ns as f64 / 1e6
        )
    }
}

fn spin_and_measure(cpu: usize, length: Duration) -> anyhow::Result<Gaps> {
    std::thread::Builder::new()
        .name("probe".into())
        .spawn(move || -> anyhow::Result<Gaps> {
            affinity::pin_current_thread(&[cpu])
                .map_err(|e| anyhow::anyhow!("pinning to CPU {cpu}: {e}"))?;
            let start = Instant::now();
            let mut prev = start;
            let mut gaps = Gaps::default();
            while prev.duration_since(start) < length {
                let now = Instant::now();
                gaps.add(u64::try_from((now - prev).as_nanos()).unwrap_or(u64::MAX));
                prev = now;
            }
            Ok(gaps)
        })?
        .join()
        .map_err(|_| anyhow::anyhow!("the probe thread panicked"))?
}

fn run() -> anyhow::Result<ExitCode> {
    let cli = Cli::parse();
    let allowed = affinity::allowed_cpus().map_err(|e| anyhow::anyhow!("allowed CPUs: {e}"))?;
    let cpu = match cli.cpu {
        Some(c) if allowed.contains(&c) => c,
        Some(c) => anyhow::bail!("--cpu {c}: not one of the allowed CPUs {allowed:?}"),
        None => *allowed
            .last()
            .ok_or_else(|| anyhow::anyhow!("no CPU allowed"))?,
    };
    if !(cli.seconds > 0.0 && cli.seconds <= 600.0) {
        anyhow::bail!("--seconds {}: expected (0, 600]", cli.seconds);
    }
    let length = Duration::from_secs_f64(cli.seconds);
    let others: Vec<usize> = allowed.iter().copied().filter(|&c| c != cpu).collect();
    println!(
        "host probe: a thread spinning alone on CPU {cpu}, {} s each; the other CPUs {others:?}",
        cli.seconds
    );
    let idle = spin_and_measure(cpu, length)?;
    println!("  others idle: {}", idle.describe());
    let stop = Arc::new(AtomicBool::new(false));
    let hogs: Vec<_> = others
        .iter()
        .map(|&c| {
            let stop = stop.clone();
            std::thread::spawn(move || {
                let _ = affinity::pin_current_thread(&[c]);
                while !stop.load(Ordering::Relaxed) {
                    std::hint::spin_loop();
                }
            })
        })
        .collect();
    let busy = spin_and_measure(cpu, length);
    stop.store(true, Ordering::Relaxed);
    for h in hogs {
        let _ = h.join();
    }
    let busy = busy?;
    println!("  others busy: {}", busy.describe());
    println!(
        "{}",
        serde_json::json!({"hscd_host_probe": {
            "cpu": cpu, "seconds": cli.seconds,
            "idle_stalled_ms": idle.stalled_ns as f64 / 1e6, "idle_longest_ms": idle.max_ns as f64 / 1e6,
            "busy_stalled_ms": busy.stalled_ns as f64 / 1e6, "busy_longest_ms": busy.max_ns as f64 / 1e6,
        }})
    );
    Ok(ExitCode::SUCCESS)
}

fn main() -> ExitCode {
    match run() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("hscd-host-probe: {e:#}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gaps_count_only_what_exceeds_the_thresholds() {
        let mut g = Gaps::default();
        for ns in [50, 100_000, 100_001, 2_000_000, 999_999] {
            g.add(ns);
        }
        assert_eq!(g.over_100us, 3);
        assert_eq!(g.over_1ms, 1);
        assert_eq!(g.stalled_ns, 100_001 + 2_000_000 + 999_999);
        assert_eq!(g.max_ns, 2_000_000);
        assert_eq!(g.span_ns, 50 + 100_000 + 100_001 + 2_000_000 + 999_999);
        assert!(g.describe().contains("longest 2.00 ms"));
    }
}
