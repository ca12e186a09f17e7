//! CSV imports: an unevenly sampled circle comes back evenly spaced with curvature 1/R, its
//! length and its speed.

use std::f64::consts::{PI, TAU};

use hsc_drive::track::build::{self, ImportOptions};

/// A counter-clockwise (left-turning) circle of radius `r` about (0, r), starting at the
/// origin heading east, sampled at alternating short and long steps, the first row repeated
/// at the end; speed 10 + 2 sin φ.
fn circle_csv(r: f64, header: &str) -> String {
    let mut out = format!("{header}\n");
    let mut phi = 0.0;
    let mut i = 0;
    while phi < TAU - 1e-9 {
        let (x, y) = (r * phi.sin(), r - r * phi.cos());
        let v = 10.0 + 2.0 * phi.sin();
        let heading = phi;
        out += &match header {
            "x_m,y_m,speed_m_s" => format!("{x:.6},{y:.6},{v:.6}\n"),
            _ => format!("{v:.6}, {heading:.6}, {y:.6}, {x:.6}\n"),
        };
        phi += if i % 2 == 0 { 1.5 } else { 4.0 } / r;
        i += 1;
    }
    out += &match header {
        "x_m,y_m,speed_m_s" => format!("{:.6},{:.6},{:.6}\n", 0.0, 0.0, 10.0),
        _ => format!("{:.6}, {:.6}, {:.6}, {:.6}\n", 10.0, 0.0, 0.0, 0.0),
    };
    out
}

#[test]
fn circle_round_trip_curvature_length_spacing_speed() {
    let r = 60.0;
    let opts = ImportOptions {
        closed: true,
        spacing_m: 0.5,
        smooth_m: 5.0,
        ..ImportOptions::default()
    };
    let b =
        build::from_csv(&circle_csv(r, "x_m,y_m,speed_m_s"), "circle.csv", &opts).expect("import");
    let t = &b.track;
    assert!(t.is_closed());
    assert!(
        (t.length_m() - TAU * r).abs() / (TAU * r) < 2e-4,
        "{}",
        t.length_m()
    );
    for p in t.points() {
        assert!(
            (p.curvature_1_m * r - 1.0).abs() < 0.01,
            "{}",
            p.curvature_1_m * r
        );
        assert!(((p.x_m).hypot(p.y_m - r) - r).abs() < 0.01);
    }
    // Even spacing: within 0.1 % of 0.5 m everywhere, seam included.
    assert!(
        (b.report.spacing_m - 0.5).abs() < 0.01,
        "{}",
        b.report.spacing_m
    );
    assert!(
        b.report.spacing_spread_m < 5e-4,
        "{}",
        b.report.spacing_spread_m
    );
    // Speed at each point: 10 + 2 sin φ of that point's angle (linear between rows).
    let speed = b.speed.as_ref().expect("speed profile");
    assert_eq!(speed.points.len(), t.points().len());
    for (p, &(s, v)) in t.points().iter().zip(&speed.points) {
        let phi = p.x_m.atan2(r - p.y_m);
        assert!((v - (10.0 + 2.0 * phi.sin())).abs() < 0.01, "{v} at {phi}");
        assert!(s >= 0.0 && s < t.length_m());
    }
    assert!(speed.points.windows(2).all(|w| w[1].0 > w[0].0));
    assert!(
        b.report
            .notes
            .iter()
            .any(|n| n.contains("repeated the first: dropped")),
        "{:?}",
        b.report.notes
    );
    let (lo, hi) = b.report.speed_range_m_s.expect("range");
    assert!(
        (lo - 8.0).abs() < 0.01 && (hi - 12.0).abs() < 0.01,
        "{lo} {hi}"
    );
    // Heading a quarter lap on: north.
    let st = t.station(t.length_m() / 4.0);
    assert!(
        (st.heading_rad - PI / 2.0).abs() < 2e-3,
        "{}",
        st.heading_rad
    );
}

#[test]
fn columns_in_any_order_and_heading_is_checked() {
    let r = 60.0;
    let opts = ImportOptions {
        closed: true,
        ..ImportOptions::default()
    };
    let csv = circle_csv(r, "speed_m_s, heading_rad, y_m, x_m");
    let b = build::from_csv(&csv, "c.csv", &opts).expect("import");
    assert!((b.track.points()[0].curvature_1_m * r - 1.0).abs() < 0.01);
    assert!(
        b.report
            .notes
            .iter()
            .any(|n| n.contains("heading_rad checked"))
    );
    // Headings in degrees in a radians column: refused, naming the column.
    let wrong = csv
        .lines()
        .enumerate()
        .map(|(i, l)| {
            if i == 0 {
                return l.to_owned();
            }
            let f: Vec<f64> = l
                .split(',')
                .map(|c| c.trim().parse().expect("num"))
                .collect();
            format!("{}, {}, {}, {}", f[0], f[1].to_degrees(), f[2], f[3])
        })
        .collect::<Vec<_>>()
        .join("\n");
    let err = build::from_csv(&wrong, "c.csv", &opts).expect_err("degrees");
    assert!(err.to_string().contains("heading_rad"), "{err}");
}

#[test]
fn open_csv_through_a_spec_file() {
    // An S bend sampled every 3 m: open, no speed column.
    let mut csv = String::from("x_m,y_m\n");
    for i in 0..=100 {
        let x = 3.0 * i as f64;
        csv += &format!("{x},{}\n", 10.0 * (x / 50.0).sin());
    }
    let spec = "[track]\nfile = \"s.csv\"\nformat = \"csv\"\nspacing_m = 1.0\nsmooth_m = 3.0\n";
    let b = crate::build_toml_with(spec, &[("s.csv", csv)]).expect("build");
    assert!(!b.track.is_closed() && b.speed.is_none());
    let first = b.track.points()[0];
    let last = crate::last(&b);
    assert!(first.x_m.abs() < 1e-9 && (last.x_m - 300.0).abs() < 1e-9);
    assert!((b.report.spacing_m - 1.0).abs() < 0.01);
    // y = 10 sin(x/50): curvature ≈ y'' = −(10/2500) sin(x/50) near the crests.
    let st = b
        .track
        .station(b.track.project(50.0 * PI / 2.0, 10.0, None).station.s_m);
    assert!(
        (st.curvature_1_m + 0.004).abs() < 2e-4,
        "{}",
        st.curvature_1_m
    );
}

#[test]
fn example_recorded_lap_builds() {
    let b = crate::build_toml_with(
        include_str!("../../examples/tracks/recorded_lap.toml"),
        &[(
            "recorded_lap.csv",
            include_str!("../../examples/tracks/recorded_lap.csv").to_owned(),
        )],
    )
    .expect("build");
    let expected = 800.0 + TAU * 60.0;
    assert!(
        (b.track.length_m() - expected).abs() < 1.0,
        "{}",
        b.track.length_m()
    );
    assert!((b.report.curvature_max_1_m - 1.0 / 60.0).abs() < 0.002);
}
