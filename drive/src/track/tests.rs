use super::*;
use std::f64::consts::{PI, TAU};

fn circle(n: usize, r: f64) -> Track {
    let xy: Vec<(f64, f64)> = (0..n)
        .map(|i| {
            let a = TAU * i as f64 / n as f64;
            // Starts at (0, -r) heading east, counter-clockwise: a left-turning loop.
            (r * a.sin(), -r * a.cos())
        })
        .collect();
    Track::from_xy(&xy, true, Lanes::default()).expect("circle")
}

#[test]
fn circle_heading_curvature_and_length() {
    let t = circle(2000, 50.0);
    assert!((t.length_m() - TAU * 50.0).abs() < 0.01, "{}", t.length_m());
    for p in t.points() {
        assert!(
            (p.curvature_1_m - 1.0 / 50.0).abs() < 1e-6,
            "{}",
            p.curvature_1_m
        );
    }
    let st = t.station(0.0);
    assert!(st.heading_rad.abs() < 1e-9);
    // A quarter lap on: heading north.
    let st = t.station(t.length_m() / 4.0);
    assert!(
        (st.heading_rad - PI / 2.0).abs() < 1e-3,
        "{}",
        st.heading_rad
    );
}

#[test]
fn projection_lateral_sign_and_seam() {
    let t = circle(25_000, 1000.0);
    // Just before the seam (s close to the length), 2 m inside the loop (to the left).
    let s = t.length_m() - 0.05;
    let (x, y, _) = t.pose_at(s, 2.0);
    let p = t.project(x, y, None);
    assert!((p.lateral_m - 2.0).abs() < 1e-3, "{}", p.lateral_m);
    assert!(
        (t.ds(s, p.station.s_m)).abs() < 1e-3,
        "{} vs {}",
        p.station.s_m,
        s
    );
    // Across the seam with a hint from the other side.
    let (x2, y2, _) = t.pose_at(0.07, -1.0);
    let p2 = t.project(x2, y2, Some(&p));
    assert!((p2.station.s_m - 0.07).abs() < 1e-3, "{}", p2.station.s_m);
    assert!((p2.lateral_m + 1.0).abs() < 1e-3);
}

#[test]
fn hinted_and_grid_projection_agree_along_a_drive() {
    let t = circle(26_500, 900.0);
    let mut hint: Option<Projection> = None;
    for k in 0..5000 {
        let s = k as f64 * 1.17;
        let lat = 1.5 * (k as f64 * 0.01).sin();
        let (x, y, _) = t.pose_at(s, lat);
        let a = t.project(x, y, hint.as_ref());
        let b = t.project(x, y, None);
        assert!((a.lateral_m - b.lateral_m).abs() < 1e-9);
        assert!(t.ds(a.station.s_m, b.station.s_m).abs() < 1e-6);
        assert!(
            (a.lateral_m - lat).abs() < 1e-3,
            "{k}: {} vs {lat}",
            a.lateral_m
        );
        hint = Some(a);
    }
}

#[test]
fn open_track_extends_straight() {
    let xy: Vec<(f64, f64)> = (0..=100).map(|i| (i as f64, 0.0)).collect();
    let t = Track::from_xy(&xy, false, Lanes::default()).expect("line");
    let st = t.station(110.0);
    assert!((st.x_m - 110.0).abs() < 1e-9 && st.y_m.abs() < 1e-12);
    let p = t.project(120.0, 3.0, None);
    assert!((p.station.s_m - 120.0).abs() < 1e-9);
    assert!((p.lateral_m - 3.0).abs() < 1e-12);
    let p = t.project(-5.0, -1.0, None);
    assert!((p.station.s_m + 5.0).abs() < 1e-9 && (p.lateral_m + 1.0).abs() < 1e-12);
}

#[test]
fn lanes_are_numbered_from_the_right() {
    let l = Lanes {
        count: 2,
        width_m: 3.5,
    };
    assert_eq!(l.centre_offset_m(0), -1.75);
    assert_eq!(l.centre_offset_m(1), 1.75);
    assert_eq!(l.lane_at(-1.0), Some(0));
    assert_eq!(l.lane_at(1.0), Some(1));
    assert_eq!(l.lane_at(3.6), None);
}

#[test]
fn rejects_degenerate_input() {
    assert!(matches!(
        Track::from_xy(&[(0.0, 0.0)], false, Lanes::default()),
        Err(TrackError::TooFewPoints { .. })
    ));
    assert!(matches!(
        Track::from_xy(&[(0.0, 0.0), (0.0, 0.0)], false, Lanes::default()),
        Err(TrackError::ZeroLength { .. })
    ));
    assert!(matches!(
        Track::from_xy(&[(0.0, f64::NAN), (1.0, 0.0)], false, Lanes::default()),
        Err(TrackError::NotFinite { index: 0 })
    ));
}
