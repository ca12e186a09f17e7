//! `hsc-replay-bench BUNDLE…`: replay speed per core (ticks per second, × real time) and a
//! counterfactual sweep's scaling over the cores. Prints its figures; no assertions (speed is
//! measured here, not in tests).

use std::path::PathBuf;
use std::process::ExitCode;
use std::time::Instant;

use anyhow::Context;
use hsc_replay::counterfactual::{Variant, run_all};
use hsc_replay::exec::{CommandChanges, execute};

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
    // 1. One core: every bundle replayed 3 times, the best time counted.
    let mut ticks = 0u64;
    let mut best_s = 0.0;
    for s in &sessions {
        let cfg = s.config(s.bundle.seed)?;
        let period_s = cfg.tick_period_s();
        let mut best = f64::INFINITY;
        let mut n = 0;
        for _ in 0..3 {
            let t = Instant::now();
            let ex = execute(s, &cfg, &CommandChanges::default())?;
            best = best.min(t.elapsed().as_secs_f64());
            n = ex.ticks;
        }
        println!(
            "{}: {} ticks in {:.3} s: {:.0} ticks/s, {:.0}x real time (1 core)",
            s.dir.display(),
            n,
            best,
            n as f64 / best,
            n as f64 * period_s / best
        );
        ticks += n;
        best_s += best;
    }
    println!(
        "all: {:.0} ticks/s per core, {:.0}x real time at 1 kHz",
        ticks as f64 / best_s,
        ticks as f64 / best_s / 1000.0
    );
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
