//! JOAN imports: CARLA's left-handed frame becomes ours (a left turn stays a left turn), the
//! heading unit is detected or given, the speed column becomes the speed profile.

use hsc_drive::track::build::{self, ErrorKind, HeadingUnit, ImportOptions};

/// A LEFT turn as JOAN records it in CARLA's frame (y to the right, yaw positive to the
/// right): 40 m straight east, then a left arc of radius `r` through `turn_deg` — y goes
/// negative and yaw decreases. Two standing rows at the start; speed 5 + s/20 m/s.
fn joan_left_turn(r: f64, turn_deg: f64, degrees: bool, ninth: bool) -> String {
    let mut out = String::new();
    let mut rows: Vec<(f64, f64, f64, f64)> = vec![(0.0, 0.0, 0.0, 0.0); 2];
    let mut s = 0.0;
    while s < 40.0 {
        rows.push((s, 0.0, 0.0, s));
        s += 0.7;
    }
    let turn = turn_deg.to_radians();
    let n = (r * turn / 0.9).ceil() as usize;
    for i in 0..=n {
        let phi = turn * i as f64 / n as f64;
        let (x, y_ours) = (40.0 + r * phi.sin(), r * (1.0 - phi.cos()));
        rows.push((x, -y_ours, -phi, 40.0 + r * phi));
    }
    for (i, (x, y, yaw, s)) in rows.into_iter().enumerate() {
        let yaw = if degrees { yaw.to_degrees() } else { yaw };
        let speed = 5.0 + s / 20.0;
        out += &format!("{}, {x}, {y}, -0.01, 0.5, 0.0, {yaw}, {speed}", i + 1);
        out += if ninth { ", 13.88888931274414\n" } else { "\n" };
    }
    out
}

fn opts() -> ImportOptions {
    ImportOptions {
        spacing_m: 0.5,
        smooth_m: 3.0,
        ..ImportOptions::default()
    }
}

#[test]
fn left_turn_in_carla_is_a_left_turn_here_heading_in_degrees_detected() {
    let r = 50.0;
    let b = build::from_joan(
        &joan_left_turn(r, 90.0, true, true),
        "left.csv",
        &opts(),
        HeadingUnit::Auto,
    )
    .expect("import");
    let pts = b.track.points();
    // Ends north-east of the start, heading north, turning left with curvature +1/R.
    let end = crate::last(&b);
    assert!(
        (end.x_m - 90.0).abs() < 0.05 && (end.y_m - 50.0).abs() < 0.05,
        "{end:?}"
    );
    assert!((end.heading_rad - std::f64::consts::FRAC_PI_2).abs() < 0.02);
    let mid = b.track.station(40.0 + r * std::f64::consts::FRAC_PI_4);
    assert!(
        (mid.curvature_1_m * r - 1.0).abs() < 0.02,
        "{}",
        mid.curvature_1_m * r
    );
    assert!(pts.iter().all(|p| p.curvature_1_m > -1e-3));
    let notes = b.report.notes.join("\n");
    assert!(notes.contains("heading in degrees (detected"), "{notes}");
    assert!(notes.contains("ninth column present: ignored"), "{notes}");
    assert!(
        notes.contains("rows repeating the previous position"),
        "{notes}"
    );
    // Speed: 5 + s/20 along the path.
    let speed = b.speed.expect("speed");
    let (s_mid, v_mid) = speed.points[speed.points.len() / 2];
    assert!(
        (v_mid - (5.0 + s_mid / 20.0)).abs() < 0.05,
        "{v_mid} at {s_mid}"
    );
}

#[test]
fn heading_in_radians_detected_and_a_small_turn_in_degrees_too() {
    let b = build::from_joan(
        &joan_left_turn(50.0, 90.0, false, false),
        "rad.csv",
        &opts(),
        HeadingUnit::Auto,
    )
    .expect("radians");
    assert!(
        b.report
            .notes
            .iter()
            .any(|n| n.contains("heading in radians (detected")),
        "{:?}",
        b.report.notes
    );
    assert!(b.track.station(70.0).curvature_1_m > 0.015);
    // A 5° bend: every |heading| < 2π even in degrees, so the path decides.
    let b = build::from_joan(
        &joan_left_turn(200.0, 5.0, true, false),
        "small.csv",
        &opts(),
        HeadingUnit::Auto,
    )
    .expect("degrees");
    assert!(
        b.report
            .notes
            .iter()
            .any(|n| n.contains("heading in degrees (detected: RMS")),
        "{:?}",
        b.report.notes
    );
}

#[test]
fn explicit_unit_overrides_detection() {
    let b = build::from_joan(
        &joan_left_turn(50.0, 90.0, false, false),
        "rad.csv",
        &opts(),
        HeadingUnit::Deg,
    )
    .expect("given");
    assert!(
        b.report
            .notes
            .iter()
            .any(|n| n.contains("heading in degrees (given")),
        "{:?}",
        b.report.notes
    );
    // Positions decide the geometry whatever the unit.
    assert!(b.track.station(70.0).curvature_1_m > 0.015);
    // Through a spec.
    let spec = "[track]\nfile = \"j.csv\"\nformat = \"joan\"\nheading_unit = \"rad\"\n";
    let b = crate::build_toml_with(spec, &[("j.csv", joan_left_turn(50.0, 90.0, true, false))])
        .expect("spec");
    assert!(
        b.report
            .notes
            .iter()
            .any(|n| n.contains("heading in radians (given"))
    );
}

#[test]
fn straight_east_is_ambiguous_unless_given() {
    let text: String = (0..50)
        .map(|i| format!("{}, {}, 0.0, 0.0, 0.3, 0.0, 0.0, 8.0\n", i + 1, i as f64))
        .collect();
    let err =
        build::from_joan(&text, "east.csv", &opts(), HeadingUnit::Auto).expect_err("ambiguous");
    assert!(
        matches!(err.kind, ErrorKind::HeadingUnitAmbiguous { .. }),
        "{err}"
    );
    assert!(err.to_string().contains("east.csv") && err.to_string().contains("heading_unit"));
    build::from_joan(&text, "east.csv", &opts(), HeadingUnit::Rad).expect("given");
}
