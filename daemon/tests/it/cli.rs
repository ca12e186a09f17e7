//! The hscd command line without a network: `--print-config`, config errors, and short runs on
//! the in-process `memq://` bus (`--duration`, `--realtime` reporting, manual clock).

use std::process::Command;

use hsc_daemon::config::{ClockKind, Config};

fn hscd(args: &[&str]) -> std::process::Output {
    Command::new(env!("CARGO_BIN_EXE_hscd"))
        .args(args)
        .env_remove("LCM_DEFAULT_URL")
        .env_remove("HSCD_CONFIG")
        .output()
        .unwrap_or_else(|e| panic!("hscd: {e}"))
}

fn summary(out: &std::process::Output) -> serde_json::Value {
    let stdout = String::from_utf8_lossy(&out.stdout);
    let line = stdout
        .lines()
        .find(|l| l.contains("hscd_summary"))
        .unwrap_or_else(|| {
            panic!(
                "no summary: {stdout}\n{}",
                String::from_utf8_lossy(&out.stderr)
            )
        });
    let v: serde_json::Value = serde_json::from_str(line).unwrap_or_else(|e| panic!("{e}"));
    v["hscd_summary"].clone()
}

#[test]
fn print_config_shows_the_effective_config_with_flags_applied() {
    let out = hscd(&[
        "--print-config",
        "--clock",
        "manual",
        "--lcm-url",
        "memq://",
    ]);
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    let cfg = Config::from_toml_str(&text, "<stdout>").unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_eq!(cfg.loop_().clock, ClockKind::Manual);
    assert_eq!(cfg.lcm().url.as_deref(), Some("memq://"));
    // Without flags: the defaults, and the default bus URL resolved.
    let out = hscd(&["--print-config"]);
    let cfg = Config::from_toml_str(&String::from_utf8_lossy(&out.stdout), "<stdout>")
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        cfg.lcm().url.as_deref(),
        Some("udpm://239.255.76.67:7667?ttl=0")
    );
    assert_eq!(cfg.loop_().rate_hz, Config::default().loop_().rate_hz);
}

#[test]
fn bad_config_and_flags_fail_with_the_reason() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let p = dir.path().join("bad.toml");
    std::fs::write(&p, "[limits]\ntorque_max_nm = -1\n").unwrap_or_else(|e| panic!("{e}"));
    let out = hscd(&["--config", &p.to_string_lossy(), "--print-config"]);
    assert_eq!(
        out.status.code(),
        Some(3),
        "a wrong config is invalid input"
    );
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("limits.torque_max_nm"), "{err}");
    // Unreadable: a runtime failure, naming the file.
    let out = hscd(&["--config", "/nonexistent/hscd.toml", "--print-config"]);
    assert_eq!(out.status.code(), Some(1));
    assert!(String::from_utf8_lossy(&out.stderr).contains("/nonexistent/hscd.toml"));
    let out = hscd(&[
        "--lcm-url",
        "udpm://239.255.76.67:7667?ttl=1",
        "--print-config",
    ]);
    assert!(!out.status.success(), "ttl > 0 is refused by default");
    let out = hscd(&[
        "--lcm-url",
        "memq://",
        "--sim-scenario",
        "nope",
        "--duration",
        "0.1",
    ]);
    assert_eq!(
        out.status.code(),
        Some(2),
        "an unknown scenario is a usage error"
    );
    assert!(String::from_utf8_lossy(&out.stderr).contains("paper-coop"));
    let out = hscd(&[
        "--lcm-url",
        "memq://",
        "--sim-fault",
        "melt@5",
        "--duration",
        "0.1",
    ]);
    assert!(!out.status.success());
    assert!(String::from_utf8_lossy(&out.stderr).contains("unknown fault"));
    let out = hscd(&["--lcm-url", "memq://", "--duration", "-1"]);
    assert_eq!(out.status.code(), Some(2));
}

#[test]
fn config_comes_from_the_flag_then_hscd_config_then_the_built_in_defaults() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let env_cfg = dir.path().join("env.toml");
    std::fs::write(&env_cfg, "[publish]\nstatus_hz = 7\n").unwrap_or_else(|e| panic!("{e}"));
    let flag_cfg = dir.path().join("flag.toml");
    std::fs::write(&flag_cfg, "[publish]\nstatus_hz = 3\n").unwrap_or_else(|e| panic!("{e}"));
    let run = |args: &[&str], env: Option<&std::path::Path>| {
        let mut c = Command::new(env!("CARGO_BIN_EXE_hscd"));
        c.args(args)
            .env_remove("LCM_DEFAULT_URL")
            .env_remove("HSCD_CONFIG");
        if let Some(e) = env {
            c.env("HSCD_CONFIG", e);
        }
        c.output().unwrap_or_else(|e| panic!("hscd: {e}"))
    };
    let shown = |o: &std::process::Output| {
        let text = String::from_utf8_lossy(&o.stdout).into_owned();
        let cfg = Config::from_toml_str(&text, "printed").unwrap_or_else(|e| panic!("{e}"));
        cfg.publish().status_hz
    };
    // $HSCD_CONFIG when there is no --config; --config wins over it.
    assert_eq!(shown(&run(&["--print-config"], Some(&env_cfg))), 7);
    let flag = flag_cfg.to_string_lossy();
    assert_eq!(
        shown(&run(&["--config", &flag, "--print-config"], Some(&env_cfg))),
        3
    );
    // Neither (and no /etc/hsc/hscd.toml on a test machine): the built-in defaults.
    assert_eq!(
        shown(&run(&["--print-config"], None)),
        Config::default().publish().status_hz
    );
    // The choice is logged at start-up and printed by --doctor.
    let o = run(
        &["--lcm-url", "memq://", "--duration", "0.05"],
        Some(&env_cfg),
    );
    assert!(o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("env.toml ($HSCD_CONFIG)"), "{err}");
    let o = run(&["--lcm-url", "memq://", "--doctor"], None);
    let out = String::from_utf8_lossy(&o.stdout);
    assert!(out.starts_with("config: built-in defaults"), "{out}");
}

#[test]
fn duration_runs_that_many_ticks_and_exits_cleanly() {
    let out = hscd(&["--lcm-url", "memq://", "--duration", "0.3"]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let s = summary(&out);
    assert_eq!(s["ticks"], 300);
    assert_eq!(s["final_state"], "IDLE");
    assert_eq!(s["signalled"], false);
    assert_eq!(s["realtime_flags"], 0);
    assert_eq!(s["published"]["wheel_state"], 300);
}

#[test]
fn realtime_flag_is_reported_whatever_the_os_grants() {
    let out = hscd(&["--lcm-url", "memq://", "--duration", "0.2", "--realtime"]);
    assert!(out.status.success(), "refusals must not be fatal");
    let s = summary(&out);
    let flags = s["realtime_flags"].as_i64().unwrap_or(0);
    assert_eq!(flags & 1, 1, "RT_REQUESTED");
    assert_eq!(flags & 16, 16, "RT_PREFAULT always succeeds");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("realtime: SCHED_FIFO"), "{err}");
}

#[test]
fn manual_clock_scenario_runs_faster_than_real_time() {
    let started = std::time::Instant::now();
    let out = hscd(&[
        "--lcm-url",
        "memq://",
        "--clock",
        "manual",
        "--sim-scenario",
        "paper-coop",
        "--duration",
        "30",
    ]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        started.elapsed().as_secs_f64() < 25.0,
        "30 s of loop time took {:?}",
        started.elapsed()
    );
    let s = summary(&out);
    assert_eq!(
        (s["ticks"].as_u64(), s["final_state"].as_str()),
        (Some(30_000), Some("RUNNING"))
    );
    assert_eq!(s["published"]["authority"], 300);
    assert_eq!(s["telemetry_dropped"], 0, "the manual clock never drops");
    assert_eq!(s["overruns"], 0);
}

/// The hardware set reads its calibration file from `drivers.hardware.calibration` (or
/// `HSC_CALIBRATION`); without either hscd refuses to start and names the key, and a key
/// naming a missing file fails on that file — before any device is opened.
#[test]
fn hardware_set_needs_a_calibration_file() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let run = |toml: &str, env: Option<&str>| {
        let p = dir.path().join("hw.toml");
        std::fs::write(&p, toml).unwrap_or_else(|e| panic!("{e}"));
        let mut c = Command::new(env!("CARGO_BIN_EXE_hscd"));
        c.arg("--config").arg(&p).args(["--lcm-url", "memq://"]);
        c.env_remove("LCM_DEFAULT_URL")
            .env_remove("HSC_CALIBRATION");
        if let Some(e) = env {
            c.env("HSC_CALIBRATION", e);
        }
        let out = c.output().unwrap_or_else(|e| panic!("hscd: {e}"));
        assert!(!out.status.success());
        String::from_utf8_lossy(&out.stderr).into_owned()
    };
    let hw = "[drivers]\nset = \"hardware\"\n[drivers.hardware]\ndevice = \"/nonexistent/tty\"\n";
    let e = run(hw, None);
    assert!(
        e.contains("drivers.hardware.calibration: required when drivers.set = hardware"),
        "{e}"
    );
    let missing = dir.path().join("missing-cal.toml");
    let with_key = format!("{hw}calibration = \"{}\"\n", missing.display());
    let e = run(&with_key, None);
    assert!(e.contains("missing-cal.toml"), "{e}");
    // The environment overrides the key.
    let e = run(&with_key, Some("/nonexistent/env-cal.toml"));
    assert!(
        e.contains("env-cal.toml") && !e.contains("missing-cal.toml"),
        "{e}"
    );
}

/// `--rt-cpu N`: while hscd runs, its loop thread ("hscd-rt") may run only on CPU N and every
/// other thread only elsewhere (read from /proc); the summary reports RT_CPU_PINNED. A CPU the
/// process may not use is refused before anything starts.
#[test]
fn rt_cpu_puts_the_loop_thread_alone_on_its_cpu() {
    let allowed = hsc_daemon::runtime::affinity::allowed_cpus().unwrap_or_default();
    let bad = hscd(&[
        "--lcm-url",
        "memq://",
        "--duration",
        "0.1",
        "--rt-cpu",
        "4095",
    ]);
    assert!(!bad.status.success());
    assert!(
        String::from_utf8_lossy(&bad.stderr).contains("not a CPU"),
        "{}",
        String::from_utf8_lossy(&bad.stderr)
    );
    assert!(
        allowed.len() >= 2,
        "this test needs two CPUs (the loop's and the bus side's), found {allowed:?}"
    );
    let cpu = allowed[allowed.len() - 1];
    let child = Command::new(env!("CARGO_BIN_EXE_hscd"))
        .args(["--lcm-url", "memq://", "--duration", "2", "--rt-cpu"])
        .arg(cpu.to_string())
        .env_remove("LCM_DEFAULT_URL")
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("hscd: {e}"));
    let tasks = format!("/proc/{}/task", child.id());
    // Thread name → its Cpus_allowed_list, once the loop thread is up.
    let mut seen = std::collections::BTreeMap::new();
    let until = std::time::Instant::now() + std::time::Duration::from_secs(10);
    while !seen.contains_key("hscd-rt") && std::time::Instant::now() < until {
        std::thread::sleep(std::time::Duration::from_millis(50));
        seen.clear();
        for t in std::fs::read_dir(&tasks).into_iter().flatten().flatten() {
            let read = |f: &str| std::fs::read_to_string(t.path().join(f)).unwrap_or_default();
            let list = read("status")
                .lines()
                .find_map(|l| {
                    l.strip_prefix("Cpus_allowed_list:")
                        .map(|v| v.trim().to_owned())
                })
                .unwrap_or_default();
            seen.insert(read("comm").trim().to_owned(), list);
        }
    }
    let out = child
        .wait_with_output()
        .unwrap_or_else(|e| panic!("hscd: {e}"));
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert_eq!(seen.get("hscd-rt"), Some(&cpu.to_string()), "{seen:?}");
    assert!(seen.len() >= 2, "{seen:?}");
    for (name, list) in &seen {
        if name != "hscd-rt" {
            // Off the loop's CPU: a list like "0" or "0-2" that does not cover `cpu` (the
            // test picks the highest allowed CPU, so "below it" is enough to check).
            let max = list
                .split([',', '-'])
                .filter_map(|n| n.parse::<usize>().ok())
                .max();
            assert!(max.is_some_and(|m| m < cpu), "{name}: {list} ({seen:?})");
        }
    }
    let flags = summary(&out)["realtime_flags"].as_i64().unwrap_or(0);
    assert_eq!(flags & 32, 32, "RT_CPU_PINNED in {flags}");
}

/// `--rt-spin-us S`: refused without `--rt-cpu` (a spinning loop on a shared CPU would starve
/// the rest of the machine there), above half a period and with the manual clock (which never
/// sleeps); accepted, it is reported as RT_SPIN
/// beside RT_CPU_PINNED. (That the spin really replaces the sleep is the clock's unit test.)
#[test]
fn rt_spin_us_needs_rt_cpu_and_at_most_half_a_period() {
    let stderr = |o: &std::process::Output| String::from_utf8_lossy(&o.stderr).into_owned();
    let alone = hscd(&[
        "--lcm-url",
        "memq://",
        "--duration",
        "0.1",
        "--rt-spin-us",
        "100",
    ]);
    assert_eq!(alone.status.code(), Some(2), "{}", stderr(&alone));
    assert!(stderr(&alone).contains("--rt-cpu"), "{}", stderr(&alone));
    let allowed = hsc_daemon::runtime::affinity::allowed_cpus().unwrap_or_default();
    assert!(
        allowed.len() >= 2,
        "this test needs two CPUs, found {allowed:?}"
    );
    let cpu = allowed[allowed.len() - 1].to_string();
    let base = [
        "--lcm-url",
        "memq://",
        "--duration",
        "0.5",
        "--rt-cpu",
        cpu.as_str(),
    ];
    let too_long = hscd(&[&base[..], &["--rt-spin-us", "501"]].concat());
    assert_eq!(too_long.status.code(), Some(2), "{}", stderr(&too_long));
    assert!(
        stderr(&too_long).contains("at most half a period (500 µs at 1000 Hz)"),
        "{}",
        stderr(&too_long)
    );
    let manual = hscd(&[&base[..], &["--rt-spin-us", "100", "--clock", "manual"]].concat());
    assert_eq!(manual.status.code(), Some(2), "{}", stderr(&manual));
    assert!(
        stderr(&manual).contains("manual clock"),
        "{}",
        stderr(&manual)
    );
    let ok = hscd(&[&base[..], &["--rt-spin-us", "500"]].concat());
    assert!(ok.status.success(), "{}", stderr(&ok));
    let flags = summary(&ok)["realtime_flags"].as_i64().unwrap_or(0);
    assert_eq!(
        flags & (32 | 64),
        32 | 64,
        "RT_CPU_PINNED and RT_SPIN in {flags}"
    );
    let plain = hscd(&base);
    let flags = summary(&plain)["realtime_flags"].as_i64().unwrap_or(0);
    assert_eq!(flags & 64, 0, "no RT_SPIN without --rt-spin-us: {flags}");
}
