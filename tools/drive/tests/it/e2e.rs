//! `hsc-drive run` against a real hscd (simulated set) over LCM.

use std::path::Path;
use std::process::Command;
use std::time::Duration;

use hsc_lcmtypes::hsc::{event_t, status_t, trial_cmd_t, vehicle_state_t};

use crate::support::{
    Driver, Proc, bus_url, hsc_drive, python_types, require_netns, root, serial, spawn, start_hscd,
};

/// hscd takes τ_V and the simulated participant's hands from the bus.
const HSCD_TOML: &str = "[road]\nsource = \"bus\"\n[sim_human]\nsource = \"bus\"\n";

/// The curvy example, cut to `seconds`.
fn scenario(dir: &Path, seconds: f64) -> std::path::PathBuf {
    let text = std::fs::read_to_string(root().join("drive/examples/scenarios/curvy-coop.toml"))
        .expect("example");
    let text = text.replace("duration_s = 60.0", &format!("duration_s = {seconds}"));
    let path = dir.join("scenario.toml");
    std::fs::write(&path, text).expect("write scenario");
    path
}

/// One lockstep driving trial: hscd on the manual clock, hsc-drive in lockstep, this test as
/// the trial driver (arm, start, stop once the world has sent its last block). Returns the
/// vehicle states of the trial and the metrics line hsc-drive wrote.
fn lockstep_trial(port: u16, dir: &Path) -> (Vec<vehicle_state_t>, String) {
    // wheel_tick is made relative to the trial's first tick below: where the trial starts on
    // the daemon's timeline is not the world's business.
    let url = bus_url(port);
    let cfg = dir.join("hscd.toml");
    std::fs::write(&cfg, HSCD_TOML).expect("config");
    let seconds = 6.0;
    let scn = scenario(dir, seconds);
    let metrics = dir.join("metrics.jsonl");
    let mut driver = Driver::new(&url);
    let _hscd = start_hscd(
        &mut driver,
        &url,
        &cfg,
        &["--clock", "manual", "--lockstep"],
        dir,
    );
    let mut drive = spawn(
        Command::new(hsc_drive())
            .arg("run")
            .arg(&scn)
            .args(["--lockstep", "--exit-after-trials", "1", "--lcm-url", &url])
            .arg("--metrics-out")
            .arg(&metrics),
        &dir.join("hsc-drive.log"),
    );
    // hsc-drive subscribes before the trial starts.
    std::thread::sleep(Duration::from_millis(500));
    driver.command(trial_cmd_t::CMD_ARM, 1);
    driver.command(trial_cmd_t::CMD_START_TRIAL, 1);
    let start = |s: &crate::support::Seen| {
        s.events
            .iter()
            .find(|e| e.kind == event_t::KIND_TRIAL_START && e.trial_id == 1)
            .map(|e| e.tick)
    };
    assert!(driver.pump_until(Duration::from_secs(10), |s| start(s).is_some()));
    let t0 = start(&driver.seen).unwrap_or_default();
    let last = t0 + (seconds * 1000.0) as i64 - 1;
    let log = |name: &str| std::fs::read_to_string(dir.join(name)).unwrap_or_default();
    assert!(
        driver.pump_until(Duration::from_secs(60), |s| s
            .wheels
            .iter()
            .any(|w| w.tick >= last)),
        "the trial did not reach tick {last}\nhscd:\n{}\nhsc-drive:\n{}",
        log("hscd.log"),
        log("hsc-drive.log")
    );
    driver.command(trial_cmd_t::CMD_STOP_TRIAL, 1);
    let mut exited = false;
    for _ in 0..100 {
        if let Ok(Some(_)) = drive.0.try_wait() {
            exited = true;
            break;
        }
        driver.pump_until(Duration::from_millis(100), |_| false);
    }
    assert!(
        exited,
        "hsc-drive did not exit after the trial\n{}",
        log("hsc-drive.log")
    );
    let faults: Vec<&event_t> = driver
        .seen
        .events
        .iter()
        .filter(|e| e.kind == event_t::KIND_FAULT || e.kind == event_t::KIND_WARNING)
        .collect();
    assert!(faults.is_empty(), "{faults:?}\n{}", log("hscd.log"));
    let vehicles = driver
        .seen
        .vehicles
        .iter()
        .filter(|v| v.trial_id == 1)
        .map(|v| vehicle_state_t {
            wheel_tick: v.wheel_tick - t0,
            ..v.clone()
        })
        .collect();
    (
        vehicles,
        std::fs::read_to_string(&metrics).expect("metrics written"),
    )
}

/// A vehicle state without its wall-clock stamps (utime, seq: the daemon's manual clock
/// starts at the wall clock).
fn physics(v: &vehicle_state_t) -> vehicle_state_t {
    vehicle_state_t {
        utime: 0,
        seq: 0,
        ..v.clone()
    }
}

#[test]
fn a_lockstep_driving_trial_twice_gives_the_same_vehicle_states() {
    let _g = serial();
    require_netns();
    let (a_dir, b_dir) = (
        tempfile::tempdir().expect("tmp"),
        tempfile::tempdir().expect("tmp"),
    );
    let (a, a_metrics) = lockstep_trial(17841, a_dir.path());
    let (b, b_metrics) = lockstep_trial(17842, b_dir.path());
    // 6 s at 100 Hz, plus the one at the start.
    assert!(a.len() >= 590, "{} vehicle states", a.len());
    let end = a.last().cloned().unwrap_or_default();
    assert!(end.s_m > 100.0, "the vehicle drove on: {end:?}");
    assert!(
        end.lane == 0 && end.flags & vehicle_state_t::COLLISION == 0,
        "{end:?}"
    );
    let a: Vec<_> = a.iter().map(physics).collect();
    let b: Vec<_> = b.iter().map(physics).collect();
    assert_eq!(a.len(), b.len());
    for (i, (x, y)) in a.iter().zip(&b).enumerate() {
        assert_eq!(x, y, "vehicle state {i} differs between the two rehearsals");
    }
    // The metrics are the same but for where each trial started on the daemon's timeline.
    let parse = |m: &str| {
        let mut v: serde_json::Value = serde_json::from_str(m.trim()).expect("metrics json");
        v["first_tick"] = serde_json::Value::Null;
        v
    };
    assert_eq!(parse(&a_metrics), parse(&b_metrics));
    let m = parse(&a_metrics);
    assert_eq!(m["trial_id"], 1);
    assert!(
        m["metrics"]["lane_rms_m"].as_f64().is_some_and(|v| v < 0.5),
        "{m}"
    );
    assert!(
        m["metrics"]["duration_s"]
            .as_f64()
            .is_some_and(|d| (d - 6.0).abs() < 1e-6),
        "{m}"
    );
}

#[test]
fn real_time_world_feeds_hscd_road_torque_and_is_read_by_official_python() {
    let _g = serial();
    require_netns();
    let dir = tempfile::tempdir().expect("tmp");
    let url = bus_url(17843);
    let cfg = dir.path().join("hscd.toml");
    std::fs::write(&cfg, HSCD_TOML).expect("config");
    let scn = scenario(dir.path(), 30.0);
    let mut driver = Driver::new(&url);
    let _hscd = start_hscd(&mut driver, &url, &cfg, &["--duration", "20"], dir.path());
    let _drive: Proc = spawn(
        Command::new(hsc_drive())
            .arg("run")
            .arg(&scn)
            .args(["--lcm-url", &url]),
        &dir.path().join("hsc-drive.log"),
    );
    std::thread::sleep(Duration::from_millis(500));
    driver.command(trial_cmd_t::CMD_ARM, 2);
    driver.command(trial_cmd_t::CMD_START_TRIAL, 2);
    // The official Python module decodes vehicle_state_t while the world runs.
    let py = python_reads_vehicle_states(&url, dir.path());
    driver.seen.vehicles.clear();
    driver.pump_until(Duration::from_secs(2), |_| false);
    let n = driver
        .seen
        .vehicles
        .iter()
        .filter(|v| v.trial_id == 2)
        .count();
    assert!(n >= 150, "{n} vehicle states in 2 s (100 Hz expected)");
    let status: &status_t = driver.seen.statuses.last().expect("status");
    assert!(status.road_torque_received > 0, "{status:?}");
    assert!(!status.road_torque_stale, "road torque fresh: {status:?}");
    assert!(status.sim_human_active, "{status:?}");
    driver.command(trial_cmd_t::CMD_STOP_TRIAL, 2);
    let (count, source, speed) = py;
    assert!(count >= 50, "Python decoded {count} vehicle states in 1 s");
    assert!(source.starts_with("hsc-drive curvy-coop"), "{source}");
    assert!((speed - 20.0).abs() < 1e-9, "{speed}");
}

/// Subscribes with the official `lcm` module and lcm-gen's Python for one second.
fn python_reads_vehicle_states(url: &str, dir: &Path) -> (usize, String, f64) {
    let py = std::env::var("HSC_LCM_PYTHON").expect("HSC_LCM_PYTHON (scripts/test sets it)");
    let dir = python_types(dir);
    let script = format!(
        r#"
import sys, time, lcm
sys.path.insert(0, {dir:?})
from hsc import vehicle_state_t
got = []
lc = lcm.LCM({url:?})
lc.subscribe("HSC_VEHICLE_STATE", lambda ch, data: got.append(vehicle_state_t.decode(data)))
end = time.time() + 1.0
while time.time() < end:
    lc.handle_timeout(50)
last = got[-1]
print(len(got), last.source, repr(last.speed_m_s), sep="\t")
"#,
        dir = dir.display().to_string(),
    );
    let out = Command::new(py)
        .arg("-c")
        .arg(script)
        .output()
        .expect("python");
    assert!(
        out.status.success(),
        "python: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    let mut f = text.trim().split('\t');
    let count = f.next().and_then(|v| v.parse().ok()).unwrap_or(0);
    let source = f.next().unwrap_or_default().to_owned();
    let speed = f.next().and_then(|v| v.parse().ok()).unwrap_or(f64::NAN);
    (count, source, speed)
}
