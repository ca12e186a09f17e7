//! Segment tracks: each kind ends where its closed form (or a fine numerical integral) says,
//! with analytic heading and curvature; closed tracks close or are refused with the gap.

use std::f64::consts::PI;

use hsc_drive::track::build::ErrorKind;

use crate::{build_toml, last};

#[test]
fn straight_has_its_length_and_direction() {
    let b = build_toml(
        "[track]\nstart = { x_m = 10.0, y_m = -4.0, heading_deg = 30.0 }\n\
         [[track.segment]]\nstraight = { length_m = 123.4 }\n",
    )
    .expect("build");
    assert!(
        (b.track.length_m() - 123.4).abs() < 1e-9,
        "{}",
        b.track.length_m()
    );
    let end = last(&b);
    let h = 30f64.to_radians();
    assert!((end.x_m - (10.0 + 123.4 * h.cos())).abs() < 1e-9);
    assert!((end.y_m - (-4.0 + 123.4 * h.sin())).abs() < 1e-9);
    for p in b.track.points() {
        assert!((p.heading_rad - h).abs() < 1e-12 && p.curvature_1_m == 0.0);
    }
    // Even spacing: 0.5 m by default, 247 steps.
    assert_eq!(b.track.points().len(), 248);
    assert!(b.report.spacing_spread_m < 1e-9);
}

#[test]
fn arc_ends_at_the_closed_form_pose() {
    for angle_deg in [75.0f64, -75.0, 270.0] {
        let text = format!(
            "[track]\nspacing_m = 0.25\nstart = {{ x_m = 10.0, y_m = 5.0, heading_deg = 30.0 }}\n\
             [[track.segment]]\narc = {{ radius_m = 80.0, angle_deg = {angle_deg} }}\n"
        );
        let b = build_toml(&text).expect("build");
        let (r, h0, a) = (80.0, 30f64.to_radians(), angle_deg.to_radians());
        let side = a.signum();
        // Centre to the left of the start for a left turn, to the right for a right one.
        let (cx, cy) = (10.0 - side * r * h0.sin(), 5.0 + side * r * h0.cos());
        let h1 = h0 + a;
        let (ex, ey) = (cx + side * r * h1.sin(), cy - side * r * h1.cos());
        let end = last(&b);
        assert!(
            (end.x_m - ex).abs() < 1e-9 && (end.y_m - ey).abs() < 1e-9,
            "{angle_deg}: {end:?}"
        );
        assert!((end.heading_rad - h1).abs() < 1e-12, "{}", end.heading_rad);
        for p in b.track.points() {
            assert!((p.curvature_1_m - side / r).abs() < 1e-15);
            // Every sample on the circle.
            assert!(((p.x_m - cx).hypot(p.y_m - cy) - r).abs() < 1e-9);
        }
        // Polyline length: n chords of the evenly divided arc.
        let arc_len = r * a.abs();
        let n = (arc_len / 0.25).round();
        let chords = n * 2.0 * r * (arc_len / n / (2.0 * r)).sin();
        assert!(
            (b.track.length_m() - chords).abs() < 1e-9,
            "{}",
            b.track.length_m()
        );
    }
}

/// ∫₀ᴸ (cos θ, sin θ) ds by Simpson's rule with `n` panels, θ = k0·s + (k1 − k0)s²/2L.
fn clothoid_reference(l: f64, k0: f64, k1: f64, n: usize) -> (f64, f64) {
    let theta = |s: f64| k0 * s + (k1 - k0) * s * s / (2.0 * l);
    let h = l / n as f64;
    let (mut x, mut y) = (0.0, 0.0);
    for i in 0..=n {
        let w = if i == 0 || i == n {
            1.0
        } else if i % 2 == 1 {
            4.0
        } else {
            2.0
        };
        let t = theta(i as f64 * h);
        x += w * t.cos();
        y += w * t.sin();
    }
    (x * h / 3.0, y * h / 3.0)
}

#[test]
fn clothoid_end_heading_and_position() {
    for (k0, k1) in [(0.0, 0.02), (0.001, 0.03), (0.02, -0.01)] {
        let l = 150.0;
        let text = format!(
            "[track]\n[[track.segment]]\nclothoid = {{ length_m = {l:.1}, curvature_from_1_m = {k0}, curvature_to_1_m = {k1} }}\n"
        );
        let b = build_toml(&text).expect("build");
        let end = last(&b);
        assert!(
            (end.heading_rad - l * (k0 + k1) / 2.0).abs() < 1e-12,
            "{}",
            end.heading_rad
        );
        assert!((end.curvature_1_m - k1).abs() < 1e-12);
        let (x, y) = clothoid_reference(l, k0, k1, 200_000);
        assert!(
            (end.x_m - x).abs() < 1e-7 && (end.y_m - y).abs() < 1e-7,
            "({}, {}) vs ({x}, {y})",
            end.x_m,
            end.y_m
        );
        // Curvature linear in s along the samples.
        for (i, p) in b.track.points().iter().enumerate() {
            let s = l * i as f64 / (b.track.points().len() - 1) as f64;
            assert!((p.curvature_1_m - (k0 + (k1 - k0) * s / l)).abs() < 1e-12);
        }
    }
}

#[test]
fn lane_change_ends_offset_on_the_original_heading() {
    for offset in [3.5f64, -3.5, 7.0] {
        let text = format!(
            "[track]\nstart = {{ x_m = 0.0, y_m = 0.0, heading_deg = 40.0 }}\n\
             [[track.segment]]\nstraight = {{ length_m = 50.0 }}\n\
             [[track.segment]]\nlane_change = {{ length_m = 120.0, offset_m = {offset} }}\n\
             [[track.segment]]\nstraight = {{ length_m = 50.0 }}\n"
        );
        let b = build_toml(&text).expect("build");
        let h0 = 40f64.to_radians();
        let end = last(&b);
        // In the start frame: 220 m along, `offset` across.
        let along = end.x_m * h0.cos() + end.y_m * h0.sin();
        let across = -end.x_m * h0.sin() + end.y_m * h0.cos();
        assert!((across - offset).abs() < 1e-9, "{across}");
        assert!((along - 220.0).abs() < 1e-9, "{along}");
        assert!((end.heading_rad - h0).abs() < 1e-12);
        // It turns towards the offset first, then back; peak curvature of the quintic
        // 10√3/3·d/L² at t = (3 ± √3)/6, and never a curvature jump into the straights.
        let pts = b.track.points();
        let kmax = pts
            .iter()
            .map(|p| p.curvature_1_m.abs())
            .fold(0.0, f64::max);
        let expected = 10.0 * 3f64.sqrt() / 3.0 * offset.abs() / (120.0f64 * 120.0);
        assert!(
            (kmax - expected).abs() / expected < 0.01,
            "{kmax} vs {expected}"
        );
        let first_turn = pts
            .iter()
            .find(|p| p.curvature_1_m.abs() > 1e-6)
            .expect("turns");
        assert_eq!(first_turn.curvature_1_m.signum(), offset.signum());
        // Curvature changes by at most one step of its steepest slope, q‴ = 60·d/L³ at the
        // ends: no jump anywhere, the joins with the straights included.
        let max_step = b.report.spacing_m * 60.0 * offset.abs() / 120.0f64.powi(3) * 1.05;
        for w in pts.windows(2) {
            assert!((w[1].curvature_1_m - w[0].curvature_1_m).abs() < max_step);
        }
        // Even spacing by arc length even through the lane change.
        assert!(
            b.report.spacing_spread_m < 1e-4,
            "{}",
            b.report.spacing_spread_m
        );
    }
}

const OVAL: &str = "[track]\nclosed = true\n\
    [[track.segment]]\nstraight = { length_m = 300.0 }\n\
    [[track.segment]]\narc = { radius_m = 100.0, angle_deg = 180.0 }\n\
    [[track.segment]]\nstraight = { length_m = 300.0 }\n\
    [[track.segment]]\narc = { radius_m = 100.0, angle_deg = ANGLE }\n";

#[test]
fn closed_oval_closes_and_a_broken_one_is_refused_with_the_gap() {
    let b = build_toml(&OVAL.replace("ANGLE", "180.0")).expect("closes");
    let expected = 600.0 + 2.0 * PI * 100.0;
    assert!(
        (b.track.length_m() - expected).abs() < 1e-3,
        "{}",
        b.track.length_m()
    );
    assert!(b.track.is_closed());
    // The seam is one ordinary step long.
    let pts = b.track.points();
    let (a, z) = (pts[0], pts[pts.len() - 1]);
    assert!(((a.x_m - z.x_m).hypot(a.y_m - z.y_m) - b.report.spacing_m).abs() < 1e-6);

    let err = build_toml(&OVAL.replace("ANGLE", "179.0")).expect_err("does not close");
    let ErrorKind::NotClosed {
        gap_m,
        heading_gap_rad,
        ..
    } = err.kind
    else {
        panic!("{err}");
    };
    // One degree short of 180° at R = 100: the end is off by R·|(sin 1°, 1 − cos 1°)|·... ≈
    // 2R·sin(0.5°) and the heading by 1°.
    assert!(
        (gap_m - 200.0 * 0.5f64.to_radians().sin()).abs() < 1e-6,
        "{gap_m}"
    );
    assert!((heading_gap_rad - 1f64.to_radians()).abs() < 1e-9);
    let msg = err.to_string();
    assert!(msg.contains("test.toml") && msg.contains("1.7453"), "{msg}");
}

#[test]
fn example_tracks_build() {
    let lc =
        build_toml(include_str!("../../examples/tracks/lane_change.toml")).expect("lane change");
    assert!(!lc.track.is_closed());
    let end = last(&lc);
    // Two lane changes cancel; the bend turns 0.24 + 30° in all.
    let turn = 60.0 * 0.004 + 30f64.to_radians();
    assert!((end.heading_rad - turn).abs() < 1e-9, "{}", end.heading_rad);
    let oval = build_toml(include_str!("../../examples/tracks/oval_5km.toml")).expect("oval");
    assert_eq!(oval.track.points().len(), 26_500);
    assert!(oval.track.length_m() > 5000.0);
    let report = oval.report.to_string();
    for needle in [
        "closed",
        "26500 at 0.2000 m",
        "tightest radius 400.0 m",
        "2 × 3.50 m",
    ] {
        assert!(report.contains(needle), "{needle} in\n{report}");
    }
}
