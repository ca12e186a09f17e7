//! hsc-trial with drive scenarios: every trial's world is an hsc-drive process beside hscd
//! (lockstep under --rehearse --start-daemon). A small driving study twice: the driving
//! metrics are in the results, simulated participants differ, the report draws the drive,
//! and the two rehearsals agree byte for byte; bad drive scenarios are refused at parse time.

use std::path::{Path, PathBuf};
use std::process::Command;

use crate::support::{check, hscd_bin, require_netns, serial};

fn repo() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

/// Two participants, both conditions, the obstacle scenario cut to `trial_s` seconds.
fn protocol(dir: &Path, trial_s: f64) -> PathBuf {
    let scenario = repo().join("drive/examples/scenarios/obstacle-human.toml");
    let text = format!(
        "name = \"drive-test\"\nparticipants = [\"P01\", \"P02\"]\norder = \"balanced_latin_square\"\n\
         seed = 3\nrest_s = 5.0\ntrial_s = {trial_s}\n\
         [envelope]\ntorque_max_nm = 5.0\nk_a_max_nm_per_rad = 10.0\nb_a_max_nms_per_rad = 1.0\n\
         [[conditions]]\nname = \"adaptive\"\nkind = \"adaptive\"\neps_nm = 0.1\n\
         [[conditions]]\nname = \"fixed\"\nkind = \"fixed\"\n\
         [[scenarios]]\nname = \"obstacle\"\ndrive = {scenario:?}\n\
         [simulated_participants.spread]\npreview_s = 0.3\ngain = 0.15\nk_h_nm_per_rad = 0.5\n",
        scenario = scenario.display().to_string()
    );
    let p = dir.join("protocol.toml");
    std::fs::write(&p, text).expect("write protocol");
    p
}

fn run(protocol: &Path, out: &Path, port: u16) -> String {
    let o = Command::new(env!("CARGO_BIN_EXE_hsc-trial"))
        .arg("run")
        .arg(protocol)
        .arg("--out")
        .arg(out)
        .args(["--start-daemon", "--rehearse", "-q", "--lcm-url"])
        .arg(crate::support::bus_url(port))
        .arg("--hscd")
        .arg(hscd_bin())
        .env_remove("RUST_LOG")
        .output()
        .expect("hsc-trial");
    check(&o, "hsc-trial run (drive)")
}

#[test]
fn a_driving_study_rehearses_reproducibly_with_driving_metrics() {
    let _g = serial();
    require_netns();
    let dir = tempfile::tempdir().expect("tmp");
    let p = protocol(dir.path(), 22.0);
    let (a, b) = (dir.path().join("a"), dir.path().join("b"));
    run(&p, &a, 17981);
    run(&p, &b, 17982);
    let csv = std::fs::read_to_string(a.join("results.csv")).expect("results.csv");
    assert_eq!(
        csv,
        std::fs::read_to_string(b.join("results.csv")).expect("results.csv"),
        "two rehearsals of a driving study differ"
    );
    let results: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(a.join("results.json")).expect("json"))
            .expect("json");
    let rows = results.as_array().expect("array");
    assert_eq!(rows.len(), 4);
    for r in rows {
        assert_eq!(r["outcome"], "done", "{r}");
        let d = &r["drive"];
        assert!(
            (d["duration_s"].as_f64().unwrap_or(0.0) - 22.0).abs() < 0.01,
            "{r}"
        );
        assert!(
            d["lane_rms_m"].as_f64().is_some_and(|v| v > 0.0 && v < 1.5),
            "{r}"
        );
        // The obstacle is passed in 22 s at 16 m/s: its clearance was measured.
        assert!(d["min_obstacle_clearance_m"].is_number(), "{r}");
    }
    // The same cell for the two simulated participants: they differ.
    let cell = |p: &str| {
        rows.iter()
            .find(|r| r["participant"] == p && r["condition"] == "adaptive")
            .map(|r| r["drive"]["human_path_rms_m"].as_f64().unwrap_or(0.0))
            .unwrap_or(0.0)
    };
    assert_ne!(
        cell("P01"),
        cell("P02"),
        "simulated participants must differ"
    );
    // Each trial folder holds what was driven and who drove it.
    let folder = a.join(rows[0]["folder"].as_str().expect("folder"));
    for f in [
        "scenario.toml",
        "participant.toml",
        "drive.jsonl",
        "log.lcm",
        "trial.json",
    ] {
        assert!(
            folder.join(f).is_file(),
            "{} missing in {}",
            f,
            folder.display()
        );
    }
    let header = csv.lines().next().unwrap_or_default();
    assert!(
        header.contains("lane_rms_m") && header.contains("collisions"),
        "{header}"
    );
    for f in ["driving.png", "driving.svg", "conditions.png"] {
        assert!(a.join("report").join(f).is_file(), "report/{f} missing");
    }
}

#[test]
fn a_bad_drive_scenario_is_refused_naming_the_protocol_line_and_the_scenario_error() {
    let dir = tempfile::tempdir().expect("tmp");
    let bad = dir.path().join("bad.toml");
    std::fs::write(
        &bad,
        "duration_s = 10.0\n[track]\n[[track.segment]]\nstraight = { length_m = 100.0 }\n\
         [speed]\nconstant_m_s = 10.0\n[vehicle]\nmass_kg = -1.0\n",
    )
    .expect("write");
    let p = protocol(dir.path(), 5.0);
    let text = std::fs::read_to_string(&p).expect("read");
    let scenario = repo().join("drive/examples/scenarios/obstacle-human.toml");
    let text = text.replace(
        &format!("{:?}", scenario.display().to_string()),
        &format!("{:?}", bad.display().to_string()),
    );
    std::fs::write(&p, text).expect("write");
    let o = Command::new(env!("CARGO_BIN_EXE_hsc-trial"))
        .arg("run")
        .arg(&p)
        .arg("--out")
        .arg(dir.path().join("out"))
        .args(["--start-daemon", "--rehearse"])
        .output()
        .expect("hsc-trial");
    assert_eq!(o.status.code(), Some(3));
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        err.contains("protocol.toml:") && err.contains("bad.toml:8:1 (vehicle.mass_kg)"),
        "{err}"
    );
}
