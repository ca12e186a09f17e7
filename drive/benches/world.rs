//! The driving world's per-tick costs: one vehicle step, one planner preview over the
//! controller horizon (Np = 20 at Ts = 0.1 s), one whole world tick (vehicle, τ_V, the
//! participant, events, metrics). Targets (issue 12): vehicle step ≤ 2 µs, preview ≤ 50 µs.

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use hsc_drive::planner::{self, Road};
use hsc_drive::vehicle::{self, VehicleState};
use hsc_drive::{Scenario, World};

fn scenario() -> Scenario {
    Scenario::from_toml(
        include_str!("../examples/scenarios/curvy-coop.toml"),
        "curvy-coop.toml",
        |_| Err(std::io::Error::other("no files")),
    )
    .expect("example scenario")
}

fn bench(c: &mut Criterion) {
    let sc = scenario();
    let mut s = VehicleState::at(0.0, 0.0, 0.0, 20.0);
    c.bench_function("vehicle step (dynamic, 20 m/s)", |b| {
        b.iter(|| {
            s = vehicle::step(&sc.vehicle, black_box(&s), black_box(0.1), 20.0, 1e-3);
        })
    });
    let road = Road {
        track: &sc.track,
        vehicle: &sc.vehicle,
        speed: &sc.speed,
    };
    let (x, y, h) = sc.track.pose_at(150.0, -1.5);
    let start = VehicleState::at(x, y, h, 20.0);
    let proj = sc.track.project(x, y, None);
    let mut out = [0.0; 21];
    c.bench_function("planner preview Np = 20 (21 samples, Ts = 0.1 s)", |b| {
        b.iter(|| {
            planner::preview(
                &road,
                &sc.planner,
                &sc.human,
                black_box(&start),
                Some(&proj),
                0.1,
                &mut out,
            );
        })
    });
    let mut w = World::new(sc.clone(), sc.participant.clone(), 1, 1e-3);
    c.bench_function(
        "world tick (vehicle, road feel, participant, events, metrics)",
        |b| {
            b.iter(|| {
                let a = w.hands().angle_rad;
                w.step(black_box(a), 0.0);
                if w.time_s() > 55.0 {
                    w.reset();
                }
            })
        },
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
