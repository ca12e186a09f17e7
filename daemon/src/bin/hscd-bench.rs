//! hscd-bench: the loop's compute time per tick, MPC steps included, on the simulated rig with
//! a paper scenario (no bus, no sleeping). Prints p50/p99/max of all ticks and of the ticks
//! that ran a controller step, and one JSON line. Run in release: `scripts/bench-hscd`.

use std::process::ExitCode;
use std::sync::Arc;
use std::time::Instant;

use anyhow::Context;
use clap::Parser;
use hsc_control::Controller;
use hsc_daemon::config::Config;
use hsc_daemon::runtime::{LoopCore, LoopParams, Shared, controller_config, sim_config};
use hsc_drivers::{FaultPlan, SimRig};

/// Tick compute-time benchmark of the hscd loop core.
#[derive(Debug, Parser)]
struct Cli {
    /// Ticks to run (60 s at 1 kHz by default).
    #[arg(long, default_value_t = 60_000)]
    ticks: u64,
    /// Scenario (paper-coop, paper-noncoop, or a paper run name).
    #[arg(long, default_value = "paper-noncoop")]
    scenario: String,
}

fn pct(v: &mut [u64], q: f64) -> f64 {
    if v.is_empty() {
        return 0.0;
    }
    v.sort_unstable();
    let i = ((q * v.len() as f64).ceil() as usize).clamp(1, v.len()) - 1;
    v[i] as f64 / 1000.0
}

fn run() -> anyhow::Result<ExitCode> {
    let cli = Cli::parse();
    // Real-time clock config: full output queues drop instead of waiting (we drain anyway).
    let cfg = Config::default();
    let sc = hsc_daemon::app::sim_scenario(&cli.scenario, &cfg).context("unknown scenario")?;
    let rig = SimRig::new(&sim_config(&cfg, FaultPlan::new()))?;
    let ctl = Controller::new(controller_config(&cfg))?;
    let shared = Arc::new(Shared::new(4096));
    let params = LoopParams::from_config(&cfg, None);
    let (period, per_ts) = (params.period_ns, params.ticks_per_ts);
    let mut core = LoopCore::new(&cfg, params, rig, ctl, Some(sc), shared.clone(), 0);
    core.set_world(Some(hsc_daemon::runtime::WorldHook::sim_rig()));
    let mut all = Vec::with_capacity(cli.ticks as usize);
    let mut mpc = Vec::with_capacity((cli.ticks / per_ts) as usize + 1);
    for t in 0..cli.ticks {
        let start = Instant::now();
        core.tick(t, t * period, t * period);
        let ns = u64::try_from(start.elapsed().as_nanos()).unwrap_or(u64::MAX);
        all.push(ns);
        if t % per_ts == 0 {
            mpc.push(ns);
        }
        let o = &shared.outputs;
        while o.wheel.pop().is_some() {}
        while o.authority.pop().is_some() {}
        while o.events.pop().is_some() {}
        while o.status.pop().is_some() {}
        while o.applied.pop().is_some() {}
    }
    let summary = core.shutdown();
    let (a50, a99, amax) = (pct(&mut all, 0.5), pct(&mut all, 0.99), pct(&mut all, 1.0));
    let (m50, m99, mmax) = (pct(&mut mpc, 0.5), pct(&mut mpc, 0.99), pct(&mut mpc, 1.0));
    println!(
        "tick compute over {} ticks: p50 {a50:.1} us, p99 {a99:.1} us, max {amax:.1} us",
        cli.ticks
    );
    println!(
        "ticks with an MPC step ({}): p50 {m50:.1} us, p99 {m99:.1} us, max {mmax:.1} us (controller step alone max {:.1} us)",
        mpc.len(),
        summary.max_mpc_us
    );
    println!(
        "{}",
        serde_json::json!({"hscd_bench": {
            "ticks": cli.ticks, "scenario": cli.scenario,
            "tick_p50_us": a50, "tick_p99_us": a99, "tick_max_us": amax,
            "mpc_tick_p50_us": m50, "mpc_tick_p99_us": m99, "mpc_tick_max_us": mmax,
            "mpc_step_max_us": summary.max_mpc_us,
        }})
    );
    Ok(ExitCode::SUCCESS)
}

fn main() -> ExitCode {
    match run() {
        Ok(c) => c,
        Err(e) => {
            eprintln!("hscd-bench: {e:#}");
            ExitCode::FAILURE
        }
    }
}
