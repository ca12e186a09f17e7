//! The hardware driver set against `hsc-bridge-emu` on a pseudo-terminal: handshake, samples,
//! torque, round-trip statistics, the device watchdog, and every injected link fault ending in
//! zero torque with the motor left disabled.

use crate::support::{hscd_bin, require_netns, serial};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use hsc_drivers::hardware::{HardwareCalibration, HardwareConfig, HardwareSet, LinkStats};
use hsc_drivers::{DriverSet, Encoder, Error as _, ErrorKind, GripForce, Motor};

// Every test here runs real-time processes (the emulator, hscd) under `serial()`: one at a
// time, or a loaded 2-core machine turns scheduling hiccups into link faults.

struct Emu {
    child: Child,
    dir: tempfile::TempDir,
}

impl Emu {
    fn start(extra: &[&str]) -> Self {
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
        let link = dir.path().join("tty");
        let trace = dir.path().join("trace.csv");
        let child = Command::new(env!("CARGO_BIN_EXE_hsc-bridge-emu"))
            .arg("--link")
            .arg(&link)
            .arg("--trace")
            .arg(&trace)
            .args(["--duration", "30", "-q"])
            .args(extra)
            .stdout(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("spawning hsc-bridge-emu: {e}"));
        let t0 = Instant::now();
        while std::fs::symlink_metadata(&link).is_err() {
            assert!(
                t0.elapsed() < Duration::from_secs(10),
                "emulator did not come up"
            );
            std::thread::sleep(Duration::from_millis(10));
        }
        Self { child, dir }
    }

    fn link(&self) -> PathBuf {
        self.dir.path().join("tty")
    }

    /// Stops the emulator and returns its trace rows (t_s, enabled, setpoint_ma, torque_nm,
    /// angle_rad, latched, note).
    fn finish(mut self) -> Vec<Vec<String>> {
        // SIGTERM (our own child, by pid) so that the trace is flushed.
        // SAFETY: kill on the pid of a child we spawned and have not reaped.
        unsafe { libc::kill(self.child.id() as i32, libc::SIGTERM) };
        let _ = self.child.wait();
        read_trace(&self.dir.path().join("trace.csv"))
    }
}

impl Drop for Emu {
    fn drop(&mut self) {
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

fn read_trace(p: &Path) -> Vec<Vec<String>> {
    let text = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("trace: {e}"));
    text.lines()
        .skip(1)
        .map(|l| l.split(',').map(str::to_owned).collect())
        .collect()
}

fn hw(emu: &Emu) -> HardwareSet {
    hw_with(emu, Duration::from_millis(250), Duration::from_millis(100))
}

/// [`hw`] with the link's sample timeout and the device's command watchdog given: a test whose
/// behaviour under test is no timeout takes ones longer than a loaded machine's host stalls
/// (0.45 s and 1.7 s seen at loads 5-11).
fn hw_with(emu: &Emu, sample_timeout: Duration, watchdog: Duration) -> HardwareSet {
    let mut cfg = HardwareConfig::new(emu.link(), HardwareCalibration::nominal());
    // A loaded CI machine: allow scheduling hiccups without calling them faults.
    cfg.link.sample_timeout_us = u64::try_from(sample_timeout.as_micros()).unwrap_or(u64::MAX);
    cfg.link.max_sample_gap = 100;
    cfg.watchdog_ms = u16::try_from(watchdog.as_millis()).unwrap_or(u16::MAX);
    let mut set = HardwareSet::start(cfg).unwrap_or_else(|e| panic!("start: {e}"));
    set.wait_ready(Duration::from_secs(10))
        .unwrap_or_else(|e| panic!("ready: {e}"));
    set
}

/// Runs a 1 kHz "control loop" for `dur`: reads both sensors, commands `torque(t)`. Returns
/// the first motor error, the number of encoder errors and the last angle. Every handle call
/// must return at once, whatever the link does (the IO thread owns the port): a call that
/// waited (the thread gave up the CPU: a voluntary context switch) and took longer than 20 ms
/// fails the test. One that was only preempted (a loaded machine's other processes took the
/// CPU) did not block, however long it took.
fn drive(
    set: &mut HardwareSet,
    dur: Duration,
    torque: impl Fn(f64) -> f64,
) -> (Option<ErrorKind>, usize, f64) {
    let t0 = Instant::now();
    let (mut motor_err, mut enc_err, mut angle) = (None, 0, f64::NAN);
    let (mut slowest, mut slowest_waiting) = (Duration::ZERO, Duration::ZERO);
    while t0.elapsed() < dur {
        let waits0 = voluntary_switches();
        let call = Instant::now();
        match set.encoder().read() {
            Ok(r) => angle = r.angle_rad,
            Err(_) => enc_err += 1,
        }
        let _ = set.grip().read_n();
        if let Err(e) = set
            .motor()
            .set_torque_nm(torque(t0.elapsed().as_secs_f64()))
            && motor_err.is_none()
        {
            motor_err = Some(e.kind());
        }
        let took = call.elapsed();
        slowest = slowest.max(took);
        if voluntary_switches() > waits0 {
            slowest_waiting = slowest_waiting.max(took);
        }
        std::thread::sleep(Duration::from_millis(1));
    }
    assert!(
        slowest_waiting < Duration::from_millis(20),
        "a driver call blocked for {slowest_waiting:?} (slowest call {slowest:?})"
    );
    (motor_err, enc_err, angle)
}

/// This thread's voluntary context switches so far: each is a wait (sleep, I/O, a contended
/// lock), unlike a preemption.
fn voluntary_switches() -> i64 {
    // SAFETY: a zeroed rusage is a valid value; getrusage only writes it.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    // SAFETY: RUSAGE_THREAD with a pointer to our own struct.
    let rc = unsafe { libc::getrusage(libc::RUSAGE_THREAD, &mut ru) };
    assert_eq!(rc, 0, "getrusage: {}", std::io::Error::last_os_error());
    ru.ru_nvcsw
}

fn last_rows_disabled(rows: &[Vec<String>], n: usize) {
    assert!(rows.len() > n, "trace too short");
    for r in &rows[rows.len() - n..] {
        assert_eq!(r[1], "0", "device still enabled at t={}", r[0]);
        assert_eq!(r[2], "0", "set-point not zero at t={}", r[0]);
        let torque: f64 = r[3].parse().unwrap_or(f64::NAN);
        assert!(torque.abs() < 1e-3, "torque {torque} at t={}", r[0]);
    }
}

#[test]
fn handshake_samples_torque_and_round_trip() {
    let _serial = serial();
    let emu = Emu::start(&[]);
    let mut set = hw_with(&emu, Duration::from_secs(2), Duration::from_secs(1));
    assert_eq!(set.name(), "hardware");
    let r0 = set.encoder().read().unwrap_or_else(|e| panic!("read: {e}"));
    assert!(r0.angle_rad.abs() < 0.01);
    let grip = set.grip().read_n().unwrap_or_else(|e| panic!("grip: {e}"));
    assert!(grip.is_finite() && grip >= 0.0);
    // Disabled: commands are dropped, the wheel stays where the human holds it.
    let (err, _, a) = drive(&mut set, Duration::from_millis(200), |_| 2.0);
    assert_eq!(err, None);
    assert!(a.abs() < 0.01, "moved while disabled: {a}");
    set.motor()
        .enable()
        .unwrap_or_else(|e| panic!("enable: {e}"));
    // +0.5 N·m against the simulated hand (K_H = 1 N·m/rad): the wheel settles near +0.5 rad.
    let (err, enc_err, a) = drive(&mut set, Duration::from_millis(1500), |_| 0.5);
    assert_eq!(err, None);
    assert_eq!(enc_err, 0);
    assert!((0.3..0.7).contains(&a), "angle {a}");
    let measured = set.measured_wheel_torque_nm().unwrap_or(f64::NAN);
    assert!((measured - 0.5).abs() < 0.02, "measured torque {measured}");
    let st = set.stats().snapshot();
    // Samples and commands flow both ways. How many depends on how often this loop got the CPU
    // (a loaded CI machine ran it at half rate: 797 frames in 1.7 s), so the bound is loose.
    assert!(st.samples > 200 && st.frames_tx > 200, "{st:?}");
    assert_eq!(st.crc_errors + st.frame_errors, 0);
    // The round trip is measured; its mean only bounded well above a loaded machine's
    // (one host stall of 1.7 s among ~150 samples adds 11 ms to it).
    assert!(st.rtt_samples > 100 && st.rtt_mean_us > 0.0, "{st}");
    assert!(st.rtt_mean_us < 100_000.0, "{st}");
    set.motor()
        .disable()
        .unwrap_or_else(|e| panic!("disable: {e}"));
    std::thread::sleep(Duration::from_millis(50));
    drop(set);
    let rows = emu.finish();
    assert!(
        rows.iter().any(|r| r[2] != "0"),
        "torque never reached the device"
    );
    last_rows_disabled(&rows, 5);
}

#[test]
fn device_watchdog_cuts_torque_when_commands_stop() {
    let _serial = serial();
    let emu = Emu::start(&[]);
    let mut set = hw(&emu);
    set.motor()
        .enable()
        .unwrap_or_else(|e| panic!("enable: {e}"));
    let (err, _, _) = drive(&mut set, Duration::from_millis(300), |_| 0.5);
    assert_eq!(err, None);
    // The "loop" stops commanding (hung): the device's 100 ms watchdog trips.
    std::thread::sleep(Duration::from_millis(400));
    let e = set
        .motor()
        .set_torque_nm(0.5)
        .err()
        .unwrap_or_else(|| panic!("motor kept running after the watchdog"));
    assert_eq!(e.kind(), ErrorKind::Fault, "{e}");
    // Latched until an explicit enable.
    assert!(set.motor().set_torque_nm(0.5).is_ok()); // disabled now: dropped, not an error
    drop(set);
    let rows = emu.finish();
    assert!(
        rows.iter().any(|r| r[6] == "watchdog"),
        "no watchdog trip in the trace"
    );
    last_rows_disabled(&rows, 5);
}

/// Runs torque through the link, injects `fault` 0.5 s after enabling, and checks that the
/// driver reports it, the device ends at zero torque, and nothing re-enables it.
fn link_fault_ends_safe(fault: &str, seen: impl Fn(&LinkStats) -> bool) {
    let _serial = serial();
    let emu = Emu::start(&["--fault", fault]);
    let mut set = hw(&emu);
    set.motor()
        .enable()
        .unwrap_or_else(|e| panic!("enable: {e}"));
    let (err, enc_err, _) = drive(&mut set, Duration::from_millis(2500), |_| 0.5);
    let kind = err.unwrap_or_else(|| panic!("{fault}: the motor never failed"));
    assert_ne!(kind, ErrorKind::OutOfRange, "{fault}");
    assert!(enc_err > 0, "{fault}: the encoder never reported the fault");
    let st = set.stats().snapshot();
    assert!(st.fault_events > 0, "{fault}: {st}");
    assert!(seen(&st), "{fault}: not what the statistics show: {st}");
    // After the fault window the link is healthy again, but torque stays off until enable.
    let (err, _, _) = drive(&mut set, Duration::from_millis(300), |_| 0.5);
    assert_eq!(err, None, "{fault}: disabled motor should drop commands");
    assert!(
        set.stats().condition().is_none(),
        "{fault}: link did not recover"
    );
    drop(set);
    let rows = emu.finish();
    last_rows_disabled(&rows, 20);
}

#[test]
fn crc_burst_is_a_fault_and_ends_at_zero_torque() {
    link_fault_ends_safe("crc@0.5+0.3", |st| st.crc_errors > 10);
}

#[test]
fn dropped_frames_are_a_fault_and_end_at_zero_torque() {
    link_fault_ends_safe("drop@0.5+0.3", |st| st.missing_samples > 50);
}

#[test]
fn stalled_device_is_a_fault_and_ends_at_zero_torque() {
    // A stalled device sends nothing, but its sample counter runs on.
    link_fault_ends_safe("stall@0.5+0.4", |st| {
        st.missing_samples > 50 && st.crc_errors == 0
    });
}

#[test]
fn unplugged_device_reconnects_without_torque() {
    let _serial = serial();
    let emu = Emu::start(&["--fault", "unplug@0.5+0.5"]);
    let mut set = hw(&emu);
    set.motor()
        .enable()
        .unwrap_or_else(|e| panic!("enable: {e}"));
    let (err, _, _) = drive(&mut set, Duration::from_millis(2500), |_| 0.5);
    assert_eq!(err, Some(ErrorKind::Disconnected));
    let st = set.stats().snapshot();
    assert_eq!(st.reconnects, 1, "{st}");
    assert!(set.stats().condition().is_none(), "not reconnected");
    // Torque again only after an explicit enable.
    set.motor()
        .enable()
        .unwrap_or_else(|e| panic!("re-enable: {e}"));
    let (err, _, _) = drive(&mut set, Duration::from_millis(300), |_| 0.5);
    assert_eq!(err, None);
    set.motor().disable().ok();
    std::thread::sleep(Duration::from_millis(50));
    drop(set);
    let rows = emu.finish();
    // Enabled before the unplug, disabled from the unplug until the explicit re-enable.
    let t_of = |r: &Vec<String>| r[0].parse::<f64>().unwrap_or(f64::NAN);
    let first_on = rows
        .iter()
        .find(|r| r[1] == "1")
        .map(t_of)
        .unwrap_or(f64::NAN);
    let off_window: Vec<_> = rows
        .iter()
        .filter(|r| (first_on + 0.6..first_on + 2.4).contains(&t_of(r)))
        .collect();
    assert!(!off_window.is_empty());
    assert!(
        off_window.iter().all(|r| r[1] == "0"),
        "re-enabled on its own"
    );
    assert!(
        rows.iter()
            .filter(|r| t_of(r) > first_on + 2.5)
            .any(|r| r[1] == "1")
    );
    last_rows_disabled(&rows, 5);
}

#[test]
fn version_mismatch_is_refused() {
    let _serial = serial();
    let emu = Emu::start(&["--protocol-version", "9"]);
    let mut cfg = HardwareConfig::new(emu.link(), HardwareCalibration::nominal());
    cfg.reopen_interval_us = 50_000;
    let mut set = HardwareSet::start(cfg).unwrap_or_else(|e| panic!("start: {e}"));
    let e = set
        .wait_ready(Duration::from_secs(2))
        .err()
        .unwrap_or_else(|| panic!("an incompatible device was accepted"));
    assert!(e.to_string().contains("version 9"), "{e}");
    let r = set.encoder().read();
    assert!(r.is_err());
    assert!(set.motor().enable().is_err());
}

// --- hscd on the hardware set against the emulator ------------------------------------------

use hsc_lcmtypes::hsc::{authority_t, event_t, status_t, wheel_state_t};
use lcm::{Lcm, Message, SubscribeOptions};

#[derive(Default)]
struct Seen {
    authority: Vec<authority_t>,
    status: Vec<status_t>,
    events: Vec<event_t>,
    wheel: Vec<wheel_state_t>,
}

struct HscdRun {
    summary: serde_json::Value,
    seen: Seen,
    stderr: String,
}

const HW_TOML: &str = "\
[loop]
rate_hz = 250
[watchdog]
encoder_timeout_s = 0.2
grip_timeout_s = 0.3
motor_command_timeout_s = 0.2
bridge_heartbeat_timeout_s = 0.3
# A host stall on the shared test machine is not the behaviour under test.
overrun_fault_s = 2.0
[publish]
wheel_state_decimation = 25
";

/// [`HW_TOML`]'s watchdog for a run whose behaviour under test is not a link fault (a trial
/// against the simulated set, the road torque's clip): a host stall of the loaded test machine
/// (0.45 s and 1.7 s seen at loads 5-11) is then no fault either. The link-fault tests keep
/// the short timeouts their injected faults must trip within the run.
const STALL_TOLERANT_WATCHDOG: [(&str, &str); 4] = [
    ("encoder_timeout_s = 0.2", "encoder_timeout_s = 2.0"),
    ("grip_timeout_s = 0.3", "grip_timeout_s = 2.0"),
    (
        "motor_command_timeout_s = 0.2",
        "motor_command_timeout_s = 1.0",
    ),
    (
        "bridge_heartbeat_timeout_s = 0.3",
        "bridge_heartbeat_timeout_s = 2.0",
    ),
];

/// [`HW_TOML`], stall-tolerant when `tolerant` ([`STALL_TOLERANT_WATCHDOG`]).
fn hw_toml(tolerant: bool) -> String {
    let mut t = HW_TOML.to_owned();
    if tolerant {
        for (short, long) in STALL_TOLERANT_WATCHDOG {
            assert!(t.contains(short), "{short}");
            t = t.replace(short, long);
        }
    }
    t
}

/// Runs hscd with `--sim-scenario scenario --duration duration_s` on its own bus; `hardware`:
/// on the emulator at `link` (realtime clock), else on the simulated set (manual clock).
/// `tolerant`: the stall-tolerant watchdog ([`STALL_TOLERANT_WATCHDOG`]).
fn run_hscd(
    port: u16,
    scenario: &str,
    duration_s: f64,
    hardware: Option<&Path>,
    tolerant: bool,
) -> HscdRun {
    run_hscd_with(port, scenario, duration_s, hardware, tolerant, "")
}

/// [`run_hscd`] with `extra_toml` appended to the config.
fn run_hscd_with(
    port: u16,
    scenario: &str,
    duration_s: f64,
    hardware: Option<&Path>,
    tolerant: bool,
    extra_toml: &str,
) -> HscdRun {
    require_netns();
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    let cfg = dir.path().join("hscd.toml");
    let cal = dir.path().join("rig.toml");
    let mut toml = hw_toml(tolerant);
    if let Some(link) = hardware {
        // The calibration file through its config key (HSC_CALIBRATION would override it).
        toml += &format!(
            "[drivers]\nset = \"hardware\"\n[drivers.hardware]\ndevice = \"{}\"\n\
             calibration = \"{}\"\n",
            link.display(),
            cal.display()
        );
    }
    toml += extra_toml;
    std::fs::write(&cfg, toml).unwrap_or_else(|e| panic!("{e}"));
    HardwareCalibration::nominal()
        .save(&cal)
        .unwrap_or_else(|e| panic!("{e}"));
    let url = format!("udpm://239.255.76.67:{port}?ttl=0");
    let lcm = Lcm::new(&url).unwrap_or_else(|e| panic!("lcm: {e}"));
    let sub = lcm
        .subscribe(
            "HSC_AUTHORITY|HSC_STATUS|HSC_EVENT|HSC_WHEEL_STATE",
            SubscribeOptions::unlimited(),
        )
        .unwrap_or_else(|e| panic!("subscribe: {e}"));
    let dur = duration_s.to_string();
    let clock = if hardware.is_some() {
        "realtime"
    } else {
        "manual"
    };
    let mut child = Command::new(hscd_bin())
        .args(["--config"])
        .arg(&cfg)
        .args([
            "--lcm-url",
            &url,
            "--clock",
            clock,
            "--sim-scenario",
            scenario,
        ])
        .args(["--duration", &dur])
        .env_remove("HSC_CALIBRATION")
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("spawning hscd: {e}"));
    let mut seen = Seen::default();
    // Collects until `until`, or until `done` says to stop early; true when a message came.
    let collect = |seen: &mut Seen, until: Instant, done: &mut dyn FnMut() -> bool| {
        let mut any = false;
        while Instant::now() < until && !done() {
            let Ok(Some(m)) = sub.recv_timeout(Duration::from_millis(20)) else {
                continue;
            };
            any = true;
            match m.channel.as_str() {
                "HSC_AUTHORITY" => seen.authority.extend(authority_t::decode(&m.data).ok()),
                "HSC_STATUS" => seen.status.extend(status_t::decode(&m.data).ok()),
                "HSC_EVENT" => seen.events.extend(event_t::decode(&m.data).ok()),
                "HSC_WHEEL_STATE" => seen.wheel.extend(wheel_state_t::decode(&m.data).ok()),
                _ => {}
            }
        }
        any
    };
    // Until hscd ends its `--duration` run, at most the fixed `duration + 2 s` (2 s on the
    // manual clock) this waited before in every case, idle time in each of this binary's hscd
    // runs (the manual clock ends in well under 2 s). Nothing is lost by stopping at the exit:
    // what hscd published before it is drained below.
    let wait_s = duration_s * if hardware.is_some() { 1.0 } else { 0.0 } + 2.0;
    let mut exited = || child.try_wait().ok().flatten().is_some();
    collect(
        &mut seen,
        Instant::now() + Duration::from_secs_f64(wait_s),
        &mut exited,
    );
    let out = child
        .wait_with_output()
        .unwrap_or_else(|e| panic!("hscd: {e}"));
    // The drain: until 300 ms pass without a message (at most 5 s), so a loaded machine's late
    // receive thread still delivers all of it.
    let drain_end = Instant::now() + Duration::from_secs(5);
    while collect(
        &mut seen,
        (Instant::now() + Duration::from_millis(300)).min(drain_end),
        &mut || false,
    ) && Instant::now() < drain_end
    {}
    let stdout = String::from_utf8_lossy(&out.stdout).into_owned();
    let stderr = String::from_utf8_lossy(&out.stderr).into_owned();
    assert!(out.status.success(), "hscd failed: {stderr}");
    let line = stdout
        .lines()
        .find(|l| l.contains("hscd_summary"))
        .unwrap_or_else(|| panic!("no summary: {stdout}\n{stderr}"));
    let v: serde_json::Value =
        serde_json::from_str(line).unwrap_or_else(|e| panic!("summary: {e}: {line}"));
    seen.authority.sort_by_key(|m| m.step);
    HscdRun {
        summary: v["hscd_summary"].clone(),
        seen,
        stderr,
    }
}

/// Whether a host stall of the loaded test machine, longer than the watchdog's timeouts (the
/// encoder's 0.2 s in [`HW_TOML`]), showed in `run`: a link round trip over 0.2 s in its
/// HSC_STATUS (seen at loads of 5-11: 0.45 s and 1.7 s). Such a stall
/// faults hscd on the hardware set by itself, which is not the behaviour under test: the
/// tests run such a run again (at most twice), as hsc-trial's tests do for OVERRUN.
fn host_stalled(run: &HscdRun) -> bool {
    run.seen
        .status
        .iter()
        .any(|s| s.link_rtt_max_us > 200_000.0)
}

/// The scenario's trial on the hardware set (through the emulator, with the simulated human
/// of the same scenario behind it) against the simulated set: the same Z_A sequence (the
/// controller runs on intents and Z_H, so the link must not change a single step), the trial
/// running to the end without a fault, torque flowing through the device, zero at the end.
fn same_authority_as_the_simulated_set(port: u16, scenario: &str, duration_s: f64) -> Vec<f64> {
    let _serial = serial();
    let sim = run_hscd(port, scenario, duration_s, None, true);
    let mut attempt = 1;
    let (hw, rows) = loop {
        let emu = Emu::start(&["--scenario", scenario]);
        let hw = run_hscd(port + 1, scenario, duration_s, Some(&emu.link()), true);
        let rows = emu.finish();
        if hw.summary["final_state"] == "RUNNING" || !host_stalled(&hw) || attempt == 3 {
            break (hw, rows);
        }
        eprintln!("{scenario}: a host stall faulted the link; running again");
        attempt += 1;
    };
    assert_eq!(hw.summary["final_state"], "RUNNING", "{}", hw.stderr);
    assert!(hw.seen.status.iter().all(|s| s.driver == "hardware"));
    assert!(hw.seen.status.iter().all(|s| s.fault_flags == 0));
    // HSC_STATUS carries the link statistics on the hardware set, and none on the sim set.
    let last = hw.seen.status.last().cloned().unwrap_or_default();
    assert!(
        last.link_connected
            && last.link_rtt_samples > 100
            && last.link_rtt_mean_us > 0.0
            && last.link_rtt_max_us >= last.link_rtt_mean_us
            && last.link_frames_rx > 1000
            && last.link_frames_tx > 1000,
        "link statistics in the last status: {last:?}"
    );
    assert!(
        sim.seen.status.iter().all(|s| !s.link_connected
            && s.link_rtt_samples == 0
            && s.link_rtt_max_us == 0.0
            && s.link_frames_rx == 0),
        "the simulated set has no link"
    );
    let steps = (duration_s / 0.1) as usize - 1;
    assert!(
        hw.seen.authority.len() >= steps && sim.seen.authority.len() >= steps,
        "authority steps: hardware {}, sim {}",
        hw.seen.authority.len(),
        sim.seen.authority.len()
    );
    let mut k_a = Vec::new();
    for (h, s) in hw
        .seen
        .authority
        .iter()
        .zip(&sim.seen.authority)
        .take(steps)
    {
        assert_eq!(h.step, s.step);
        assert!(
            (h.k_a_nm_per_rad - s.k_a_nm_per_rad).abs() < 1e-9
                && (h.b_a_nms_per_rad - s.b_a_nms_per_rad).abs() < 1e-9,
            "{scenario} step {}: Z_A hardware ({}, {}) vs sim ({}, {})",
            h.step,
            h.b_a_nms_per_rad,
            h.k_a_nm_per_rad,
            s.b_a_nms_per_rad,
            s.k_a_nm_per_rad
        );
        k_a.push(h.k_a_nm_per_rad);
    }
    // The wheel the daemon measured through the link follows the one the simulated set
    // integrates (same plant, same human; only the link's latency and the clock differ).
    let angle_at = |w: &[wheel_state_t], tick: i64| {
        w.iter()
            .find(|m| m.tick == tick)
            .map(|m| m.angle_rad)
            .unwrap_or(f64::NAN)
    };
    let (mut worst, mut compared, mut moved) = (0.0f64, 0, 0.0f64);
    for tick in (250..(duration_s as i64 - 1) * 250).step_by(250) {
        let (h, s) = (
            angle_at(&hw.seen.wheel, tick),
            angle_at(&sim.seen.wheel, tick),
        );
        if (h - s).is_finite() {
            worst = worst.max((h - s).abs());
            moved = moved.max(s.abs());
            compared += 1;
        }
    }
    assert!(
        compared >= 5,
        "{scenario}: only {compared} wheel states to compare"
    );
    assert!(
        moved > 0.05,
        "{scenario}: the wheel never moved ({moved} rad)"
    );
    assert!(
        worst < 0.02,
        "{scenario}: wheel angle differs by {worst} rad"
    );
    eprintln!(
        "{scenario}: wheel angle within {worst:.4} rad of the simulated set (max |angle| {moved:.3})"
    );
    assert!(
        rows.iter().any(|r| r[2] != "0"),
        "no torque reached the device"
    );
    last_rows_disabled(&rows, 5);
    k_a
}

#[test]
fn hscd_cooperative_trial_on_the_emulator_matches_the_simulated_set() {
    let k_a = same_authority_as_the_simulated_set(17941, "paper-coop", 12.0);
    // Fig. 3: K_A tracks K_H = 1.0 for k < 80, then drops with K_H = 0.05.
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    assert!((mean(&k_a[10..79]) - 1.0).abs() < 0.05, "{k_a:?}");
    assert!(mean(&k_a[90..]) < 0.5, "{k_a:?}");
}

#[test]
fn hscd_non_cooperative_trial_on_the_emulator_matches_the_simulated_set() {
    // 8 s of real time, not 12: Fig 4's K_H drops at step 30 (3 s), so the first 8 s hold the
    // disagreement and the controller's answer to it, and the check (every step's Z_A equal to
    // the simulated set's, the link statistics, six wheel angles one second apart: at least
    // five are required) fails at the first step that differs, in any window. The cooperative
    // test keeps its 12 s (its K_H drops at 8 s).
    same_authority_as_the_simulated_set(17943, "paper-noncoop", 8.0);
}

/// hscd on the emulator with a link fault 1.5 s into the trial: the daemon ends FAULTED, the
/// device at zero torque and disabled from shortly after the fault to the end; `counter`, the
/// HSC_STATUS link statistic the fault shows in, rises from the first status to the last.
///
/// A host stall of the loaded test machine longer than the encoder timeout (0.2 s) faults
/// hscd before the injected fault comes, and then the fault's own counter cannot rise: such a
/// run (its status shows a link round trip over 0.2 s, which the injected drop and CRC faults
/// never cause) is run again, at most twice.
fn hscd_link_fault_ends_safe(port: u16, fault: &str, counter: fn(&status_t) -> i64) {
    let _serial = serial();
    let mut attempt = 1;
    let (run, rows) = loop {
        let emu = Emu::start(&["--scenario", "paper-coop", "--fault", fault]);
        let run = run_hscd(port, "paper-coop", 5.0, Some(&emu.link()), false);
        let rows = emu.finish();
        let rose = match (run.seen.status.first(), run.seen.status.last()) {
            (Some(a), Some(b)) => counter(a) >= 0 && counter(b) > counter(a),
            _ => false,
        };
        if rose || !host_stalled(&run) || attempt == 3 {
            break (run, rows);
        }
        eprintln!("{fault}: a host stall faulted hscd before the injected fault; running again");
        attempt += 1;
    };
    assert_eq!(
        run.summary["final_state"], "FAULTED",
        "{fault}: {}",
        run.stderr
    );
    assert!(
        run.seen
            .events
            .iter()
            .any(|e| e.kind == event_t::KIND_FAULT),
        "{fault}: no fault event"
    );
    let (first, last) = (
        run.seen.status.first().map_or(-1, counter),
        run.seen.status.last().map_or(-1, counter),
    );
    assert!(
        first >= 0 && last > first,
        "{fault}: link statistic did not rise in HSC_STATUS ({first} -> {last}); last status {:?}",
        run.seen.status.last()
    );
    let t_of = |r: &Vec<String>| r[0].parse::<f64>().unwrap_or(f64::NAN);
    let first_on = rows
        .iter()
        .find(|r| r[1] == "1")
        .map(t_of)
        .unwrap_or_else(|| panic!("{fault}: never enabled"));
    let after: Vec<_> = rows.iter().filter(|r| t_of(r) > first_on + 2.5).collect();
    assert!(!after.is_empty(), "{fault}: trace ends early");
    for r in after {
        assert!(
            r[1] == "0" && r[2] == "0" && r[3].parse::<f64>().is_ok_and(|t| t.abs() < 1e-3),
            "{fault}: not safe at t={} ({r:?})",
            r[0]
        );
    }
}

#[test]
fn hscd_crc_burst_ends_faulted_at_zero_torque() {
    hscd_link_fault_ends_safe(17945, "crc@1.5+0.5", |s| s.link_crc_errors);
}

#[test]
fn hscd_dropped_frames_end_faulted_at_zero_torque() {
    hscd_link_fault_ends_safe(17946, "drop@1.5+0.5", |s| s.link_missing_samples);
}

#[test]
fn hscd_stalled_device_ends_faulted_at_zero_torque() {
    hscd_link_fault_ends_safe(17947, "stall@1.5+0.5", |s| s.link_fault_events);
}

#[test]
fn hscd_unplugged_device_ends_faulted_at_zero_torque() {
    hscd_link_fault_ends_safe(17948, "unplug@1.5+0.5", |s| s.link_fault_events);
}

/// hscd on the hardware set (the emulator) with `[road] source = "bus"` and a driving world
/// sending a road torque of 40 N·m (clipped to 50 by `road.max_nm`): the torque hscd commands
/// and the device renders never exceeds `limits.torque_max_nm` (1 N·m here), the hard clip
/// acts, and HSC_STATUS shows the road torque in use, fresh.
#[test]
fn hscd_road_torque_on_the_emulator_is_clipped_at_torque_max() {
    use hsc_lcmtypes::hsc::road_torque_t;
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    let _serial = serial();
    let port = 17949;
    let emu = Emu::start(&["--scenario", "paper-coop"]);
    let stop = Arc::new(AtomicBool::new(false));
    let world = {
        let (stop, url) = (stop.clone(), format!("udpm://239.255.76.67:{port}?ttl=0"));
        std::thread::spawn(move || {
            let lcm = Lcm::new(&url).unwrap_or_else(|e| panic!("lcm: {e}"));
            let mut seq = 0;
            while !stop.load(Ordering::Acquire) {
                seq += 1;
                let m = road_torque_t {
                    utime: seq,
                    seq,
                    tick: -1,
                    valid_ticks: 1,
                    wheel_tick: -1,
                    trial_id: -1,
                    torque_nm: 40.0,
                    source: "bridge-emu test".into(),
                };
                let _ = lcm.publish_message("HSC_ROAD_TORQUE", &m);
                std::thread::sleep(Duration::from_millis(5));
            }
        })
    };
    let run = run_hscd_with(
        port,
        "paper-coop",
        4.0,
        Some(&emu.link()),
        true,
        "[limits]\ntorque_max_nm = 1.0\n[road]\nsource = \"bus\"\nmax_nm = 50.0\n\
         stale_timeout_s = 0.2\n",
    );
    stop.store(true, Ordering::Release);
    let _ = world.join();
    let rows = emu.finish();
    assert_eq!(run.summary["final_state"], "RUNNING", "{}", run.stderr);
    assert!(!run.seen.wheel.is_empty());
    for w in &run.seen.wheel {
        assert!(w.torque_applied_nm.abs() <= 1.0 + 1e-12, "{w:?}");
    }
    assert!(
        run.seen.wheel.iter().any(|w| w.torque_applied_nm == 1.0
            && w.limiter_flags & wheel_state_t::LIMIT_CLIP != 0
            && w.torque_requested_nm > 39.0),
        "the road torque never reached the clip"
    );
    let last = run.seen.status.last().cloned().unwrap_or_default();
    assert!(
        last.road_torque_nm == 40.0
            && !last.road_torque_stale
            && last.road_torque_received > 100
            && last.road_torque_rejected == 0
            && last.road_torque_clipped == 0,
        "{last:?}"
    );
    // What the device rendered (its trace, from the motor current) stays within the clip.
    let rendered: Vec<f64> = rows.iter().filter_map(|r| r[3].parse().ok()).collect();
    assert!(
        rendered.iter().any(|t| *t > 0.9),
        "no torque reached the device"
    );
    assert!(rendered.iter().all(|t| t.abs() <= 1.05), "beyond the clip");
    last_rows_disabled(&rows, 5);
}
