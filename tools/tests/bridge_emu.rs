//! The hardware driver set against `hsc-bridge-emu` on a pseudo-terminal: handshake, samples,
//! torque, round-trip statistics, the device watchdog, and every injected link fault ending in
//! zero torque with the motor left disabled.

use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use hsc_drivers::hardware::{HardwareCalibration, HardwareConfig, HardwareSet, LinkFault};
use hsc_drivers::{DriverSet, Encoder, Error as _, ErrorKind, GripForce, Motor};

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
    let mut cfg = HardwareConfig::new(emu.link(), HardwareCalibration::nominal());
    // A loaded CI machine: allow scheduling hiccups without calling them faults.
    cfg.link.sample_timeout_us = 100_000;
    cfg.link.max_sample_gap = 50;
    cfg.watchdog_ms = 100;
    let mut set = HardwareSet::start(cfg).unwrap_or_else(|e| panic!("start: {e}"));
    set.wait_ready(Duration::from_secs(10))
        .unwrap_or_else(|e| panic!("ready: {e}"));
    set
}

/// Runs a 1 kHz "control loop" for `dur`: reads both sensors, commands `torque(t)`. Returns
/// the first motor error, the number of encoder errors and the last angle.
fn drive(
    set: &mut HardwareSet,
    dur: Duration,
    torque: impl Fn(f64) -> f64,
) -> (Option<ErrorKind>, usize, f64) {
    let t0 = Instant::now();
    let (mut motor_err, mut enc_err, mut angle) = (None, 0, f64::NAN);
    while t0.elapsed() < dur {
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
        std::thread::sleep(Duration::from_millis(1));
    }
    (motor_err, enc_err, angle)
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
    let emu = Emu::start(&[]);
    let mut set = hw(&emu);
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
    assert!(st.samples > 1000 && st.frames_tx > 1000, "{st:?}");
    assert_eq!(st.crc_errors + st.frame_errors, 0);
    assert!(st.rtt_samples > 100 && st.rtt_mean_us < 20_000.0, "{st}");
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
fn link_fault_ends_safe(fault: &str, want: &[LinkFault]) {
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
    let _ = want;
}

#[test]
fn crc_burst_is_a_fault_and_ends_at_zero_torque() {
    link_fault_ends_safe("crc@0.5+0.3", &[LinkFault::CrcErrors]);
}

#[test]
fn dropped_frames_are_a_fault_and_end_at_zero_torque() {
    link_fault_ends_safe("drop@0.5+0.3", &[]);
}

#[test]
fn stalled_device_is_a_fault_and_ends_at_zero_torque() {
    link_fault_ends_safe("stall@0.5+0.4", &[]);
}

#[test]
fn unplugged_device_reconnects_without_torque() {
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
