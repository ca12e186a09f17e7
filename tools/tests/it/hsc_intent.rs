//! `hsc-intent` end to end, through the built binary: dry-run output against hsc-control's own
//! intent functions and profiles, the preview layout (length, spacing, hold, loop, start-at),
//! located errors and exit codes, and — inside a private network namespace (`HSC_NETNS=1`,
//! ttl=0, one port per test, 17861..17869) — publishing at a rate, a running `hscd`
//! accepting the intents.
//!
//! Run: `scripts/test`, or by hand (hscd must be built: `cargo build -p hsc-daemon`):
//! `HSC_NETNS=1 unshare -n bash -c 'ip link set lo up && ip link set lo multicast on && ip route
//!  add 224.0.0.0/4 dev lo && cargo test -p hsc-tools --test it hsc_intent:: --offline'`

use crate::support::{hscd_bin as hscd, require_netns, serial};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Output, Stdio};
use std::time::{Duration, Instant};

use hsc_control::scenario::{AutomationIntent, Intent, Profile, paper_run};
use hsc_lcmtypes::hsc::{
    authority_t, automation_intent_t, event_t, human_intent_t, status_t, trial_cmd_t,
};
use lcm::{Lcm, Message, SubscribeOptions};
use serde_json::Value;

const BIN: &str = env!("CARGO_BIN_EXE_hsc-intent");

fn examples() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/intents")
}

fn run(args: &[&str]) -> Output {
    Command::new(BIN)
        .args(args)
        .env_remove("LCM_DEFAULT_URL")
        .output()
        .unwrap_or_else(|e| panic!("running hsc-intent: {e}"))
}

/// JSON lines of a successful dry run.
fn dry(args: &[&str]) -> Vec<Value> {
    let mut all = vec!["--dry-run"];
    all.extend_from_slice(args);
    let out = run(&all);
    assert!(
        out.status.success(),
        "hsc-intent {all:?} failed: {}",
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout)
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect()
}

fn f(v: &Value) -> f64 {
    v.as_f64().unwrap_or_else(|| panic!("not a number: {v}"))
}

fn angles(line: &Value) -> Vec<f64> {
    line["msg"]["preview_angle_rad"]
        .as_array()
        .unwrap_or_else(|| panic!("no preview in {line}"))
        .iter()
        .map(f)
        .collect()
}

fn on(lines: &[Value], channel: &str) -> Vec<Value> {
    lines
        .iter()
        .filter(|l| l["channel"] == channel)
        .cloned()
        .collect()
}

fn script_file(dir: &Path, name: &str, text: &str) -> String {
    let p = dir.join(name);
    std::fs::write(&p, text).unwrap_or_else(|e| panic!("writing {name}: {e}"));
    p.to_string_lossy().into_owned()
}

/// Every preview sample of every line equals `expect` at its sample time, to the last bit of
/// the JSON round trip.
fn assert_matches(lines: &[Value], ts: f64, expect: impl Fn(f64) -> f64, what: &str) {
    assert!(!lines.is_empty(), "{what}: no lines");
    for l in lines {
        let t0 = f(&l["preview_start_t_s"]);
        for (i, a) in angles(l).iter().enumerate() {
            let k = (t0 / ts).round() as i64 + i as i64;
            let want = expect(k as f64 * ts);
            assert!(
                (a - want).abs() <= 1e-12,
                "{what}: sample {i} of the preview at t = {}: {a} vs {want}",
                l["t_s"]
            );
        }
    }
}

#[test]
fn dry_run_matches_the_hsc_control_shapes_at_the_sample_times() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let d = dir.path();
    let shapes: [(&str, Intent); 5] = [
        (
            "{ kind = \"sine\", amplitude_rad = 0.25, period_s = 3.0, phase_rad = 0.5, offset_rad = 0.05 }",
            Intent::Sine {
                amplitude_rad: 0.25,
                period_s: 3.0,
                phase_rad: 0.5,
                offset_rad: 0.05,
            },
        ),
        (
            "{ kind = \"step\", time_s = 1.0, before_rad = -0.1, after_rad = 0.2 }",
            Intent::Step {
                time_s: 1.0,
                before_rad: -0.1,
                after_rad: 0.2,
            },
        ),
        (
            "{ kind = \"ramp\", start_s = 0.5, end_s = 2.5, from_rad = 0.1, to_rad = 0.4 }",
            Intent::Ramp {
                start_s: 0.5,
                end_s: 2.5,
                from_rad: 0.1,
                to_rad: 0.4,
            },
        ),
        (
            "{ kind = \"lane_change\", start_s = 1.0, duration_s = 2.0, amplitude_rad = 0.15 }",
            Intent::LaneChange {
                start_s: 1.0,
                duration_s: 2.0,
                amplitude_rad: 0.15,
            },
        ),
        (
            "{ kind = \"table\", points = [[0.0, 0.0], [1.0, 0.3], [2.5, -0.2]] }",
            Intent::Table {
                points: vec![(0.0, 0.0), (1.0, 0.3), (2.5, -0.2)],
            },
        ),
    ];
    for (i, (toml, intent)) in shapes.iter().enumerate() {
        // Human with that shape, automation with its own ramp; no script length (no hold).
        let text = format!(
            "[human]\npath = {toml}\nk_h = [ {{ from_s = 0.0, value = 1.0 }}, {{ from_s = 1.5, value = 0.05 }} ]\n\
             b_h = 0.02\n[automation]\npath = {toml}\n"
        );
        let p = script_file(d, &format!("s{i}.toml"), &text);
        let lines = dry(&[&p, "--duration", "4", "--rate-hz", "20"]);
        let human = on(&lines, "HSC_HUMAN_INTENT");
        let auto = on(&lines, "HSC_AUTOMATION_INTENT");
        assert_eq!((human.len(), auto.len()), (80, 80), "{toml}");
        assert_matches(&human, 0.1, |t| intent.angle_rad(t), toml);
        assert_matches(&auto, 0.1, |t| intent.angle_rad(t), toml);
        // K_H/B_H at the current sample, from hsc-control's Profile.
        let k_h = Profile {
            entries: vec![
                hsc_control::scenario::ProfileEntry {
                    from: hsc_control::scenario::Switch::Time(0.0),
                    value: 1.0,
                },
                hsc_control::scenario::ProfileEntry {
                    from: hsc_control::scenario::Switch::Time(1.5),
                    value: 0.05,
                },
            ],
        };
        for l in &human {
            let k = l["sample"].as_u64().unwrap_or_else(|| panic!("sample"));
            assert_eq!(
                f(&l["msg"]["k_h_nm_per_rad"]),
                k_h.value_at(k as usize, 0.1)
            );
            assert_eq!(f(&l["msg"]["b_h_nms_per_rad"]), 0.02);
        }
    }
}

#[test]
fn paper_scenarios_by_name_and_scenario_toml_follow_the_scenario() {
    for (name, run_name) in [("paper-noncoop", "fig4"), ("paper-coop", "fig3_eps0.1")] {
        let sc = paper_run(run_name).unwrap_or_else(|| panic!("{run_name}"));
        let lines = dry(&[name, "--rate-hz", "10", "--duration", "10"]);
        let human = on(&lines, "HSC_HUMAN_INTENT");
        assert_eq!(human.len(), 100);
        assert_matches(&human, 0.1, |t| sc.human_intent_rad(t), name);
        assert_matches(
            &on(&lines, "HSC_AUTOMATION_INTENT"),
            0.1,
            |t| sc.automation_intent_rad(t),
            name,
        );
        for l in &human {
            let k = l["sample"].as_u64().unwrap_or(0) as usize;
            assert_eq!(f(&l["msg"]["k_h_nm_per_rad"]), sc.z_h_at(k).k_nm_per_rad);
            assert_eq!(f(&l["msg"]["b_h_nms_per_rad"]), sc.z_h_at(k).b_nms_per_rad);
            assert_eq!(l["msg"]["source"], format!("hsc-intent {name}"));
        }
    }
    // A scenario file hsc-control accepts: its own intents, Ts and Np; 30 s long by default.
    let fig4 = Path::new(env!("CARGO_MANIFEST_DIR")).join("../control/scenarios/fig4.toml");
    let text = std::fs::read_to_string(&fig4).unwrap_or_else(|e| panic!("{e}"));
    let sc =
        hsc_control::Scenario::from_toml_str(&text, "fig4.toml").unwrap_or_else(|e| panic!("{e}"));
    let lines = dry(&[&fig4.to_string_lossy(), "--rate-hz", "2"]);
    let human = on(&lines, "HSC_HUMAN_INTENT");
    let len = sc.steps as f64 * sc.controller.ts_s;
    assert_eq!(human.len(), (len * 2.0).round() as usize);
    let n = i64::try_from(sc.controller.np + 4).unwrap_or(0);
    assert!(human.iter().all(|l| l["msg"]["n"] == n));
    assert_matches(
        &human,
        sc.controller.ts_s,
        |t| sc.human_intent_rad(t.min(len)),
        "fig4.toml",
    );
    assert!(matches!(
        sc.automation_intent,
        AutomationIntent::ScaledHuman { .. } | AutomationIntent::Own { .. }
    ));
}

#[test]
fn preview_length_spacing_hold_loop_and_start_at() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let p = script_file(
        dir.path(),
        "ramp.toml",
        "duration_s = 1.0\n[human]\npath = { kind = \"ramp\", start_s = 0.0, end_s = 2.0, to_rad = 1.0 }\nk_h = 1.0\n",
    );
    // Np = 5, Ts = 0.05: n = 9 samples from one before the current sample.
    let lines = dry(&[
        &p,
        "--np",
        "5",
        "--ts",
        "0.05",
        "--rate-hz",
        "40",
        "--duration",
        "1.5",
    ]);
    assert_eq!(lines.len(), 60);
    assert!(lines.iter().all(|l| l["channel"] == "HSC_HUMAN_INTENT"));
    let t_first = f(&lines[0]["msg"]["utime"]);
    for (j, l) in lines.iter().enumerate() {
        let m = &l["msg"];
        let t = f(&l["t_s"]);
        assert!((t - j as f64 / 40.0).abs() < 1e-12);
        let k = (t / 0.05 + 1e-9).floor();
        assert_eq!(f(&l["sample"]), k);
        assert!((f(&l["preview_start_t_s"]) - (k - 1.0) * 0.05).abs() < 1e-12);
        assert_eq!((m["n"].as_i64(), m["ts_s"].as_f64()), (Some(9), Some(0.05)));
        assert_eq!(angles(l).len(), 9);
        assert_eq!(m["preview_start_sample"], -1);
        // utime on the nominal 40 Hz grid; preview_start_utime on the Ts grid of script time.
        assert!((f(&m["utime"]) - t_first - j as f64 * 25_000.0).abs() <= 1.0);
        let start_rel = f(&m["preview_start_utime"]) - t_first;
        assert!(
            (start_rel - (k - 1.0) * 50_000.0).abs() <= 1.0,
            "{start_rel}"
        );
        assert_eq!(f(&m["seq"]) - f(&lines[0]["msg"]["seq"]), j as f64);
    }
    // Past the script's end (1 s) the path holds its value at 1 s: 0.5.
    assert_matches(&lines, 0.05, |t| (t.min(1.0) / 2.0).max(0.0), "hold");
    let last = angles(&lines[59]);
    assert!(last.iter().all(|a| (a - 0.5).abs() < 1e-12), "{last:?}");

    // --loop wraps script time into [0, 1).
    let looped = dry(&[&p, "--loop", "--duration", "2", "--rate-hz", "10"]);
    assert_eq!(looped.len(), 20);
    assert_matches(&looped, 0.1, |t| t.rem_euclid(1.0) / 2.0, "loop");

    // --start-at begins inside the script; without --duration the run ends with the script.
    let late = dry(&[&p, "--start-at", "0.6", "--rate-hz", "10"]);
    assert_eq!(late.len(), 4);
    assert!((f(&late[0]["t_s"]) - 0.6).abs() < 1e-12);
    assert_eq!(late[0]["sample"], 6);
    assert_matches(&late, 0.1, |t| t.min(1.0) / 2.0, "start-at");

    // A shipped example with a CSV table: the recorded path and K_H/B_H per row.
    let rec = examples().join("recorded.toml");
    let lines = dry(&[&rec.to_string_lossy(), "--rate-hz", "10"]);
    assert_eq!(lines.len(), 40);
    let csv =
        std::fs::read_to_string(examples().join("recorded.csv")).unwrap_or_else(|e| panic!("{e}"));
    let rows: Vec<Vec<f64>> = csv
        .lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("t_s"))
        .map(|l| {
            l.split(',')
                .map(|c| c.trim().parse().unwrap_or(f64::NAN))
                .collect()
        })
        .collect();
    let table = Intent::Table {
        points: rows.iter().map(|r| (r[0], r[1])).collect(),
    };
    assert_matches(&lines, 0.1, |t| table.angle_rad(t.min(4.0)), "recorded.csv");
    for l in &lines {
        let k = l["sample"].as_u64().unwrap_or(0) as usize;
        assert_eq!(f(&l["msg"]["k_h_nm_per_rad"]), rows[k][2]);
        assert_eq!(f(&l["msg"]["b_h_nms_per_rad"]), rows[k][3]);
    }
}

#[test]
fn every_shipped_example_runs_dry() {
    let mut n = 0;
    for e in std::fs::read_dir(examples()).unwrap_or_else(|e| panic!("{e}")) {
        let p = e.unwrap_or_else(|e| panic!("{e}")).path();
        if p.extension().is_some_and(|x| x == "toml") {
            let lines = dry(&[&p.to_string_lossy(), "--duration", "0.5"]);
            assert!(lines.len() >= 50, "{}", p.display());
            n += 1;
        }
    }
    assert!(n >= 6, "examples missing: {n}");
}

fn fails_with(args: &[&str], code: i32, needle: &str) {
    let out = run(args);
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(code), "{args:?}: {err}");
    assert!(
        err.contains(needle),
        "{args:?}: expected `{needle}` in: {err}"
    );
}

#[test]
fn bad_input_is_located_and_exits_non_zero() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let d = dir.path();
    let bad = script_file(
        d,
        "bad.toml",
        "duration_s = 5.0\n[human]\npath = { kind = \"sine\", amplitude_rad = 0.3, period_s = -2.0 }\nk_h = 1.0\n",
    );
    fails_with(
        &[&bad, "--dry-run"],
        3,
        &format!("{bad}:3:57: human.path.period_s: must be finite and > 0, got -2"),
    );
    let unknown = script_file(
        d,
        "unknown.toml",
        "[human]\npath = { kind = \"sine\", amplitude_rad = 0.3, period_s = 2.0 }\nk_h = 1.0\nk_hh = 2.0\n",
    );
    fails_with(
        &[&unknown, "--dry-run"],
        3,
        &format!("{unknown}:4:1: human.k_hh: unknown field `k_hh`"),
    );
    let entry = script_file(
        d,
        "entry.toml",
        "[human]\npath = { kind = \"step\", time_s = 1.0, after_rad = 0.1 }\n\
         k_h = [ { from_s = 0.0, value = 1.0 }, { from_s = 2.0, value = -1.0 } ]\n",
    );
    fails_with(
        &[&entry, "--dry-run"],
        3,
        &format!("{entry}:3:40: human.k_h[1]: value must be finite and in [0, 1000]"),
    );
    std::fs::write(
        d.join("path.csv"),
        "t_s,angle_rad\n0,0\n# gap\n1,0.1\n2,oops\n",
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let csv = script_file(
        d,
        "csv.toml",
        "[human]\npath = { kind = \"csv\", file = \"path.csv\" }\nk_h = 1.0\n",
    );
    fails_with(
        &[&csv, "--dry-run"],
        3,
        "path.csv:5: angle_rad: `oops` is not a number",
    );
    let scenario = script_file(
        d,
        "sc.toml",
        "human_intent = { kind = \"sine\", amplitude_rad = 0.3 }\n\
         automation_intent = { kind = \"scaled_human\", c = -1.0 }\nk_h = [ { from_step = 0, value = 1.0 } ]\n",
    );
    fails_with(
        &[&scenario, "--dry-run"],
        3,
        &format!("{scenario}:1:16: human_intent: intent kind `sine` needs `period_s`"),
    );
    let endless = script_file(
        d,
        "endless.toml",
        "[automation]\npath = { kind = \"step\", time_s = 1.0, after_rad = 0.1 }\n",
    );
    fails_with(
        &[&endless, "--dry-run", "--loop"],
        3,
        "--loop needs a script length",
    );
    fails_with(
        &["no-such-scenario", "--dry-run"],
        3,
        "paper-coop, paper-noncoop",
    );
    fails_with(
        &["paper-coop", "--dry-run", "--rate-hz", "0"],
        3,
        "--rate-hz",
    );
    fails_with(&["paper-coop", "--dry-run", "--np", "0"], 3, "--np");
    fails_with(
        &["paper-coop", "--start-at", "31", "--dry-run"],
        3,
        "past the end",
    );
    fails_with(
        &["paper-coop", "--dry-run", "--lockstep"],
        2,
        "cannot be used with",
    );
}

// ---- on the bus (private network namespace only) ----

fn url(port: u16) -> String {
    assert!((17861..17870).contains(&port));
    crate::support::bus_url(port)
}

struct Kill(Child);

impl Drop for Kill {
    fn drop(&mut self) {
        if let Ok(None) = self.0.try_wait() {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
}

/// hscd with `args`, output discarded, killed when dropped.
fn spawn_hscd(args: &[&str]) -> Kill {
    Kill(
        Command::new(hscd())
            .args(args)
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::null())
            .spawn()
            .unwrap_or_else(|e| panic!("spawning hscd: {e}")),
    )
}

fn spawn_intent(args: &[&str]) -> Kill {
    Kill(
        Command::new(BIN)
            .args(args)
            // The default verbosity: its summary line (frames, missed) is read.
            .env_remove("RUST_LOG")
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("spawning hsc-intent: {e}")),
    )
}

/// Waits for a successful exit; returns its stderr.
fn wait_ok(mut k: Kill, timeout: Duration) -> String {
    let deadline = Instant::now() + timeout;
    loop {
        if let Ok(Some(status)) = k.0.try_wait() {
            let mut err = String::new();
            if let Some(mut e) = k.0.stderr.take() {
                let _ = std::io::Read::read_to_string(&mut e, &mut err);
            }
            assert!(status.success(), "hsc-intent failed: {status}: {err}");
            return err;
        }
        assert!(Instant::now() < deadline, "hsc-intent did not finish");
        std::thread::sleep(Duration::from_millis(10));
    }
}

#[test]
fn publishes_at_the_rate_with_increasing_seq_and_correct_previews() {
    let _heavy = serial();
    require_netns();
    let u = url(17861);
    let lcm = Lcm::new(&u).unwrap_or_else(|e| panic!("{e}"));
    let hs = lcm
        .subscribe_typed::<human_intent_t>("HSC_HUMAN_INTENT", SubscribeOptions::unlimited())
        .unwrap_or_else(|e| panic!("{e}"));
    let au = lcm
        .subscribe_typed::<automation_intent_t>(
            "HSC_AUTOMATION_INTENT",
            SubscribeOptions::unlimited(),
        )
        .unwrap_or_else(|e| panic!("{e}"));
    let script = examples().join("paper_noncoop.toml");
    let started = Instant::now();
    let child = spawn_intent(&[
        &script.to_string_lossy(),
        "--lcm-url",
        &u,
        "--rate-hz",
        "50",
        "--duration",
        "2",
    ]);
    let stderr = wait_ok(child, Duration::from_secs(20));
    let took = started.elapsed();
    let mut human = Vec::new();
    while let Ok(Some((_, m))) = hs.recv_timeout(Duration::from_millis(300)) {
        human.push(m);
    }
    let mut auto = Vec::new();
    while let Ok(Some((_, m))) = au.recv_timeout(Duration::from_millis(50)) {
        auto.push(m);
    }
    // 50 Hz for 2 s: 100 frames per channel. A wake-up more than a period late skips the
    // frames it missed (how many depends on the machine's load) and counts them, never sends
    // one twice: sent + missed is exactly 100, and every frame sent arrived.
    let field = |name: &str| -> usize {
        stderr
            .lines()
            .filter(|l| l.contains("hsc-intent done"))
            .find_map(|l| {
                l.split_whitespace()
                    .find_map(|w| w.strip_prefix(name)?.strip_prefix('=')?.parse().ok())
            })
            .unwrap_or_else(|| panic!("no {name}= in the summary line: {stderr}"))
    };
    let (frames, missed) = (field("frames"), field("missed"));
    assert_eq!(frames + missed, 100, "{stderr}");
    assert!(frames >= 50, "{frames} frames sent, {missed} missed");
    assert_eq!(human.len(), frames, "human");
    assert_eq!(auto.len(), frames, "automation");
    assert!(
        took >= Duration::from_millis(1950),
        "paced, not burst: {took:?}"
    );
    assert!(
        human.windows(2).all(|w| w[1].seq > w[0].seq),
        "seq increases"
    );
    assert!(human.windows(2).all(|w| w[1].utime >= w[0].utime));
    let span_us = human[human.len() - 1].utime - human[0].utime;
    assert!((1_900_000..2_300_000).contains(&span_us), "{span_us} µs");
    // Script time 0 is one Ts after the first preview's start (first frame at sample 0).
    let origin = human[0].preview_start_utime + 100_000;
    let sc = paper_run("fig4").unwrap_or_else(|| panic!("fig4"));
    for (h, a) in human.iter().zip(&auto) {
        assert_eq!((h.n, h.ts_s, h.preview_start_sample), (24, 0.1, -1));
        assert_eq!(h.preview_start_utime, a.preview_start_utime);
        let rel = h.preview_start_utime - origin;
        assert_eq!(rel % 100_000, 0, "previews on the Ts grid");
        let k0 = rel / 100_000;
        for i in 0..24 {
            let t = (k0 + i) as f64 * 0.1;
            let want = sc.human_intent_rad(t);
            assert!((h.preview_angle_rad[i as usize] - want).abs() < 1e-12);
            assert!((a.preview_angle_rad[i as usize] + want).abs() < 1e-12);
        }
        // The script's K_H profile switches at 3 s; we only ran 2 s.
        assert_eq!((h.k_h_nm_per_rad, h.b_h_nms_per_rad), (1.0, 0.01));
        // Sent when due: the current sample is the one after preview sample 0.
        let now_k = (h.utime - origin).div_euclid(100_000);
        assert!(
            (now_k - (k0 + 1)).abs() <= 1,
            "sample {now_k} vs {}",
            k0 + 1
        );
    }
}

/// What the hscd test saw on the bus.
#[derive(Default)]
struct Seen {
    status: Vec<status_t>,
    events: Vec<event_t>,
    authority: Vec<authority_t>,
    wheel: Vec<hsc_lcmtypes::hsc::wheel_state_t>,
    human: Vec<human_intent_t>,
}

impl Seen {
    /// Publishes a trial command for the adaptive condition (eps 0.1, clamp) and waits for
    /// hscd's answer, which must accept it.
    fn command(
        &mut self,
        lcm: &Lcm,
        sub: &lcm::Subscription,
        seq: i64,
        command: i8,
        trial_id: i32,
    ) -> event_t {
        let cmd = trial_cmd_t {
            utime: seq,
            seq,
            command,
            condition: trial_cmd_t::CONDITION_ADAPTIVE,
            epsilon_nm: 0.1,
            solver: trial_cmd_t::SOLVER_CLAMP,
            fixed_b_a_nms_per_rad: 0.01,
            fixed_k_a_nm_per_rad: 1.0,
            trial_id,
            source: "hsc-intent test".into(),
            ..Default::default()
        };
        lcm.publish_message("HSC_TRIAL_CMD", &cmd)
            .unwrap_or_else(|e| panic!("{e}"));
        let answered = Instant::now() + Duration::from_secs(10);
        while !self.events.iter().any(|e| e.cmd_seq == seq) && Instant::now() < answered {
            self.pump(sub, Duration::from_millis(20));
        }
        let ev = self.events.iter().find(|e| e.cmd_seq == seq).cloned();
        let ev = ev.unwrap_or_else(|| panic!("command {command} not answered"));
        assert_eq!(ev.kind, event_t::KIND_COMMAND_ACCEPTED, "{ev:?}");
        ev
    }

    fn pump(&mut self, sub: &lcm::Subscription, for_: Duration) {
        let until = Instant::now() + for_;
        while Instant::now() < until {
            let Ok(Some(m)) = sub.recv_timeout(Duration::from_millis(20)) else {
                continue;
            };
            match m.channel.as_str() {
                "HSC_STATUS" => self.status.extend(status_t::decode(&m.data).ok()),
                "HSC_EVENT" => self.events.extend(event_t::decode(&m.data).ok()),
                "HSC_AUTHORITY" => self.authority.extend(authority_t::decode(&m.data).ok()),
                "HSC_HUMAN_INTENT" => self.human.extend(human_intent_t::decode(&m.data).ok()),
                _ => self
                    .wheel
                    .extend(hsc_lcmtypes::hsc::wheel_state_t::decode(&m.data).ok()),
            }
        }
    }
}

#[test]
fn a_running_hscd_accepts_the_intents() {
    let _heavy = serial();
    require_netns();
    let u = url(17862);
    let lcm = Lcm::new(&u).unwrap_or_else(|e| panic!("{e}"));
    let all = lcm
        .subscribe(
            "HSC_STATUS|HSC_EVENT|HSC_AUTHORITY|HSC_WHEEL_STATE|HSC_HUMAN_INTENT",
            SubscribeOptions::unlimited(),
        )
        .unwrap_or_else(|e| panic!("{e}"));
    let _daemon = spawn_hscd(&["--lcm-url", &u, "--duration", "12"]);
    let mut seen = Seen::default();
    let ready = Instant::now() + Duration::from_secs(20);
    while seen.status.is_empty() && Instant::now() < ready {
        seen.pump(&all, Duration::from_millis(100));
    }
    assert!(
        !seen.status.is_empty(),
        "no HSC_STATUS from hscd within 20 s"
    );
    let script = examples().join("paper_noncoop.toml");
    let intent = spawn_intent(&[
        &script.to_string_lossy(),
        "--lcm-url",
        &u,
        "--duration",
        "6",
    ]);
    // The trial starts only once the daemon has the previews: a controller step before the
    // first intent arrives holds them (rightly), and hsc-intent's start-up on a loaded machine
    // can take longer than the two commands below.
    let flowing = Instant::now() + Duration::from_secs(20);
    while !seen
        .status
        .iter()
        .any(|s| s.human_intent_received > 0 && s.automation_intent_received > 0)
        && Instant::now() < flowing
    {
        seen.pump(&all, Duration::from_millis(50));
    }
    assert!(
        seen.status
            .iter()
            .any(|s| s.human_intent_received > 0 && s.automation_intent_received > 0),
        "hscd reported no intents within 20 s of starting hsc-intent"
    );
    // Arm and start a trial so the controller consumes the previews every Ts.
    let seq0 = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(1, |d| d.as_micros() as i64);
    for (i, command) in [trial_cmd_t::CMD_ARM, trial_cmd_t::CMD_START_TRIAL]
        .into_iter()
        .enumerate()
    {
        seen.command(&lcm, &all, seq0 + i as i64, command, 7);
    }
    let from = seen.status.len();
    seen.pump(&all, Duration::from_secs(4));
    wait_ok(intent, Duration::from_secs(20));
    let during: Vec<&status_t> = seen.status[from..]
        .iter()
        .filter(|s| s.state == status_t::STATE_RUNNING)
        .collect();
    assert!(
        during.len() >= 3,
        "statuses while running: {}",
        during.len()
    );
    for s in &during {
        assert_eq!(
            (s.human_intent_rejected, s.automation_intent_rejected),
            (0, 0),
            "{s:?}"
        );
        assert!(s.human_intent_received > 0 && s.automation_intent_received > 0);
        for age in [s.human_intent_age_ms, s.automation_intent_age_ms] {
            // Sent every 10 ms; the daemon calls an intent stale at 250 ms.
            assert!((0.0..200.0).contains(&age), "intent age {age} ms: {s:?}");
        }
        assert!(!s.human_preview_held && !s.automation_preview_held, "{s:?}");
        assert_eq!(s.fault_flags, 0, "{s:?}");
    }
    let steps: Vec<&authority_t> = seen.authority.iter().filter(|a| a.trial_id == 7).collect();
    assert!(
        // 4 s of trial at Ts = 0.1: about 40 (fewer reach us on a loaded machine).
        steps.len() >= 10,
        "controller steps in the trial: {}",
        steps.len()
    );
    assert!(
        steps.iter().all(|a| !a.preview_held),
        "the previews cover every horizon"
    );
    // The loop's theta_H and theta_A follow the script in time: the daemon read the previews
    // where they were stamped. (Linear interpolation between Ts samples: < 1e-4 rad here.)
    let first = seen
        .human
        .first()
        .unwrap_or_else(|| panic!("no human intent seen"));
    let origin = first.preview_start_utime + 100_000;
    let sc = paper_run("fig4").unwrap_or_else(|| panic!("fig4"));
    let last_sent = seen.human.last().map_or(0, |h| h.utime);
    let checked: Vec<_> = seen
        .wheel
        .iter()
        .filter(|w| w.utime > origin + 300_000 && w.utime < last_sent)
        .collect();
    assert!(
        checked.len() > 1000,
        "wheel states to check: {}",
        checked.len()
    );
    for w in checked {
        // The loop evaluates at the tick's scheduled time (utime is stamped with the actual).
        let sched_utime = w.utime - (w.actual_ns - w.scheduled_ns) / 1000;
        let t = (sched_utime - origin) as f64 * 1e-6;
        let want = sc.human_intent_rad(t);
        assert!(
            (w.theta_h_rad - want).abs() < 2e-4,
            "t {t}: {} vs {want}",
            w.theta_h_rad
        );
        assert!(
            (w.theta_a_rad + want).abs() < 2e-4,
            "t {t}: {} vs {}",
            w.theta_a_rad,
            -want
        );
    }
}

/// A stand-in daemon on a manual-style clock: wheel states whose loop time runs `speed` times
/// faster than the wall clock (1 ms ticks, one message per `speed` ticks each wall ms), until
/// `stop` is set (or 60 s, a failure bound). Not for a fixed wall time: a loaded machine's
/// sleeps overshoot, and its daemon time would fall short of what the tool waits for.
fn fake_daemon(
    lcm: Lcm,
    epoch_utime: i64,
    speed: u64,
    stop: std::sync::Arc<std::sync::atomic::AtomicBool>,
) -> std::thread::JoinHandle<()> {
    std::thread::spawn(move || {
        let start = Instant::now();
        let mut tick: u64 = 0;
        while !stop.load(std::sync::atomic::Ordering::Relaxed)
            && start.elapsed() < Duration::from_secs(60)
        {
            let ns = tick * 1_000_000;
            let ws = hsc_lcmtypes::hsc::wheel_state_t {
                utime: epoch_utime + (ns / 1000) as i64,
                tick: tick as i64,
                scheduled_ns: ns as i64,
                actual_ns: ns as i64,
                ..Default::default()
            };
            let _ = lcm.publish_message("HSC_WHEEL_STATE", &ws);
            tick += speed;
            std::thread::sleep(Duration::from_millis(1));
        }
    })
}

#[test]
fn lockstep_sends_one_frame_per_daemon_sample_on_the_daemon_timeline() {
    let _heavy = serial();
    require_netns();
    let u = url(17863);
    let lcm = Lcm::new(&u).unwrap_or_else(|e| panic!("{e}"));
    let hs = lcm
        .subscribe_typed::<human_intent_t>("HSC_HUMAN_INTENT", SubscribeOptions::unlimited())
        .unwrap_or_else(|e| panic!("{e}"));
    // A timeline far from the wall clock (year 2001), running at about twice real time
    // (sleep overshoot makes it somewhat slower; only its own stamps matter).
    const EPOCH: i64 = 1_000_000_000_000_000;
    let stop = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let daemon = fake_daemon(lcm.clone(), EPOCH, 2, std::sync::Arc::clone(&stop));
    std::thread::sleep(Duration::from_millis(100));
    let child = spawn_intent(&[
        "paper-noncoop",
        "--lcm-url",
        &u,
        "--lockstep",
        "--duration",
        "2",
        "--start-at",
        "1",
    ]);
    wait_ok(child, Duration::from_secs(20));
    stop.store(true, std::sync::atomic::Ordering::Relaxed);
    let _ = daemon.join();
    let mut human = Vec::new();
    while let Ok(Some((_, m))) = hs.recv_timeout(Duration::from_millis(200)) {
        human.push(m);
    }
    // 2 s of daemon time at Ts = 0.1: samples 10..=29 of script time (start-at 1 s), one frame
    // each; a sample the tool did not see in time is skipped, never sent twice.
    assert!((15..=20).contains(&human.len()), "{} frames", human.len());
    let origin = human[0].preview_start_utime - 9 * 100_000; // first frame: sample 10
    let first_tick_us = origin + 1_000_000 - EPOCH; // script time 1 s = the first tick seen
    assert_eq!(
        first_tick_us % 2000,
        0,
        "origin on a tick of the fake daemon"
    );
    assert!((0..2_000_000).contains(&first_tick_us));
    let sc = paper_run("fig4").unwrap_or_else(|| panic!("fig4"));
    let mut last_k = 9;
    for h in &human {
        let rel = h.preview_start_utime - origin;
        assert_eq!(rel % 100_000, 0, "previews on the daemon's Ts grid");
        let k = rel / 100_000 + 1;
        assert!(k > last_k && k <= 29, "sample {k} after {last_k}");
        last_k = k;
        for (i, a) in h.preview_angle_rad.iter().enumerate() {
            let t = (k - 1 + i as i64) as f64 * 0.1;
            assert!((a - sc.human_intent_rad(t)).abs() < 1e-12);
        }
    }
}

#[test]
fn lockstep_with_a_running_hscd_is_accepted_once_per_ts() {
    let _heavy = serial();
    require_netns();
    let u = url(17864);
    let lcm = Lcm::new(&u).unwrap_or_else(|e| panic!("{e}"));
    let st = lcm
        .subscribe_typed::<status_t>("HSC_STATUS", SubscribeOptions::unlimited())
        .unwrap_or_else(|e| panic!("{e}"));
    let _daemon = spawn_hscd(&["--lcm-url", &u, "--duration", "8"]);
    let first = st
        .recv_timeout(Duration::from_secs(20))
        .ok()
        .flatten()
        .unwrap_or_else(|| panic!("no HSC_STATUS from hscd within 20 s"));
    let intent = spawn_intent(&[
        "paper-coop",
        "--lcm-url",
        &u,
        "--lockstep",
        "--duration",
        "3",
    ]);
    wait_ok(intent, Duration::from_secs(20));
    // The next status counts everything sent.
    let deadline = Instant::now() + Duration::from_secs(3);
    let mut last = first.1;
    while Instant::now() < deadline {
        if let Ok(Some((_, s))) = st.recv_timeout(Duration::from_millis(100)) {
            last = s;
            if last.human_intent_received >= 30 {
                break;
            }
        }
    }
    // 3 s of daemon time at Ts = 0.1: 30 frames per channel (one sample may be skipped).
    for (received, rejected) in [
        (last.human_intent_received, last.human_intent_rejected),
        (
            last.automation_intent_received,
            last.automation_intent_rejected,
        ),
    ] {
        assert!(
            (29..=30).contains(&received),
            "{received} received: {last:?}"
        );
        assert_eq!(rejected, 0, "{last:?}");
    }
}

#[test]
fn an_endless_dry_run_ends_quietly_when_its_reader_leaves() {
    use std::io::BufRead;
    let mut child = Command::new(BIN)
        .args(["paper-coop", "--loop", "--dry-run"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{e}"));
    let stdout = child.stdout.take().unwrap_or_else(|| panic!("stdout"));
    let mut first = String::new();
    std::io::BufReader::new(stdout)
        .read_line(&mut first)
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(first.contains("HSC_HUMAN_INTENT"), "{first}");
    // The reader is gone (dropped above): the next write fails with EPIPE.
    let out = child.wait_with_output().unwrap_or_else(|e| panic!("{e}"));
    assert!(
        out.status.success(),
        "{:?}: {}",
        out.status,
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
fn sigint_ends_an_endless_run_with_success() {
    let _heavy = serial();
    require_netns();
    let u = url(17865);
    let lcm = Lcm::new(&u).unwrap_or_else(|e| panic!("{e}"));
    let au = lcm
        .subscribe_typed::<automation_intent_t>(
            "HSC_AUTOMATION_INTENT",
            SubscribeOptions::unlimited(),
        )
        .unwrap_or_else(|e| panic!("{e}"));
    let child = spawn_intent(&["paper-coop", "--loop", "--lcm-url", &u, "--rate-hz", "20"]);
    let first = au.recv_timeout(Duration::from_secs(10)).ok().flatten();
    assert!(first.is_some(), "nothing published");
    let pid = child.0.id().to_string();
    let sent = Command::new("kill")
        .args(["-INT", &pid])
        .status()
        .unwrap_or_else(|e| panic!("kill: {e}"));
    assert!(sent.success());
    // It stops at the signal (an endless run has no end to wait for); 5 s bounds a loaded
    // machine's exit, it does not time it.
    wait_ok(child, Duration::from_secs(5));
}

/// `hscd --clock manual --lockstep` waits before each trial sample k for intents made for k;
/// `hsc-intent --lockstep --wait-trial` holds the script's start until the trial begins, then
/// sends sample k + 1's frame when the daemon reports step k. Every step of the trial runs on
/// an intent made for it: no LOCKSTEP_TIMEOUT, no fault, no held preview, and the intents sit
/// on the trial's sample grid with the script's values.
#[test]
fn lockstep_drives_a_lockstep_hscd_trial_sample_by_sample() {
    let _heavy = serial();
    require_netns();
    let u = url(17866);
    let lcm = Lcm::new(&u).unwrap_or_else(|e| panic!("{e}"));
    let all = lcm
        .subscribe(
            "HSC_STATUS|HSC_EVENT|HSC_AUTHORITY|HSC_HUMAN_INTENT",
            SubscribeOptions::unlimited(),
        )
        .unwrap_or_else(|e| panic!("{e}"));
    let _daemon = spawn_hscd(&["--lcm-url", &u, "--clock", "manual", "--lockstep"]);
    let mut seen = Seen::default();
    let ready = Instant::now() + Duration::from_secs(20);
    while seen.status.is_empty() && Instant::now() < ready {
        seen.pump(&all, Duration::from_millis(100));
    }
    assert!(
        !seen.status.is_empty(),
        "no HSC_STATUS from hscd within 20 s"
    );
    // 10 s of the non-cooperative script from 2 s in: trial samples 0..=99 are script
    // samples 20..=119.
    let intent = spawn_intent(&[
        "paper-noncoop",
        "--lcm-url",
        &u,
        "--lockstep",
        "--wait-trial",
        "--start-at",
        "2",
        "--duration",
        "10",
    ]);
    // Held frames keep coming while no trial runs (the daemon free-runs).
    let held_until = Instant::now() + Duration::from_secs(10);
    while seen.human.len() < 5 && Instant::now() < held_until {
        seen.pump(&all, Duration::from_millis(50));
    }
    assert!(seen.human.len() >= 5, "no held frames before the trial");
    let seq0 = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(1, |d| d.as_micros() as i64);
    seen.command(&lcm, &all, seq0, trial_cmd_t::CMD_ARM, 11);
    seen.command(&lcm, &all, seq0 + 1, trial_cmd_t::CMD_START_TRIAL, 11);
    // Step 99 is the last one hsc-intent sends a frame for; the daemon then waits at 100.
    let done = Instant::now() + Duration::from_secs(60);
    while !seen
        .authority
        .iter()
        .any(|a| a.trial_id == 11 && a.step == 99)
        && Instant::now() < done
    {
        seen.pump(&all, Duration::from_millis(50));
    }
    wait_ok(intent, Duration::from_secs(20));
    seen.command(&lcm, &all, seq0 + 2, trial_cmd_t::CMD_STOP_TRIAL, 11);
    seen.pump(&all, Duration::from_millis(300));

    let bad: Vec<&event_t> = seen
        .events
        .iter()
        .filter(|e| e.kind == event_t::KIND_FAULT || e.text.contains("LOCKSTEP_TIMEOUT"))
        .collect();
    assert!(bad.is_empty(), "{bad:?}");
    let steps: Vec<&authority_t> = seen.authority.iter().filter(|a| a.trial_id == 11).collect();
    let numbers: Vec<i64> = steps.iter().map(|a| a.step).collect();
    assert_eq!(
        numbers,
        (0..100).collect::<Vec<i64>>(),
        "one step per sample"
    );
    assert!(steps.iter().all(|a| !a.preview_held), "held preview");
    let start = seen
        .events
        .iter()
        .find(|e| e.kind == event_t::KIND_TRIAL_START && e.trial_id == 11)
        .unwrap_or_else(|| panic!("no TRIAL_START"))
        .utime;
    let end = seen
        .events
        .iter()
        .find(|e| e.kind == event_t::KIND_TRIAL_END && e.trial_id == 11)
        .unwrap_or_else(|| panic!("no TRIAL_END: {:?}", seen.events));
    assert_eq!(
        end.to_state,
        status_t::STATE_ARMED,
        "ended by STOP_TRIAL: {end:?}"
    );
    // The trial's frames: one per sample k, preview sample 0 at trial sample k − 1, the
    // script's values from script sample 20 + k − 1.
    let sc = paper_run("fig4").unwrap_or_else(|| panic!("fig4"));
    let mut frames: Vec<&human_intent_t> = seen
        .human
        .iter()
        .filter(|h| h.preview_start_utime >= start - 100_000)
        .collect();
    // A held frame sent for the very tick the trial started on has frame 0's stamp (and its
    // values): the one before the trial's own frame 0.
    if frames.len() > 1 && frames[0].preview_start_utime == frames[1].preview_start_utime {
        frames.remove(0);
    }
    assert_eq!(frames.len(), 100, "frames in the trial");
    for (k, h) in frames.iter().enumerate() {
        assert_eq!(
            h.preview_start_utime,
            start + (k as i64 - 1) * 100_000,
            "frame {k} on the trial's grid"
        );
        for (i, a) in h.preview_angle_rad.iter().enumerate() {
            let t = (20 + k as i64 - 1 + i as i64) as f64 * 0.1;
            assert!((a - sc.human_intent_rad(t)).abs() < 1e-12, "frame {k}[{i}]");
        }
    }
    let last = seen.status.last().unwrap_or_else(|| panic!("no status"));
    assert_eq!(
        (last.human_intent_rejected, last.automation_intent_rejected),
        (0, 0),
        "{last:?}"
    );
}
