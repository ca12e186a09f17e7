//! lcmtypes/examples/external_simulator.py, the Python bridge an external driving simulator
//! starts from, against a real hscd: its road torque is taken in (fresh, counted), its vehicle
//! states decode with our types, its intents drive the trial.

use std::process::Command;
use std::time::Duration;

use hsc_lcmtypes::hsc::trial_cmd_t;

use crate::support::{
    Driver, bus_url, python_types, require_netns, root, serial, spawn, start_hscd,
};

#[test]
fn the_python_external_simulator_drives_hscd() {
    let _g = serial();
    require_netns();
    let dir = tempfile::tempdir().expect("tmp");
    let url = bus_url(17844);
    let cfg = dir.path().join("hscd.toml");
    std::fs::write(&cfg, "[road]\nsource = \"bus\"\n").expect("config");
    let py = std::env::var("HSC_LCM_PYTHON").expect("HSC_LCM_PYTHON (scripts/test sets it)");
    let types = python_types(dir.path());
    let mut driver = Driver::new(&url);
    let _hscd = start_hscd(&mut driver, &url, &cfg, &["--duration", "20"], dir.path());
    let sim = spawn(
        Command::new(py)
            .arg(root().join("lcmtypes/examples/external_simulator.py"))
            .arg("--types")
            .arg(&types)
            .args(["--url", &url, "--duration", "6"]),
        &dir.path().join("sim.log"),
    );
    std::thread::sleep(Duration::from_millis(800));
    driver.command(trial_cmd_t::CMD_ARM, 3);
    driver.command(trial_cmd_t::CMD_START_TRIAL, 3);
    driver.seen.vehicles.clear();
    driver.seen.statuses.clear();
    driver.pump_until(Duration::from_secs(3), |_| false);
    let log = || std::fs::read_to_string(dir.path().join("sim.log")).unwrap_or_default();
    let ours: Vec<_> = driver
        .seen
        .vehicles
        .iter()
        .filter(|v| v.source == "external_simulator.py" && v.trial_id == 3)
        .collect();
    assert!(
        ours.len() >= 200,
        "{} vehicle states in 3 s\n{}",
        ours.len(),
        log()
    );
    assert!(
        ours.windows(2).all(|w| w[0].x_m < w[1].x_m),
        "the vehicle moves on"
    );
    let status = driver.seen.statuses.last().expect("status");
    assert!(status.road_torque_received > 100, "{status:?}");
    assert!(!status.road_torque_stale, "{status:?}");
    assert_eq!(status.road_torque_rejected, 0, "{status:?}");
    assert!(
        driver.seen.statuses.iter().all(|s| s.fault_flags == 0),
        "no fault: {status:?}"
    );
    driver.command(trial_cmd_t::CMD_STOP_TRIAL, 3);
    drop(sim);
}
