//! The closest-point query on the 26,500-point, 5.3 km example oval, across the seam: the
//! hinted walk and the unhinted grid agree.

use hsc_drive::Track;

fn oval() -> Track {
    crate::build_toml(include_str!("../../examples/tracks/oval_5km.toml"))
        .expect("oval")
        .track
}

#[test]
fn hinted_and_unhinted_agree_across_the_seam() {
    let t = oval();
    assert_eq!(t.points().len(), 26_500);
    assert!(t.length_m() > 5000.0 && t.is_closed());
    let l = t.length_m();
    for lateral in [-1.75, 0.0, 1.75, 4.0] {
        // Drive from 30 m before the seam to 30 m after it in 0.07 m steps.
        let mut hint = None;
        let mut s = l - 30.0;
        while s < l + 30.0 {
            let (x, y, _) = t.pose_at(s, lateral);
            let hinted = t.project(x, y, hint.as_ref());
            let fresh = t.project(x, y, None);
            assert!(
                t.ds(hinted.station.s_m, fresh.station.s_m).abs() < 1e-9,
                "s {s}: {} vs {}",
                hinted.station.s_m,
                fresh.station.s_m
            );
            assert!((hinted.lateral_m - fresh.lateral_m).abs() < 1e-9);
            assert!(
                (hinted.lateral_m - lateral).abs() < 1e-3,
                "{}",
                hinted.lateral_m
            );
            assert!(
                t.ds(s, hinted.station.s_m).abs() < 1e-3,
                "{s} vs {}",
                hinted.station.s_m
            );
            hint = Some(hinted);
            s += 0.07;
        }
    }
    // Stations wrap: s = L + 1 is s = 1.
    let (a, b) = (t.station(l + 1.0), t.station(1.0));
    assert!((a.x_m - b.x_m).abs() < 1e-9 && (a.y_m - b.y_m).abs() < 1e-9);
}
