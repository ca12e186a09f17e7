//! hsc-calibrate: the grip-force → K_H fit (residuals shown, refusals with exit code 3 and no
//! file written), and the guided rig steps against hsc-bridge-emu playing a device whose truth
//! differs from the nominal rig in every calibrated value, which the steps must recover.

use std::io::{BufRead, BufReader, Write};
use std::path::Path;
use std::process::{Child, ChildStdin, Command, Stdio};
use std::time::Duration;

use hsc_drivers::hardware::HardwareCalibration;

/// The two guided tests run real-time processes: one at a time.
use crate::support::{hscd_bin, serial};

fn calibrate() -> Command {
    Command::new(env!("CARGO_BIN_EXE_hsc-calibrate"))
}

fn write(dir: &Path, name: &str, text: &str) -> std::path::PathBuf {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap_or_else(|e| panic!("{e}"));
    p
}

#[test]
fn grip_fit_writes_the_line_and_shows_residuals() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let pairs = write(
        dir.path(),
        "pairs.csv",
        "force_n,k_h_nm_per_rad\n0,0.06\n10,0.24\n20,0.46\n30,0.64\n40,0.86\n50,1.04\n",
    );
    let out = dir.path().join("rig.toml");
    let r = calibrate()
        .args(["grip-fit", "--pairs"])
        .arg(&pairs)
        .arg("--out")
        .arg(&out)
        .output()
        .unwrap_or_else(|e| panic!("{e}"));
    let stdout = String::from_utf8_lossy(&r.stdout);
    assert!(
        r.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&r.stderr)
    );
    assert!(
        stdout.contains("force_n,k_h_nm_per_rad,fitted,residual"),
        "{stdout}"
    );
    assert_eq!(
        stdout
            .lines()
            .filter(|l| l.contains(",+") || l.contains(",-"))
            .count(),
        6
    );
    assert!(stdout.contains("rms residual"), "{stdout}");
    let cal = HardwareCalibration::load(&out).unwrap_or_else(|e| panic!("{e}"));
    let k = cal
        .grip_k_h
        .unwrap_or_else(|| panic!("no grip_k_h in the file"));
    assert!((k.k1_nm_per_rad_per_n - 0.0197).abs() < 0.001, "{k:?}");
    assert!((k.k0_nm_per_rad - 0.054).abs() < 0.02, "{k:?}");
    // The rest of the file is the starting calibration (nominal here).
    assert_eq!(cal.encoder, HardwareCalibration::nominal().encoder);
}

#[test]
fn grip_fit_refuses_too_few_points_and_non_monotone_data() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let out = dir.path().join("rig.toml");
    for (name, text, why) in [
        ("few.csv", "0,0.05\n10,0.25\n20,0.45\n", "at least 5 needed"),
        (
            "dip.csv",
            "0,0.05\n10,0.6\n20,0.3\n30,0.65\n40,0.85\n",
            "not monotone",
        ),
        (
            "down.csv",
            "0,0.9\n10,0.9\n20,0.9\n30,0.9\n40,0.89\n",
            "not monotone",
        ),
        ("bad.csv", "f,k\n0,0.05\nten,0.2\n", "bad.csv:3:1"),
    ] {
        let pairs = write(dir.path(), name, text);
        let r = calibrate()
            .args(["grip-fit", "--pairs"])
            .arg(&pairs)
            .arg("--out")
            .arg(&out)
            .output()
            .unwrap_or_else(|e| panic!("{e}"));
        let stderr = String::from_utf8_lossy(&r.stderr);
        assert_eq!(r.status.code(), Some(3), "{name}: {stderr}");
        assert!(stderr.contains(why), "{name}: {stderr}");
        assert!(!out.exists(), "{name}: a refused fit wrote the file");
    }
}

/// `hsc-bridge-emu` on a pty at `dir/tty` playing `truth`, hand commands on its stdin.
fn start_emu(
    dir: &Path,
    truth: &HardwareCalibration,
    extra: &[&str],
) -> (Child, ChildStdin, std::path::PathBuf) {
    let truth_path = dir.join("truth.toml");
    truth.save(&truth_path).unwrap_or_else(|e| panic!("{e}"));
    let link = dir.join("tty");
    let mut emu = Command::new(env!("CARGO_BIN_EXE_hsc-bridge-emu"))
        .arg("--link")
        .arg(&link)
        .arg("--truth")
        .arg(&truth_path)
        .args(["--stdin-commands", "--duration", "60", "-q"])
        .args(extra)
        .stdin(Stdio::piped())
        .stdout(Stdio::null())
        .spawn()
        .unwrap_or_else(|e| panic!("emulator: {e}"));
    let emu_in = emu.stdin.take().unwrap_or_else(|| panic!("emu stdin"));
    let t0 = std::time::Instant::now();
    while std::fs::symlink_metadata(&link).is_err() {
        assert!(
            t0.elapsed() < Duration::from_secs(10),
            "emulator did not come up"
        );
        std::thread::sleep(Duration::from_millis(10));
    }
    (emu, emu_in, link)
}

/// The hand command and settling time (s) for each step the tool asks for.
fn experimenter(step: &str) -> (&'static str, f64) {
    match step {
        "encoder-zero" => ("hand 0 20 2", 1.5),
        "encoder-direction" => ("hand 1.5708 20 2", 2.0),
        "motor" => ("release", 0.2),
        "grip-zero" => ("release", 0.3),
        // SimConfig's default grip line: K_H = 0.05 + 0.02 F, so 1.05 N·m/rad is 50 N.
        "grip-reference" => ("hand 0 1.05 2", 0.3),
        other => panic!("unexpected step {other}"),
    }
}

/// Plays the experimenter for `tool` (`hsc-calibrate rig`, stdin/stdout/stderr piped): does
/// what each step asks through the emulator's stdin, then presses Enter. Returns the exit
/// status, stdout and stderr.
fn play(mut tool: Child, emu_in: &mut ChildStdin) -> (std::process::ExitStatus, String, String) {
    let mut tool_in = tool.stdin.take().unwrap_or_else(|| panic!("tool stdin"));
    let tool_out = BufReader::new(tool.stdout.take().unwrap_or_else(|| panic!("tool stdout")));
    let mut transcript = String::new();
    for line in tool_out.lines().map_while(Result::ok) {
        transcript += &line;
        transcript.push('\n');
        let Some(step) = line.strip_prefix("STEP ").and_then(|l| l.split(':').next()) else {
            continue;
        };
        let (cmd, settle_s) = experimenter(step);
        writeln!(emu_in, "{cmd}").unwrap_or_else(|e| panic!("{e}"));
        emu_in.flush().ok();
        std::thread::sleep(Duration::from_secs_f64(settle_s));
        writeln!(tool_in).unwrap_or_else(|e| panic!("{e}"));
        tool_in.flush().ok();
    }
    let status = tool.wait().unwrap_or_else(|e| panic!("{e}"));
    let mut stderr = String::new();
    if let Some(mut e) = tool.stderr.take() {
        std::io::Read::read_to_string(&mut e, &mut stderr).ok();
    }
    (status, transcript, stderr)
}

/// `hsc-calibrate rig --device LINK --out OUT` plus `extra`, pipes attached.
fn rig_on(link: &Path, out: &Path, extra: &[&str]) -> Child {
    calibrate()
        .args(["rig", "--device"])
        .arg(link)
        .arg("--out")
        .arg(out)
        .args(extra)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("hsc-calibrate: {e}"))
}

/// A device unlike the nominal rig in every value the steps calibrate.
fn odd_device() -> HardwareCalibration {
    let mut truth = HardwareCalibration::nominal();
    truth.encoder.direction = -1;
    truth.encoder.zero_count = 1234;
    truth.motor.direction = -1;
    truth.motor.torque_constant_nm_per_a = 0.08;
    truth.grip.adc_zero = 100.0;
    truth.grip.newtons_per_count = 0.04;
    truth
}

#[test]
fn guided_rig_steps_recover_the_emulated_device() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let (mut emu, mut emu_in, link) = start_emu(dir.path(), &odd_device(), &[]);
    let out = dir.path().join("rig.toml");
    let (status, transcript, stderr) = play(rig_on(&link, &out, &[]), &mut emu_in);
    let _ = emu.kill();
    let _ = emu.wait();
    assert!(status.success(), "{transcript}{stderr}");
    eprintln!("{transcript}");
    let got = HardwareCalibration::load(&out).unwrap_or_else(|e| panic!("{e}\n{transcript}"));
    assert!(
        (got.encoder.zero_count - 1234).abs() <= 3,
        "{got:?}\n{transcript}"
    );
    assert_eq!(got.encoder.direction, -1, "{transcript}");
    assert_eq!(got.motor.direction, -1, "{transcript}");
    let kt = got.motor.torque_constant_nm_per_a;
    // 3 %: the motor step fits on the device's sample times, so a stalled test process only
    // costs points (step_fit's unit test stalls the host on purpose); what is left is encoder
    // quantisation and the plant's damping (about −1.3 % here).
    assert!((kt - 0.08).abs() < 0.08 * 0.03, "kt {kt}\n{transcript}");
    assert!(
        (got.grip.adc_zero - 100.0).abs() < 10.0,
        "{got:?}\n{transcript}"
    );
    let npc = got.grip.newtons_per_count;
    assert!((npc - 0.04).abs() < 0.04 * 0.03, "npc {npc}\n{transcript}");
    // Untouched: what no step measures stays as it started.
    assert_eq!(got.encoder.counts_per_rev, 10_000);
    assert_eq!(got.motor.wheel_pulley_teeth, 72);
}

#[test]
fn an_interrupted_motor_step_is_repeated() {
    let _serial = serial();
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    // The firmware hangs for 200 ms from the first ENABLE: the device watchdog cuts the
    // torque and latches, which the host sees as a device fault in the middle of the step.
    // The motor step alone measures against the starting (nominal) encoder direction.
    let mut truth = odd_device();
    truth.encoder.direction = 1;
    let (mut emu, mut emu_in, link) = start_emu(dir.path(), &truth, &["--fault", "stall@0+0.2"]);
    let out = dir.path().join("rig.toml");
    let (status, transcript, stderr) =
        play(rig_on(&link, &out, &["--steps", "motor"]), &mut emu_in);
    let _ = emu.kill();
    let _ = emu.wait();
    assert!(status.success(), "{transcript}{stderr}");
    eprintln!("{transcript}");
    assert!(
        transcript.contains("motor: the step was interrupted")
            && transcript.contains("attempt 2 of 3"),
        "{transcript}"
    );
    let got = HardwareCalibration::load(&out).unwrap_or_else(|e| panic!("{e}\n{transcript}"));
    assert_eq!(got.motor.direction, -1, "{transcript}");
    // The second run starts with the wheel still turning from the first (at most 100 ms of
    // torque before the watchdog): the fit's free linear term takes the speed, the damping
    // on it biases α by up to another 1 %.
    let kt = got.motor.torque_constant_nm_per_a;
    assert!((kt - 0.08).abs() < 0.08 * 0.04, "kt {kt}\n{transcript}");
}

#[test]
fn encoder_and_grip_steps_through_a_running_hscd() {
    let _serial = serial();
    if std::env::var("HSC_NETNS").as_deref() != Ok("1") {
        panic!(
            "this test runs hscd on UDP multicast and must run in a private network namespace \
             with HSC_NETNS=1 (scripts/test does; see tools/docs/hardware.md)"
        );
    }
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let mut truth = HardwareCalibration::nominal();
    truth.encoder.direction = -1;
    truth.encoder.zero_count = -777;
    truth.grip.adc_zero = 250.0;
    truth.grip.newtons_per_count = 0.03;
    // hscd runs with the nominal calibration, which is wrong for this device.
    let running = dir.path().join("running.toml");
    HardwareCalibration::nominal()
        .save(&running)
        .unwrap_or_else(|e| panic!("{e}"));
    let (mut emu, mut emu_in, link) = start_emu(dir.path(), &truth, &[]);
    let cfg = write(
        dir.path(),
        "hscd.toml",
        &format!(
            "[loop]\nrate_hz = 250\n[watchdog]\nencoder_timeout_s = 0.2\ngrip_timeout_s = 0.3\n\
             motor_command_timeout_s = 0.2\nbridge_heartbeat_timeout_s = 0.3\noverrun_fault_s = 2.0\n\
             [drivers]\nset = \"hardware\"\n[drivers.hardware]\ndevice = \"{}\"\n",
            link.display()
        ),
    );
    let url = "udpm://239.255.76.67:17951?ttl=0";
    let mut hscd = Command::new(hscd_bin())
        .arg("--config")
        .arg(&cfg)
        .args(["--lcm-url", url, "--duration", "40"])
        .env("HSC_CALIBRATION", &running)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap_or_else(|e| panic!("hscd: {e}"));
    std::thread::sleep(Duration::from_millis(1500));
    let out = dir.path().join("rig.toml");
    let tool = calibrate()
        .args(["rig", "--lcm-url", url, "--steps", "encoder,grip", "--from"])
        .arg(&running)
        .arg("--out")
        .arg(&out)
        .stdin(Stdio::piped())
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("hsc-calibrate: {e}"));
    let (status, transcript, stderr) = play(tool, &mut emu_in);
    for child in [&mut hscd, &mut emu] {
        let _ = child.kill();
        let _ = child.wait();
    }
    assert!(status.success(), "{transcript}{stderr}");
    eprintln!("{transcript}");
    let got = HardwareCalibration::load(&out).unwrap_or_else(|e| panic!("{e}\n{transcript}"));
    assert!(
        (got.encoder.zero_count + 777).abs() <= 3,
        "{got:?}\n{transcript}"
    );
    assert_eq!(got.encoder.direction, -1, "{transcript}");
    assert!(
        (got.grip.adc_zero - 250.0).abs() < 15.0,
        "{got:?}\n{transcript}"
    );
    let npc = got.grip.newtons_per_count;
    assert!((npc - 0.03).abs() < 0.03 * 0.03, "npc {npc}\n{transcript}");
    // The motor is not touched through a running daemon.
    assert_eq!(got.motor, HardwareCalibration::nominal().motor);
}
