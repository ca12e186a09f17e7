//! `hsc-drive check`.

use std::process::Command;

use crate::support::{hsc_drive, root};

#[test]
fn check_prints_every_example_scenario() {
    for name in ["curvy-coop", "obstacle-human", "lane-change-automation"] {
        let path = root().join(format!("drive/examples/scenarios/{name}.toml"));
        let out = Command::new(hsc_drive())
            .arg("check")
            .arg(&path)
            .output()
            .expect("run");
        let text = String::from_utf8_lossy(&out.stdout);
        assert!(
            out.status.success(),
            "{name}: {}",
            String::from_utf8_lossy(&out.stderr)
        );
        assert!(text.contains(&format!("scenario {name}")), "{text}");
        assert!(text.contains("length") && text.contains("lanes"), "{text}");
    }
}

#[test]
fn a_bad_scenario_exits_3_naming_file_line_and_key() {
    let dir = tempfile::tempdir().expect("tmp");
    let path = dir.path().join("bad.toml");
    std::fs::write(
        &path,
        "duration_s = 10.0\n[track]\n[[track.segment]]\nstraight = { length_m = 100.0 }\n\
         [speed]\nconstant_m_s = 10.0\n[vehicle]\nsteering_ratio = -2.0\n",
    )
    .expect("write");
    let out = Command::new(hsc_drive())
        .arg("check")
        .arg(&path)
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(3));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml:8:1 (vehicle.steering_ratio)"),
        "{err}"
    );
    // An unknown key, and a file that is not there (a runtime failure: 1).
    std::fs::write(&path, "duration_s = 10.0\nspeeed = 3\n[track]\n").expect("write");
    let out = Command::new(hsc_drive())
        .arg("check")
        .arg(&path)
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(3));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml:2") && err.contains("speeed"),
        "{err}"
    );
    let out = Command::new(hsc_drive())
        .arg("check")
        .arg(dir.path().join("none.toml"))
        .output()
        .expect("run");
    assert_eq!(out.status.code(), Some(1));
}
