//! The hardware guide's first steps, as written: the command lines of the marked block in
//! tools/docs/hardware.md (the emulator, the nominal calibration, hscd on the hardware set with
//! the shipped example config) run one by one, and hscd comes up IDLE on the hardware set with
//! a connected link, then stops cleanly on Ctrl-C.

use std::os::unix::fs::symlink;
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use hsc_lcmtypes::hsc::status_t;
use lcm::{Lcm, Message, SubscribeOptions};

use crate::support::{bus_url, check, default_signals, hscd_bin, require_netns, serial};

const MARK: &str = "<!-- first-steps:";
/// The link the documented emulator line keeps (it is in the guide, so the test uses it too).
const LINK: &str = "/tmp/hsc-tty";

fn repo() -> PathBuf {
    // This package is tools/rig.
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../..")
}

/// The command lines of the fenced block after the marker (comments and blank lines dropped).
fn documented_lines() -> Vec<String> {
    let doc = repo().join("tools/docs/hardware.md");
    let text = std::fs::read_to_string(&doc).unwrap_or_else(|e| panic!("{}: {e}", doc.display()));
    let (_, after) = text
        .split_once(MARK)
        .unwrap_or_else(|| panic!("{}: no `{MARK}` block", doc.display()));
    let block = after
        .split_once("```sh\n")
        .and_then(|(_, b)| b.split_once("```"))
        .map(|(b, _)| b)
        .unwrap_or_else(|| panic!("{}: no ```sh block after the marker", doc.display()));
    block
        .lines()
        .map(str::trim)
        .filter(|l| !l.is_empty() && !l.starts_with('#'))
        .map(str::to_owned)
        .collect()
}

/// A background process of the sequence, stopped by its pid when the test ends.
struct Bg(Child);

impl Drop for Bg {
    fn drop(&mut self) {
        // SIGTERM first so the emulator removes its link; then make sure.
        // SAFETY: kill on the pid of our own child, not yet reaped.
        unsafe { libc::kill(self.0.id() as i32, libc::SIGTERM) };
        let t0 = Instant::now();
        while t0.elapsed() < Duration::from_secs(3) {
            if let Ok(Some(_)) = self.0.try_wait() {
                return;
            }
            std::thread::sleep(Duration::from_millis(20));
        }
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

#[test]
fn the_hardware_guides_first_steps_run_as_written_against_the_emulator() {
    require_netns();
    let _serial = serial();
    let lines = documented_lines();
    assert_eq!(lines.len(), 3, "the guide's first steps changed: {lines:?}");
    assert!(
        lines[0].starts_with("hsc-bridge-emu ") && lines[0].ends_with(" &"),
        "{lines:?}"
    );
    assert!(lines[1].starts_with("hsc-calibrate nominal "), "{lines:?}");
    assert!(lines[2].starts_with("hscd "), "{lines:?}");

    // A working directory of its own, where the repository's tools/ is where the guide says.
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    symlink(repo().join("tools"), dir.path().join("tools")).unwrap_or_else(|e| panic!("{e}"));
    let bin_dir = hscd_bin()
        .parent()
        .unwrap_or_else(|| panic!("target dir"))
        .to_path_buf();
    let path = format!(
        "{}:{}",
        bin_dir.display(),
        std::env::var("PATH").unwrap_or_default()
    );
    // The documented hscd uses the default bus; this test's own port keeps it apart from the
    // other tests in the namespace.
    let port = 17991;
    let url = bus_url(port);
    let shell = |line: &str| {
        let mut c = Command::new("bash");
        c.arg("-c")
            .arg(line)
            .current_dir(dir.path())
            .env("PATH", &path)
            .env("LCM_DEFAULT_URL", &url)
            .env_remove("HSC_CALIBRATION")
            .env_remove("HSCD_CONFIG");
        default_signals(&mut c);
        c
    };

    // 1. The emulator, in the background (`&`: the line without it, as its own process).
    let _ = std::fs::remove_file(LINK);
    let emu_line = lines[0].trim_end_matches('&').trim_end();
    let emu = Bg(shell(&format!("exec {emu_line}"))
        .stdout(Stdio::null())
        .spawn()
        .unwrap_or_else(|e| panic!("{emu_line}: {e}")));
    let t0 = Instant::now();
    while std::fs::symlink_metadata(LINK).is_err() {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "`{emu_line}` did not make {LINK}"
        );
        std::thread::sleep(Duration::from_millis(20));
    }

    // 2. The nominal calibration.
    let out = shell(&lines[1])
        .output()
        .unwrap_or_else(|e| panic!("{}: {e}", lines[1]));
    check(&out, &lines[1]);
    let cal = dir.path().join("rig.toml");
    let written = std::fs::read_to_string(&cal).unwrap_or_else(|e| panic!("{e}"));
    let shipped = repo().join("tools/examples/hardware/nominal-calibration.toml");
    assert_eq!(
        written,
        std::fs::read_to_string(&shipped).unwrap_or_else(|e| panic!("{e}")),
        "the shipped nominal calibration differs from `hsc-calibrate nominal`'s"
    );

    // 3. hscd on the hardware set: IDLE, hardware driver, link up, no fault.
    let lcm = Lcm::new(&url).unwrap_or_else(|e| panic!("lcm: {e}"));
    let sub = lcm
        .subscribe("HSC_STATUS", SubscribeOptions::unlimited())
        .unwrap_or_else(|e| panic!("subscribe: {e}"));
    let mut hscd = shell(&format!("exec {}", lines[2]))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{}: {e}", lines[2]));
    let mut healthy = 0;
    let mut last: Option<status_t> = None;
    let t0 = Instant::now();
    while healthy < 5 && t0.elapsed() < Duration::from_secs(15) {
        let Ok(Some(m)) = sub.recv_timeout(Duration::from_millis(50)) else {
            continue;
        };
        let Ok(s) = status_t::decode(&m.data) else {
            continue;
        };
        if s.state == status_t::STATE_IDLE
            && s.driver == "hardware"
            && s.link_connected
            && s.fault_flags == 0
        {
            healthy += 1;
        }
        last = Some(s);
    }
    // Ctrl-C, as the guide says.
    // SAFETY: kill on the pid of our own child, not yet reaped.
    unsafe { libc::kill(hscd.id() as i32, libc::SIGINT) };
    let t0 = Instant::now();
    while hscd.try_wait().ok().flatten().is_none() && t0.elapsed() < Duration::from_secs(10) {
        std::thread::sleep(Duration::from_millis(20));
    }
    if hscd.try_wait().ok().flatten().is_none() {
        let _ = hscd.kill();
    }
    let out = hscd
        .wait_with_output()
        .unwrap_or_else(|e| panic!("hscd: {e}"));
    let stderr = String::from_utf8_lossy(&out.stderr);
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert_eq!(
        healthy,
        5,
        "hscd did not report IDLE on a connected hardware link (last status: {:?})\n{stderr}",
        last.map(|s| (s.state, s.driver, s.link_connected, s.fault_flags))
    );
    assert!(out.status.success(), "hscd: {}\n{stderr}", out.status);
    assert!(
        stdout.contains("\"final_state\":\"IDLE\""),
        "summary: {stdout}\n{stderr}"
    );
    drop(emu);
    let _ = std::fs::remove_file(LINK);
}
