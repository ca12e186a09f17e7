//! Speed of the controller step (Np = 20) and of the whole paper reproduction.
//!
//! `cargo bench -p hsc-control --bench controller` prints, before criterion's own report:
//! - the median and the worst single step over 30 s runs (300 steps × four paper runs, each
//!   replayed 10 times), timed one step at a time (target: median ≤ 20 µs, worst ≤ 200 µs); the
//!   worst step is the slowest step's fastest repeat, and the raw maximum is printed beside it;
//! - the wall time of all 12 paper runs (30 s each, 1 ms RK4 substeps; target < 2 s).
#![allow(clippy::unwrap_used, clippy::expect_used)] // a benchmark may panic on setup errors

use std::hint::black_box;
use std::time::{Duration, Instant};

use criterion::Criterion;
use hsc_control::{
    Controller, ControllerConfig, Impedance, Scenario, SimOptions, Solver, paper_run, paper_runs,
    simulate,
};

/// Z_A(k) trajectories of a run, replayed so every timed step sees the real inputs.
fn replay_inputs(sc: &Scenario) -> Vec<(Impedance, Impedance, Vec<f64>, Vec<f64>)> {
    let r = simulate(sc, &SimOptions::default()).unwrap();
    let np = sc.controller.np;
    (0..sc.steps)
        .map(|k| {
            let (mut h, mut a) = (vec![0.0; np + 1], vec![0.0; np + 1]);
            sc.fill_previews(k, &mut h, &mut a);
            let s = r.samples[k];
            (Impedance::new(s.b_a, s.k_a), sc.z_h_at(k), h, a)
        })
        .collect()
}

/// Per-step timings: `result[i][r]` is step i of the concatenated runs in repeat r.
fn step_times(cfg: ControllerConfig, runs: &[&str], repeats: usize) -> Vec<Vec<Duration>> {
    let mut inputs = Vec::new();
    for name in runs {
        let mut sc = paper_run(name).unwrap();
        sc.controller.solver = cfg.solver;
        sc.controller.z_max = cfg.z_max;
        inputs.push((sc.controller, replay_inputs(&sc)));
    }
    let total: usize = inputs.iter().map(|(_, v)| v.len()).sum();
    let mut times = vec![Vec::with_capacity(repeats); total];
    for _ in 0..repeats {
        let mut i = 0;
        for (cfg, run) in &inputs {
            let mut ctl = Controller::new(*cfg).unwrap();
            for (z_a, z_h, h, a) in run {
                let t0 = Instant::now();
                let out = ctl.step(*z_a, *z_h, h, a).unwrap();
                times[i].push(t0.elapsed());
                black_box(out);
                i += 1;
            }
        }
    }
    times
}

fn us(d: Duration) -> f64 {
    d.as_secs_f64() * 1e6
}

fn print_step_figures(label: &str, cfg: ControllerConfig) {
    let runs = [
        "fig3_eps0.1",
        "fig4",
        "fig5_eps0.5",
        "fig6_khconst_adaptive",
    ];
    let per_step = step_times(cfg, &runs, 10);
    let mut all: Vec<Duration> = per_step.iter().flatten().copied().collect();
    all.sort();
    // The slowest step by its own work: each step's fastest repeat, then the slowest step.
    // Raw maxima on a shared machine are dominated by preemption, so both are printed.
    let intrinsic = per_step
        .iter()
        .filter_map(|r| r.iter().min())
        .max()
        .copied()
        .unwrap_or_default();
    println!(
        "{label}: {} timed steps ({} steps of {runs:?} x10): median {:.2} us, p99 {:.2} us, \
         worst step {:.2} us (raw max incl. preemption {:.2} us)",
        all.len(),
        per_step.len(),
        us(all[all.len() / 2]),
        us(all[all.len() * 99 / 100]),
        us(intrinsic),
        us(all[all.len() - 1]),
    );
}

fn print_reproduction_figure() {
    let runs = paper_runs();
    let mut best = Duration::MAX;
    for _ in 0..5 {
        let t0 = Instant::now();
        for sc in &runs {
            black_box(simulate(sc, &SimOptions::default()).unwrap());
        }
        best = best.min(t0.elapsed());
    }
    println!(
        "paper reproduction: 12 runs x 30 s, 1 ms RK4: best of 5 = {:.3} s wall",
        best.as_secs_f64()
    );
}

fn bench_step(c: &mut Criterion) {
    let sc = paper_run("fig4").unwrap();
    let inputs = replay_inputs(&sc);
    let mut ctl = Controller::new(ControllerConfig::default()).unwrap();
    // k = 100: non-cooperative, every horizon step in the active set (spec §6).
    let (z_a, z_h, h, a) = &inputs[100];
    c.bench_function("step_clamp_np20_fig4_k100", |b| {
        b.iter(|| {
            ctl.step(black_box(*z_a), black_box(*z_h), black_box(h), black_box(a))
                .unwrap()
        })
    });
    let cfg = ControllerConfig {
        solver: Solver::Bounded,
        z_max: Some(Impedance::new(2.0, 5.0)),
        ..ControllerConfig::default()
    };
    let mut bounded = Controller::new(cfg).unwrap();
    c.bench_function("step_bounded_np20_fig4_k100", |b| {
        b.iter(|| {
            bounded
                .step(black_box(*z_a), black_box(*z_h), black_box(h), black_box(a))
                .unwrap()
        })
    });
}

fn bench_reproduction(c: &mut Criterion) {
    let runs = paper_runs();
    let mut g = c.benchmark_group("paper");
    g.sample_size(10);
    g.bench_function("reproduction_12_runs", |b| {
        b.iter(|| {
            for sc in &runs {
                black_box(simulate(sc, &SimOptions::default()).unwrap());
            }
        })
    });
    g.finish();
}

fn main() {
    print_step_figures("clamp step, Np = 20", ControllerConfig::default());
    print_step_figures(
        "bounded step, Np = 20, Z_max = [2, 5]",
        ControllerConfig {
            solver: Solver::Bounded,
            z_max: Some(Impedance::new(2.0, 5.0)),
            ..ControllerConfig::default()
        },
    );
    print_reproduction_figure();
    let mut c = Criterion::default().configure_from_args();
    bench_step(&mut c);
    bench_reproduction(&mut c);
    c.final_summary();
}
