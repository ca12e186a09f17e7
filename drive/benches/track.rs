//! Closest point and station on the 26,500-point, 5.3 km example oval
//! (`examples/tracks/oval_5km.toml`): hinted (a vehicle moving ~0.3 m between queries, the
//! 1 kHz loop at 100 km/h would move 0.03 m), unhinted (the grid), and station(s).

use std::hint::black_box;

use criterion::{Criterion, criterion_group, criterion_main};
use hsc_drive::Track;
use hsc_drive::track::build;

fn oval() -> Track {
    build::load(
        include_str!("../examples/tracks/oval_5km.toml"),
        "oval_5km.toml",
        |_| Err(std::io::Error::other("no files")),
    )
    .expect("oval builds")
    .track
}

/// Query points along the track, 1.2 m left of the centreline, 0.31 m apart, seam included.
fn queries(t: &Track) -> Vec<(f64, f64)> {
    let n = (t.length_m() / 0.31) as usize;
    (0..n)
        .map(|i| {
            let (x, y, _) = t.pose_at(i as f64 * 0.31, 1.2);
            (x, y)
        })
        .collect()
}

fn bench(c: &mut Criterion) {
    let t = oval();
    assert_eq!(t.points().len(), 26_500);
    let q = queries(&t);
    let mut g = c.benchmark_group("track_26500");
    g.bench_function("project_hinted", |b| {
        let mut i = 0;
        let mut hint = t.project(q[0].0, q[0].1, None);
        b.iter(|| {
            i = (i + 1) % q.len();
            hint = t.project(black_box(q[i].0), black_box(q[i].1), Some(&hint));
            black_box(hint.lateral_m)
        })
    });
    g.bench_function("project_unhinted", |b| {
        let mut i = 0;
        b.iter(|| {
            // A stride through the list so consecutive queries land far apart (cold grid cells).
            i = (i + 7919) % q.len();
            black_box(
                t.project(black_box(q[i].0), black_box(q[i].1), None)
                    .lateral_m,
            )
        })
    });
    g.bench_function("station", |b| {
        let mut s = 0.0;
        b.iter(|| {
            s += 37.3;
            black_box(t.station(black_box(s)).x_m)
        })
    });
    g.finish();
}

criterion_group!(benches, bench);
criterion_main!(benches);
