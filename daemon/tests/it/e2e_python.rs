//! hscd with the official peer: the Python `lcm` module and the Python types official lcm-gen
//! generates from lcmtypes/hsc/*.lcm. `lcmtypes/examples/python_client.py` drives a trial
//! (ARM, START_TRIAL, intents every Ts, STOP, DISARM, each acknowledged), while an official
//! listener decodes HSC_AUTHORITY, HSC_STATUS and HSC_WHEEL_STATE; our own decoder sees the
//! same authority messages with the same values.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::Duration;

use crate::common::{Bus, Daemon, require_netns, url};

fn env_path(var: &str) -> PathBuf {
    match std::env::var_os(var) {
        Some(v) if !v.is_empty() => PathBuf::from(v),
        _ => panic!(
            "{var} is not set: this test needs the official LCM 1.5.3 peer. scripts/test exports \
             it; locally: export HSC_LCM_PYTHON=/tmp/lcmvenv/bin/python HSC_LCM_BIN=/tmp/lcmvenv/bin"
        ),
    }
}

fn generate_python_types(out: &Path) {
    let lcm_gen = env_path("HSC_LCM_BIN").join("lcm-gen");
    let schemas = Path::new(env!("CARGO_MANIFEST_DIR")).join("../lcmtypes/hsc");
    let mut files: Vec<PathBuf> = std::fs::read_dir(&schemas)
        .unwrap_or_else(|e| panic!("{}: {e}", schemas.display()))
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.extension().is_some_and(|x| x == "lcm"))
        .collect();
    files.sort();
    let st = Command::new(&lcm_gen)
        .arg("-p")
        .arg("--ppath")
        .arg(out)
        .args(&files)
        .status()
        .unwrap_or_else(|e| panic!("{}: {e}", lcm_gen.display()));
    assert!(st.success(), "official lcm-gen failed");
}

const LISTENER: &str = r#"
import json, sys, time
sys.path.insert(0, sys.argv[1])
import lcm
from hsc import authority_t, status_t, wheel_state_t
lc = lcm.LCM(sys.argv[2])
seen = {"authority": [], "status": [], "wheel": 0, "wheel_running": 0}
def on_auth(ch, data):
    m = authority_t.decode(data)
    seen["authority"].append({"step": m.step, "tick": m.tick, "k_a": repr(m.k_a_nm_per_rad),
                              "b_a": repr(m.b_a_nms_per_rad), "trial_id": m.trial_id,
                              "k_h": m.k_h_nm_per_rad})
def on_status(ch, data):
    m = status_t.decode(data)
    seen["status"].append({"version": m.version, "driver": m.driver, "state": m.state,
                           "hash": m.config_hash, "period_us": m.period_us})
def on_wheel(ch, data):
    m = wheel_state_t.decode(data)
    seen["wheel"] += 1
    if m.state == status_t.STATE_RUNNING:
        seen["wheel_running"] += 1
lc.subscribe("HSC_AUTHORITY", on_auth)
lc.subscribe("HSC_STATUS", on_status)
lc.subscribe("HSC_WHEEL_STATE", on_wheel)
print("LISTENING", flush=True)
end = time.monotonic() + float(sys.argv[3])
while time.monotonic() < end:
    lc.handle_timeout(20)
print(json.dumps(seen))
"#;

#[test]
fn official_python_client_drives_a_trial_and_reads_the_daemon() {
    let _bus = crate::common::bus_shared();
    require_netns();
    let python = env_path("HSC_LCM_PYTHON");
    let types = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    generate_python_types(types.path());
    let u = url(17731);
    let mut bus = Bus::new(&u);
    let d = Daemon::start(&u, &["--duration", "30"]);
    bus.wait_ready();

    let listener = Command::new(&python)
        .arg("-c")
        .arg(LISTENER)
        .arg(types.path())
        .arg(&u)
        .arg("5")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("python listener: {e}"));
    // Give the listener time to subscribe before the trial starts.
    std::thread::sleep(Duration::from_millis(700));
    let client =
        Path::new(env!("CARGO_MANIFEST_DIR")).join("../lcmtypes/examples/python_client.py");
    let out = Command::new(&python)
        .arg(&client)
        .arg("--types")
        .arg(types.path())
        .args(["--duration", "2", "--trial-id", "11", "--url", &u])
        .output()
        .unwrap_or_else(|e| panic!("python_client.py: {e}"));
    let stdout = String::from_utf8_lossy(&out.stdout).to_string();
    if !out.status.success() {
        d.signal(libc::SIGTERM);
        let done = d.wait(Duration::from_secs(10));
        panic!(
            "python_client.py failed: {stdout}\n{}\nhscd: {}",
            String::from_utf8_lossy(&out.stderr),
            done.stderr
        );
    }
    for verdict in [
        "command 1 (seq",
        "command 3 (seq",
        "command 4 (seq",
        "command 2 (seq",
    ] {
        let line = stdout
            .lines()
            .find(|l| l.starts_with(verdict))
            .unwrap_or_else(|| panic!("no `{verdict}` line: {stdout}"));
        assert!(line.contains(") accepted"), "{line}");
    }
    let received: u64 = stdout
        .lines()
        .find_map(|l| l.strip_suffix(" wheel states received"))
        .and_then(|n| n.trim().parse().ok())
        .unwrap_or_else(|| panic!("no wheel count: {stdout}"));
    assert!(
        received > 1000,
        "{received} wheel states in a 2 s trial at 1 kHz"
    );

    let lout = listener
        .wait_with_output()
        .unwrap_or_else(|e| panic!("listener: {e}"));
    let lstdout = String::from_utf8_lossy(&lout.stdout).to_string();
    assert!(
        lout.status.success(),
        "listener: {lstdout}\n{}",
        String::from_utf8_lossy(&lout.stderr)
    );
    let json = lstdout
        .lines()
        .find(|l| l.starts_with('{'))
        .unwrap_or_else(|| panic!("listener printed no JSON: {lstdout}"));
    let seen: serde_json::Value = serde_json::from_str(json).unwrap_or_else(|e| panic!("{e}"));
    let auth = seen["authority"].as_array().cloned().unwrap_or_default();
    assert!(auth.len() >= 10, "official decode of HSC_AUTHORITY: {json}");
    assert!(auth.iter().all(|a| a["trial_id"] == 11), "{json}");
    // The client's first intent follows the START_TRIAL answer; from then on Z_H is its K_H.
    assert!(auth[2..].iter().all(|a| a["k_h"] == 1.0), "{json}");
    let status = seen["status"].as_array().cloned().unwrap_or_default();
    assert!(!status.is_empty());
    assert!(status.iter().all(|s| {
        s["driver"] == "sim"
            && s["version"]
                .as_str()
                .is_some_and(|v| v.starts_with("hscd "))
            && s["period_us"] == 1000.0
    }));
    assert!(seen["wheel_running"].as_u64().unwrap_or(0) > 1000, "{json}");

    // Our decoder saw the same authority messages with the same values (bit for bit: repr).
    bus.pump_until(Duration::from_millis(300), |_| false);
    for a in &auth {
        let step = a["step"].as_i64().unwrap_or(-1);
        let ours = bus
            .seen
            .authority
            .iter()
            .find(|m| m.step == step && m.trial_id == 11)
            .unwrap_or_else(|| panic!("step {step} not seen by our decoder"));
        let py_k: f64 = a["k_a"]
            .as_str()
            .and_then(|s| s.parse().ok())
            .unwrap_or(f64::NAN);
        let py_b: f64 = a["b_a"]
            .as_str()
            .and_then(|s| s.parse().ok())
            .unwrap_or(f64::NAN);
        assert_eq!(ours.k_a_nm_per_rad.to_bits(), py_k.to_bits(), "step {step}");
        assert_eq!(
            ours.b_a_nms_per_rad.to_bits(),
            py_b.to_bits(),
            "step {step}"
        );
        assert_eq!(ours.tick, a["tick"].as_i64().unwrap_or(-1));
    }
    d.signal(libc::SIGTERM);
    let done = d.wait(Duration::from_secs(10));
    assert!(done.status.success(), "{}", done.stderr);
}
