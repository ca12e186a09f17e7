//! `hsc-replay-bench BUNDLE…`: replay speed per core (ticks per second, × real time) and a
//! counterfactual sweep's scaling over the cores. Prints its figures; no assertions (speed is
//! measured here, not in tests).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use hsc_replay::counterfactual::{Variant, run_all};
use hsc_replay::exec::{CommandChanges, execute};

/// Seconds each bundle is replayed for, at least.
const REPEAT_S: f64 = 0.5;

fn main() -> ExitCode {
    hsc_cli::main_with(run)
}

fn run() -> anyhow::Result<ExitCode> {
    let bundles: Vec<PathBuf> = std::env::args_os().skip(1).map(PathBuf::from).collect();
    if bundles.is_empty() {
        eprintln!("usage: hsc-replay-bench BUNDLE...");
        return Ok(hsc_cli::Exit::Usage.into());
    }
    let sessions = bundles
        .iter()
        .map(|b| hsc_replay::session::load(b).with_context(|| b.display().to_string()))
        .collect::<anyhow::Result<Vec<_>>>()?;
    // 1. One core: every bundle replayed again and again for at least REPEAT_S (and 5 times),
    // the best and the median time counted (a 2 s trial replays in milliseconds: one run is
    // at the mercy of the scheduler on a shared machine).
    let mut ticks = 0u64;
    let mut best_s = 0.0;
    for s in &sessions {
        let cfg = s.config(s.bundle.seed)?;
        let period_s = cfg.tick_period_s();
        let mut times = Vec::new();
        let mut n = 0;
        let started = Instant::now();
        while times.len() < 5 || started.elapsed().as_secs_f64() < REPEAT_S {
            let t = Instant::now();
            let ex = execute(s, &cfg, &CommandChanges::default())?;
            times.push(t.elapsed().as_secs_f64());
            n = ex.ticks;
        }
        times.sort_by(f64::total_cmp);
        let best = times[0];
        let median = times[times.len() / 2];
        println!(
            "{}: {} ticks, {} runs, best {:.4} s / median {:.4} s: {:.0} / {:.0} ticks/s, \
             {:.0}x / {:.0}x real time (1 core)",
            s.dir.display(),
            n,
            times.len(),
            best,
            median,
            n as f64 / best,
            n as f64 / median,
            n as f64 * period_s / best,
            n as f64 * period_s / median
        );
        ticks += n;
        best_s += best;
    }
    println!(
        "all: {:.0} ticks/s per core, {:.0}x real time at 1 kHz",
        ticks as f64 / best_s,
        ticks as f64 / best_s / 1000.0
    );
    // 1b. A driving trial's counterfactual re-runs its world beside the loop: its speed, the
    // bundle written and the metrics computed included (best of 5).
    for s in sessions
        .iter()
        .filter(|s| hsc_replay::counterfactual::is_driving(s))
    {
        let cfg = s.config(s.bundle.seed)?;
        let period_s = cfg.tick_period_s();
        let tmp = std::env::temp_dir().join(format!("hsc-replay-bench-w{}", std::process::id()));
        let mut best = f64::INFINITY;
        let mut n = 0;
        for _ in 0..5 {
            let t = Instant::now();
            let m = hsc_replay::counterfactual::make(s, &Variant::default(), &tmp)?;
            best = best.min(t.elapsed().as_secs_f64());
            n = m.ticks;
        }
        let _ = std::fs::remove_dir_all(&tmp);
        println!(
            "{}: counterfactual with the world re-run: {} ticks in {:.4} s: {:.0}x real time \
             (1 core, bundle written)",
            s.dir.display(),
            n,
            best,
            n as f64 * period_s / best
        );
    }
    // 2. The sweep's scaling: eps over 4 values on every bundle, 1..=cores jobs.
    let cores = std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get);
    let vars = hsc_replay::counterfactual::variants(
        &["condition=adaptive".to_string()],
        &["eps=0.05,0.1,0.2,0.4".to_string()],
    )
    .map_err(anyhow::Error::msg)?;
    let _: &[Variant] = &vars;
    let tmp = std::env::temp_dir().join(format!("hsc-replay-bench-{}", std::process::id()));
    let mut one = 0.0;
    for jobs in 1..=cores {
        let t = Instant::now();
        run_all(&sessions, &vars, &tmp, jobs, &|_, _| {})?;
        let s = t.elapsed().as_secs_f64();
        if jobs == 1 {
            one = s;
        }
        println!(
            "sweep: {} counterfactuals with {jobs} job(s): {s:.3} s, speed-up {:.2}",
            sessions.len() * vars.len(),
            one / s
        );
    }
    let _ = std::fs::remove_dir_all(&tmp);
    Ok(ExitCode::SUCCESS)
}
