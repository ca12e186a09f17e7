//! Kills mid-trial: `hscd` SIGKILLed while `hsc-log record` records it, and `hsc-log` itself
//! SIGKILLed mid-record. Every log must read to its last event with our reader
//! (`lcm::log::LogReader`: no garbage skipped, at most a cut-short final event) and with the
//! official one (Python `lcm.EventLog`, `HSC_LCM_PYTHON`), both seeing the same events.
//!
//! `hsc-trial` killed mid-protocol and resumed (no trial run twice or skipped) is tested in
//! `tools/tests/it/hsc_trial.rs::resumes_after_sigkill_with_no_trial_run_twice_or_skipped`.
//!
//! Needs the `hsc-log` binary next to hscd (`cargo build --workspace`, which `scripts/test`
//! does first) and the official Python lcm: both missing → the test panics, never skips.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::Duration;

use lcm::log::LogReader;

fn hsc_log_exe() -> PathBuf {
    // target/<profile>/deps/<this test> → target/<profile>/hsc-log
    let exe = std::env::current_exe().unwrap_or_else(|e| panic!("current_exe: {e}"));
    let dir = exe
        .parent()
        .and_then(Path::parent)
        .unwrap_or_else(|| panic!("no target dir above {}", exe.display()));
    let p = dir.join("hsc-log");
    assert!(
        p.is_file(),
        "{} not built: run `cargo build -p hsc-tools --bin hsc-log` (scripts/test builds the \
         whole workspace first)",
        p.display()
    );
    p
}

fn python() -> String {
    std::env::var("HSC_LCM_PYTHON").unwrap_or_else(|_| {
        panic!(
            "HSC_LCM_PYTHON is not set: this test reads logs with the official Python lcm. \
             Run scripts/test, or export HSC_LCM_PYTHON=/tmp/lcmvenv/bin/python"
        )
    })
}

/// A running `hsc-log record`, returned once it says it is recording.
fn record(url: &str, out: &Path) -> Child {
    let mut child = Command::new(hsc_log_exe())
        .args(["record", "--lcm-url", url, "--channel", "HSC_.*", "-o"])
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("starting hsc-log record: {e}"));
    let stderr = child.stderr.take();
    let (tx, rx) = std::sync::mpsc::channel();
    std::thread::spawn(move || {
        let Some(stderr) = stderr else { return };
        for line in BufReader::new(stderr).lines().map_while(Result::ok) {
            if line.starts_with("recording ") {
                let _ = tx.send(());
            }
        }
    });
    rx.recv_timeout(Duration::from_secs(20))
        .unwrap_or_else(|_| panic!("hsc-log record did not start"));
    child
}

fn signal(pid: u32, sig: i32) {
    // SAFETY: kill(2) on a child of ours that has not been reaped.
    let rc = unsafe { libc::kill(pid as i32, sig) };
    assert_eq!(rc, 0, "kill({pid}, {sig})");
}

#[derive(Debug, PartialEq, Eq)]
struct Read {
    events: u64,
    last: Option<(String, i64, usize)>,
}

/// Our reader: every event up to the last; garbage is a failure, a cut-short tail is not.
fn read_ours(path: &Path) -> (Read, Option<u64>) {
    let mut r = LogReader::open(path).unwrap_or_else(|e| panic!("open {}: {e}", path.display()));
    let mut last = None;
    loop {
        match r.next_event() {
            Ok(Some(e)) => last = Some((e.channel, e.timestamp_us, e.data.len())),
            Ok(None) => break,
            Err(e) => panic!("our reader failed on {}: {e}", path.display()),
        }
    }
    let s = r.stats().clone();
    assert_eq!(
        (s.skipped_bytes, s.resyncs),
        (0, 0),
        "{}: garbage inside the log",
        path.display()
    );
    (
        Read {
            events: s.events,
            last,
        },
        s.truncated_tail,
    )
}

fn read_official(path: &Path) -> Read {
    const SCRIPT: &str = r#"
import json, sys, lcm
n, last = 0, None
for ev in lcm.EventLog(sys.argv[1], "r"):
    n += 1
    last = [ev.channel, ev.timestamp, len(ev.data)]
print(json.dumps({"events": n, "last": last}))
"#;
    let out = Command::new(python())
        .args(["-c", SCRIPT])
        .arg(path)
        .output()
        .unwrap_or_else(|e| panic!("python: {e}"));
    assert!(
        out.status.success(),
        "official reader failed on {}: {}",
        path.display(),
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout)
        .unwrap_or_else(|e| panic!("python output: {e}: {:?}", out.stdout));
    let last = v["last"].as_array().map(|a| {
        (
            a[0].as_str().unwrap_or_default().to_owned(),
            a[1].as_i64().unwrap_or_default(),
            a[2].as_u64().unwrap_or_default() as usize,
        )
    });
    Read {
        events: v["events"].as_u64().unwrap_or_default(),
        last,
    }
}

fn both_read_to_the_end(path: &Path, min_events: u64) -> Read {
    let (ours, tail) = read_ours(path);
    let official = read_official(path);
    println!(
        "{}: {} events, last {:?}, cut-short tail at {tail:?}",
        path.display(),
        ours.events,
        ours.last
    );
    assert_eq!(
        ours,
        official,
        "{}: our reader vs lcm.EventLog",
        path.display()
    );
    assert!(
        ours.events >= min_events,
        "{}: only {} events (tail cut at {tail:?})",
        path.display(),
        ours.events
    );
    ours
}

#[test]
fn sigkill_hscd_mid_trial_leaves_the_log_readable() {
    let _bus = crate::common::bus_shared();
    crate::common::require_netns();
    let url = crate::common::url(17794);
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    let log = dir.path().join("kill-hscd.lcm");
    let rec = record(&url, &log);
    let daemon = crate::common::Daemon::start(&url, &["--sim-scenario", "paper-coop"]);
    let mut bus = crate::common::Bus::new(&url);
    bus.wait_ready();
    // Mid-trial: the trial starts at tick 0; a second of it, then SIGKILL (no shutdown path).
    let ok = bus.pump_until(Duration::from_secs(20), |s| s.authority.len() >= 10);
    assert!(ok, "no controller steps from hscd");
    let last_tick_seen = bus.seen.wheel.last().map(|w| w.tick).unwrap_or_default();
    daemon.signal(libc::SIGKILL);
    let fin = daemon.wait(Duration::from_secs(10));
    assert_eq!(
        std::os::unix::process::ExitStatusExt::signal(&fin.status),
        Some(libc::SIGKILL)
    );
    // hsc-log outlives hscd; stop it in order and read what it wrote.
    std::thread::sleep(Duration::from_millis(300));
    signal(rec.id(), libc::SIGINT);
    let out = rec
        .wait_with_output()
        .unwrap_or_else(|e| panic!("hsc-log: {e}"));
    assert!(out.status.success(), "hsc-log record: {:?}", out.status);
    let read = both_read_to_the_end(&log, last_tick_seen as u64 / 2);
    // hscd's last datagrams are in the log: its final wheel state is at least as late as the
    // last one we saw before the kill.
    let mut r = LogReader::open(&log).unwrap_or_else(|e| panic!("{e}"));
    let mut last_wheel_tick = -1;
    while let Ok(Some(e)) = r.next_event() {
        if e.channel == "HSC_WHEEL_STATE" {
            use lcm::Message;
            if let Ok(w) = hsc_lcmtypes::hsc::wheel_state_t::decode(&e.data) {
                last_wheel_tick = w.tick;
            }
        }
    }
    assert!(
        last_wheel_tick >= last_tick_seen,
        "log ends at wheel tick {last_wheel_tick}, we saw {last_tick_seen} before the kill ({read:?})"
    );
}

#[test]
fn sigkill_hsc_log_mid_record_leaves_the_log_readable() {
    let _bus = crate::common::bus_shared();
    crate::common::require_netns();
    let url = crate::common::url(17795);
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    let daemon = crate::common::Daemon::start(&url, &["--sim-scenario", "paper-coop"]);
    let mut bus = crate::common::Bus::new(&url);
    bus.wait_ready();
    // Three kills at different moments of the 0.5 s flush cycle (the file is cut wherever the
    // kernel had it: at worst inside an event).
    for (i, ms) in [700u64, 1100, 1450].into_iter().enumerate() {
        let log = dir.path().join(format!("kill-log-{i}.lcm"));
        let rec = record(&url, &log);
        std::thread::sleep(Duration::from_millis(ms));
        signal(rec.id(), libc::SIGKILL);
        let out = rec
            .wait_with_output()
            .unwrap_or_else(|e| panic!("hsc-log: {e}"));
        assert_eq!(
            std::os::unix::process::ExitStatusExt::signal(&out.status),
            Some(libc::SIGKILL)
        );
        // At 1 kHz of wheel states alone, anything flushed holds hundreds of events.
        both_read_to_the_end(&log, 100);
    }
    daemon.signal(libc::SIGINT);
    let fin = daemon.wait(Duration::from_secs(20));
    assert!(fin.status.success(), "hscd: {}", fin.stderr);
}
