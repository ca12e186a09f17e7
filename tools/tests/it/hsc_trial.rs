//! hsc-trial: protocol parsing and ordering, the envelope refusal, a small protocol end to end
//! against hscd (results sane, report written), resume after SIGKILL with no trial run twice or
//! skipped, an E-stop stopping the protocol cleanly, and `--rehearse` in lockstep (full-length
//! trials, the same Z_A sequence on two runs).
//!
//! Bus tests run hscd (spawned by hsc-trial) on UDP multicast: only inside a private network
//! namespace (`HSC_NETNS=1`), ttl=0, one port per test in 17971..17979, one test at a time.

use crate::support::{hscd_bin, require_netns, serial};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use hsc_tools::trial::order::{balanced_latin_square, latin_square, schedule};
use hsc_tools::trial::protocol::{OrderKind, parse};

fn url(port: u16) -> String {
    assert!((17971..17980).contains(&port));
    crate::support::bus_url(port)
}

const ENVELOPE: &str =
    "[envelope]\ntorque_max_nm = 5.0\nk_a_max_nm_per_rad = 10.0\nb_a_max_nms_per_rad = 1.0\n";
const CONDITIONS: &str = "[[conditions]]\nname = \"adaptive\"\nkind = \"adaptive\"\neps_nm = 0.1\n\
    [[conditions]]\nname = \"fixed\"\nkind = \"fixed\"\nz_a = { b_nms_per_rad = 0.01, k_nm_per_rad = 1.0 }\n";

fn protocol_text(participants: &str, order: &str, trial_s: f64, scenarios: &[&str]) -> String {
    let mut s = format!(
        "name = \"test\"\nparticipants = [{participants}]\norder = \"{order}\"\nseed = 5\n\
         rest_s = 30.0\nrehearse_trial_s = {trial_s}\n{ENVELOPE}{CONDITIONS}"
    );
    for sc in scenarios {
        s += &format!(
            "[[scenarios]]\nname = \"{}\"\nscript = \"paper-{sc}\"\n",
            sc
        );
    }
    s
}

fn write_protocol(dir: &Path, text: &str) -> PathBuf {
    let p = dir.join("protocol.toml");
    std::fs::write(&p, text).unwrap_or_else(|e| panic!("{e}"));
    p
}

fn trial_cmd(protocol: &Path, out: &Path, port: u16) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_hsc-trial"));
    c.arg("run")
        .arg(protocol)
        .arg("--out")
        .arg(out)
        .args(["--start-daemon", "--rehearse", "--lcm-url", &url(port)])
        .arg("--hscd")
        .arg(hscd_bin())
        .env_remove("RUST_LOG");
    c
}

/// Runs `hsc-trial run` (built by `cmd`); when the only failure is hscd's OVERRUN fault (a
/// scheduling stall of the shared machine, not hsc-trial's doing) it continues the same DIR
/// with `--retry-failed`, at most twice. Returns the last output and whether it retried.
fn run_tolerating_overrun(cmd: impl Fn() -> Command, out: &Path) -> (std::process::Output, bool) {
    let mut o = cmd().output().unwrap_or_else(|e| panic!("{e}"));
    let mut retried = false;
    for _ in 0..2 {
        let overrun = o.status.code() == Some(1)
            && out.join("results.json").exists()
            && results(out).iter().any(|r| {
                r["outcome"] == "failed" && r["reason"].as_str().unwrap_or("").contains("OVERRUN")
            });
        if !overrun {
            break;
        }
        eprintln!("hscd latched OVERRUN (machine stall); continuing with --retry-failed");
        retried = true;
        o = cmd()
            .arg("--retry-failed")
            .output()
            .unwrap_or_else(|e| panic!("{e}"));
    }
    (o, retried)
}

fn read_json(p: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    serde_json::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", p.display()))
}

fn results(out: &Path) -> Vec<serde_json::Value> {
    read_json(&out.join("results.json"))
        .as_array()
        .cloned()
        .unwrap_or_else(|| panic!("results.json is not an array"))
}

// --- pure: protocol and order -------------------------------------------------------------

#[test]
fn protocol_errors_name_file_line_col_and_key() {
    let base = Path::new(".");
    let text = protocol_text("\"P1\"", "fixed", 1.0, &["noncoop"]).replace("seed = 5", "seeed = 5");
    let e = parse(&text, "p.toml", base)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(e.starts_with("p.toml:4:1:") && e.contains("seeed"), "{e}");
    let text = protocol_text("\"P1\"", "fixed", 1.0, &["noncoop"])
        .replace("rest_s = 30.0", "rest_s = -1.0");
    // The located error's parts, as well as its text.
    let located = parse(&text, "p.toml", base).err();
    assert!(
        located
            .as_ref()
            .is_some_and(|l| l.file == "p.toml" && l.key == "rest_s" && l.position.is_some()),
        "{located:?}"
    );
    let e = parse(&text, "p.toml", base)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(e.starts_with("p.toml:5:") && e.contains("rest_s"), "{e}");
    let text = protocol_text("\"P1\"", "sideways", 1.0, &["noncoop"]);
    let e = parse(&text, "p.toml", base)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(
        e.contains("p.toml:3:") && e.contains("balanced_latin_square"),
        "{e}"
    );
    let text = protocol_text("\"P1\", \"P1\"", "fixed", 1.0, &["noncoop"]);
    let e = parse(&text, "p.toml", base)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(e.contains("unique"), "{e}");
    let text = protocol_text("\"P1\"", "fixed", 1.0, &["noncoop"])
        .replace("seed = 5", "seed = 5\nrepetitions = 4000000000");
    let e = parse(&text, "p.toml", base)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(
        e.contains("8000000000 trials") && e.contains("at most 10000"),
        "{e}"
    );
    let text = protocol_text("\"P1\"", "fixed", 1.0, &["nosuch"]);
    let e = parse(&text, "p.toml", base)
        .err()
        .map(|e| e.to_string())
        .unwrap_or_default();
    assert!(e.contains("scenarios") && e.contains("nosuch"), "{e}");
}

#[test]
fn protocol_fields_and_the_example_parse() {
    let text = protocol_text(
        "\"P1\", \"P2\"",
        "balanced_latin_square",
        2.5,
        &["coop", "noncoop"],
    );
    let p = parse(&text, "p.toml", Path::new(".")).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(p.participants, ["P1", "P2"]);
    assert_eq!(p.order, OrderKind::BalancedLatinSquare);
    assert_eq!((p.conditions.len(), p.scenarios.len()), (2, 2));
    assert_eq!(p.rehearse_trial_s, 2.5);
    assert_eq!(p.conditions[1].z_a.k_nm_per_rad, 1.0);
    let example = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/protocols/paper.toml");
    let ex = hsc_tools::trial::protocol::load(&example).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        schedule(&ex).len(),
        8,
        "2 participants x 2 conditions x 2 scenarios"
    );
}

#[test]
fn schedules_counterbalance_and_random_is_reproducible() {
    let p = |order: &str, who: &str| {
        parse(
            &protocol_text(who, order, 1.0, &["coop", "noncoop"]),
            "p.toml",
            Path::new("."),
        )
        .unwrap_or_else(|e| panic!("{e}"))
    };
    let four = "\"A\", \"B\", \"C\", \"D\"";
    // Balanced Latin square over the 4 cells: every position holds every cell once across the
    // 4 participants, and each ordered pair of cells is adjacent exactly once.
    let s = schedule(&p("balanced_latin_square", four));
    assert_eq!(s.len(), 16);
    let cell = |t: &hsc_tools::trial::order::PlannedTrial| t.condition * 2 + t.scenario;
    let rows: Vec<Vec<usize>> = s.chunks(4).map(|c| c.iter().map(cell).collect()).collect();
    assert_eq!(rows, balanced_latin_square(4));
    let mut pairs = std::collections::HashSet::new();
    for r in &rows {
        for w in r.windows(2) {
            assert!(pairs.insert((w[0], w[1])), "pair {w:?} twice");
        }
    }
    assert_eq!(pairs.len(), 12);
    let rows: Vec<Vec<usize>> = schedule(&p("latin_square", four))
        .chunks(4)
        .map(|c| c.iter().map(cell).collect())
        .collect();
    assert_eq!(rows, latin_square(4));
    let ids: Vec<u32> = s.iter().map(|t| t.trial_id).collect();
    assert_eq!(ids, (0..16).collect::<Vec<_>>());
    let a = schedule(&p("random", four));
    assert_eq!(a, schedule(&p("random", four)), "same seed, same order");
    let orders: std::collections::HashSet<Vec<usize>> =
        a.chunks(4).map(|c| c.iter().map(cell).collect()).collect();
    assert!(orders.len() > 1, "participants get different random orders");
    let fixed = schedule(&p("fixed", four));
    assert!(fixed.chunks(4).all(|c| c.iter().map(cell).eq(0..4)));
}

#[test]
fn refuses_a_daemon_beyond_the_envelope_before_the_first_trial() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let text = protocol_text("\"P1\"", "fixed", 1.0, &["noncoop"])
        .replace("torque_max_nm = 5.0", "torque_max_nm = 2.0")
        .replace("k_a_max_nm_per_rad = 10.0", "k_a_max_nm_per_rad = 0.5");
    let proto = write_protocol(dir.path(), &text);
    let out = dir.path().join("out");
    // The check comes before hscd starts, so this needs no bus (the port is never opened).
    let o = trial_cmd(&proto, &out, 17971)
        .output()
        .unwrap_or_else(|e| panic!("{e}"));
    let err = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(err.contains("refusing to start"), "{err}");
    assert!(
        err.contains("limits.torque_max_nm = 5 exceeds the envelope's 2"),
        "{err}"
    );
    assert!(
        err.contains("condition fixed K_A = 1 exceeds the envelope's 0.5"),
        "{err}"
    );
    assert!(!out.join("hscd.log").exists(), "hscd was not started");
    assert!(!out.join("P1").exists(), "no trial was run");
}

// --- against hscd ---------------------------------------------------------------------------

#[test]
fn small_protocol_end_to_end_with_sane_results_and_report() {
    require_netns();
    let _g = serial();
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let proto = write_protocol(
        dir.path(),
        &protocol_text("\"P1\"", "fixed", 5.0, &["noncoop"]),
    );
    let out = dir.path().join("out");
    let t0 = Instant::now();
    let (o, _) = run_tolerating_overrun(|| trial_cmd(&proto, &out, 17972), &out);
    let (stdout, stderr) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    assert!(o.status.success(), "{stderr}\n{stdout}");
    assert!(
        t0.elapsed() < Duration::from_secs(40),
        "rest is skipped under --rehearse"
    );
    assert!(
        stderr.contains("[1/2] trial 0 P1 adaptive noncoop"),
        "{stderr}"
    );
    assert!(stdout.contains("summary per condition"), "{stdout}");
    let rows = results(&out);
    assert_eq!(rows.len(), 2);
    for (i, r) in rows.iter().enumerate() {
        assert_eq!(r["trial_id"], i as u64);
        assert_eq!(r["outcome"], "done", "{r}");
        assert_eq!(r["metrics"]["fault_flags"], 0);
        assert_eq!(r["dropped"], 0);
        // --rehearse --start-daemon: lockstep, the full 30-s script, one step per Ts.
        assert_eq!(r["planned_s"], 30.0, "{r}");
        assert_eq!(r["metrics"]["steps"], 300, "30 s at Ts 0.1: {r}");
        let folder = out.join(r["folder"].as_str().unwrap_or(""));
        assert!(folder.join("log.lcm").is_file() && folder.join("log.lcm.manifest.json").is_file());
        let man = read_json(&folder.join("log.lcm.manifest.json"));
        assert_eq!(man["participant"], "P1");
        assert_eq!(man["trial"], i.to_string());
        assert_eq!(man["daemon"]["config_hash"], r["daemon_config_hash"]);
    }
    let m = |i: usize, k: &str| rows[i]["metrics"][k].as_f64().unwrap_or(f64::NAN);
    assert_eq!(rows[0]["condition"], "adaptive");
    assert_eq!(rows[1]["condition"], "fixed");
    // Non-cooperative: the adaptive controller lowers the conflict and hands authority back.
    assert!(
        m(0, "mean_abs_differential_torque_nm") < 0.6 * m(1, "mean_abs_differential_torque_nm"),
        "{rows:?}"
    );
    assert!(m(0, "mean_authority_share") < m(1, "mean_authority_share"));
    assert!((0.0..=1.0).contains(&m(1, "mean_authority_share")));
    assert!(m(0, "rms_differential_torque_nm") >= m(0, "mean_abs_differential_torque_nm"));
    assert!((0.0..=30.0).contains(&m(0, "time_total_torque_below_eps_s")));
    // The table on disk.
    let csv = std::fs::read_to_string(out.join("results.csv")).unwrap_or_default();
    assert_eq!(csv.lines().count(), 3);
    assert!(csv.starts_with("trial_id,participant,condition"), "{csv}");
    // report DIR: table, summary, plots.
    std::fs::remove_dir_all(out.join("report")).unwrap_or_else(|e| panic!("{e}"));
    let o = Command::new(env!("CARGO_BIN_EXE_hsc-trial"))
        .arg("report")
        .arg(&out)
        .output()
        .unwrap_or_else(|e| panic!("{e}"));
    let stdout = String::from_utf8_lossy(&o.stdout);
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert!(stdout.contains("noncoop    adaptive       1"), "{stdout}");
    for f in ["conditions.png", "conditions.svg"] {
        let len = std::fs::metadata(out.join("report").join(f)).map_or(0, |m| m.len());
        assert!(len > 10_000, "{f}: {len} bytes");
    }
    let svg = std::fs::read_to_string(out.join("report/conditions.svg")).unwrap_or_default();
    assert!(svg.contains("noncoop, fixed"), "panel titles in the SVG");
}

#[test]
fn resumes_after_sigkill_with_no_trial_run_twice_or_skipped() {
    require_netns();
    let _g = serial();
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let proto = write_protocol(
        dir.path(),
        &protocol_text("\"P1\", \"P2\"", "latin_square", 2.0, &["noncoop"]),
    );
    let out = dir.path().join("out");
    let mut child = trial_cmd(&proto, &out, 17973)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap_or_else(|e| panic!("{e}"));
    // Kill it in the middle of trial 1 (trial 0 done).
    let t0 = Instant::now();
    loop {
        assert!(
            t0.elapsed() < Duration::from_secs(30),
            "trial 1 never started"
        );
        let p = out.join("progress.json");
        if p.exists() {
            let v = read_json(&p);
            if v["trials"]["1"]["state"] == "running"
                && out.join("P1/trial-001-fixed-noncoop/log.lcm").exists()
            {
                break;
            }
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    // A lockstep trial takes about a second of wall time: kill it early in trial 1.
    std::thread::sleep(Duration::from_millis(50));
    child.kill().unwrap_or_else(|e| panic!("{e}"));
    let _ = child.wait();
    let first = read_json(&out.join("P1/trial-000-adaptive-noncoop/trial.json"));
    // The spawned hscd dies with its parent; give it its shutdown.
    std::thread::sleep(Duration::from_millis(500));
    let (o, retried) = run_tolerating_overrun(|| trial_cmd(&proto, &out, 17973), &out);
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert!(o.status.success(), "{stderr}");
    if !retried {
        assert!(stderr.contains("4 trials (1 already finished)"), "{stderr}");
    }
    assert!(
        !stderr.contains("trial 0 P1"),
        "trial 0 is not run again: {stderr}"
    );
    let rows = results(&out);
    let ids: Vec<u64> = rows.iter().filter_map(|r| r["trial_id"].as_u64()).collect();
    assert_eq!(ids, [0, 1, 2, 3], "every trial once");
    assert!(rows.iter().all(|r| r["outcome"] == "done"));
    assert_eq!(
        rows[0]["start_utime"], first["start_utime"],
        "trial 0 kept as it was"
    );
    let prog = read_json(&out.join("progress.json"));
    let attempts = |id: &str| prog["trials"][id]["attempts"].as_u64().unwrap_or(0);
    assert_eq!(attempts("0"), 1, "trial 0 ran once");
    if !retried {
        assert_eq!(attempts("1"), 2, "the interrupted trial ran again");
        assert_eq!((attempts("2"), attempts("3")), (1, 1));
    } else {
        assert!(attempts("1") >= 2);
    }
    assert!(
        out.join("P1/trial-001-fixed-noncoop.interrupted-1")
            .is_dir()
    );
    assert!(out.join("P1/trial-001-fixed-noncoop/trial.json").is_file());
    // Each trial's log holds only its own trial.
    for r in &rows {
        assert_eq!(r["metrics"]["steps"], 300, "full-length 30 s trial: {r}");
    }
}

#[test]
fn an_estop_mid_trial_stops_the_protocol_cleanly() {
    use hsc_lcmtypes::hsc::{estop_t, event_t};
    use lcm::{Lcm, Message, SubscribeOptions};
    require_netns();
    let _g = serial();
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let proto = write_protocol(
        dir.path(),
        &protocol_text("\"P1\"", "fixed", 20.0, &["noncoop"]),
    );
    let out = dir.path().join("out");
    let port = 17974;
    let lcm = Lcm::new(&url(port)).unwrap_or_else(|e| panic!("{e}"));
    let events = lcm
        .subscribe("HSC_EVENT", SubscribeOptions::unlimited())
        .unwrap_or_else(|e| panic!("{e}"));
    let child = trial_cmd(&proto, &out, port)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{e}"));
    let t0 = Instant::now();
    'wait: loop {
        assert!(t0.elapsed() < Duration::from_secs(20), "no trial started");
        while let Ok(Some(m)) = events.recv_timeout(Duration::from_millis(50)) {
            if event_t::decode(&m.data).is_ok_and(|e| e.kind == event_t::KIND_TRIAL_START) {
                break 'wait;
            }
        }
    }
    std::thread::sleep(Duration::from_millis(50));
    let stop = estop_t {
        utime: 1,
        seq: 1,
        source: "test".into(),
        reason: "test button".into(),
    };
    lcm.publish_message("HSC_ESTOP", &stop)
        .unwrap_or_else(|e| panic!("{e}"));
    // From the E-stop, not from the spawn (a loaded machine's start-up is not the point).
    let stopped = Instant::now();
    let o = child.wait_with_output().unwrap_or_else(|e| panic!("{e}"));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(1), "{stderr}");
    assert!(
        stopped.elapsed() < Duration::from_secs(15),
        "stopped at once, not after 20 s"
    );
    assert!(stderr.contains("FAILED: E-stop"), "{stderr}");
    let rows = results(&out);
    assert_eq!(rows.len(), 1, "trial 1 never ran");
    assert_eq!(rows[0]["outcome"], "failed");
    assert!(rows[0]["reason"].as_str().unwrap_or("").contains("E-stop"));
    let prog = read_json(&out.join("progress.json"));
    assert_eq!(prog["trials"]["0"]["state"], "failed");
    assert!(prog["trials"].get("1").is_none());
    assert!(!out.join("P1/trial-001-fixed-noncoop").exists());
    // hscd was shut down by hsc-trial (its summary line is the last thing in its log).
    let log = std::fs::read_to_string(out.join("hscd.log")).unwrap_or_default();
    assert!(log.contains("\"final_state\":\"ESTOP\""), "{log}");
}

#[test]
fn sigint_stops_the_trial_in_order_and_leaves_it_unfinished() {
    require_netns();
    let _g = serial();
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let proto = write_protocol(
        dir.path(),
        &protocol_text("\"P1\"", "fixed", 20.0, &["noncoop"]),
    );
    let out = dir.path().join("out");
    let child = trial_cmd(&proto, &out, 17975)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap_or_else(|e| panic!("{e}"));
    let folder = out.join("P1/trial-000-adaptive-noncoop");
    let t0 = Instant::now();
    while !folder.join("log.lcm").exists() {
        assert!(
            t0.elapsed() < Duration::from_secs(20),
            "trial 0 never started"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    std::thread::sleep(Duration::from_millis(150));
    let pid = i32::try_from(child.id()).unwrap_or_else(|e| panic!("{e}"));
    // SAFETY: kill(2) on our own child.
    unsafe {
        libc::kill(pid, libc::SIGINT);
    }
    let t1 = Instant::now();
    let o = child.wait_with_output().unwrap_or_else(|e| panic!("{e}"));
    let stderr = String::from_utf8_lossy(&o.stderr);
    assert_eq!(o.status.code(), Some(130), "{stderr}");
    assert!(
        t1.elapsed() < Duration::from_secs(15),
        "stops at once, not after 20 s"
    );
    assert!(
        stderr.contains("interrupted: trial 0 will be rerun"),
        "{stderr}"
    );
    let prog = read_json(&out.join("progress.json"));
    assert_eq!(prog["trials"]["0"]["state"], "running", "left unfinished");
    assert!(!folder.join("trial.json").exists());
    // The log was closed properly, and the daemon was disarmed before it was stopped.
    let man = read_json(&folder.join("log.lcm.manifest.json"));
    assert_eq!(man["end_reason"], "trial end");
    let log = std::fs::read_to_string(out.join("hscd.log")).unwrap_or_default();
    assert!(log.contains("\"final_state\":\"IDLE\""), "{log}");
}

/// One rehearsal of the example protocol (`examples/protocols/paper.toml`, the README's first
/// command), run once per test process and read by the two tests that need it: the main job's
/// checks and the first of the two rehearsals compared byte for byte (each used to run its
/// own, 8 full-length trials each). Its folder lives as long as the process
/// ([`hsc_testkit::process_dir`]: a `TempDir` in a static would stay in /tmp for good).
struct PaperRehearsal {
    out: PathBuf,
    output: std::process::Output,
    elapsed: Duration,
    retried: bool,
}

/// The port of every paper rehearsal here (the fixture's and the second run of
/// [`two_rehearsals_of_the_main_job_are_identical`]): the same, so that the two can agree.
const PAPER_PORT: u16 = 17976;

fn paper_example() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/protocols/paper.toml")
}

/// The shared rehearsal; the caller holds [`serial`] (it is a heavy run).
fn paper_rehearsal() -> &'static PaperRehearsal {
    static RUN: std::sync::OnceLock<PaperRehearsal> = std::sync::OnceLock::new();
    RUN.get_or_init(|| {
        let out = hsc_testkit::process_dir(env!("CARGO_TARGET_TMPDIR"), "paper-rehearsal")
            .join("trial-out");
        let t0 = Instant::now();
        let (output, retried) =
            run_tolerating_overrun(|| trial_cmd(&paper_example(), &out, PAPER_PORT), &out);
        PaperRehearsal {
            out,
            output,
            elapsed: t0.elapsed(),
            retried,
        }
    })
}

/// The README's first command: the example protocol, hscd started by hsc-trial, rehearsal:
/// `hscd --clock manual --lockstep`, every trial at its full length (timing not asserted; about
/// 10 s on the development machine).
#[test]
fn main_job_the_example_experiment_with_full_length_trials() {
    require_netns();
    let _g = serial();
    let run = paper_rehearsal();
    let (o, retried, elapsed, out) = (&run.output, run.retried, run.elapsed, &run.out);
    let (stdout, stderr) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    assert!(o.status.success(), "{stderr}\n{stdout}");
    eprintln!("main job: {elapsed:?}");
    if !retried {
        // One run, as the README's command: every trial in order.
        for i in 1..=8 {
            assert!(
                stderr.contains(&format!("[{i}/8] trial {}", i - 1)),
                "progress: {stderr}"
            );
        }
    }
    let rows = results(out);
    assert_eq!(rows.len(), 8);
    assert!(rows.iter().all(|r| r["outcome"] == "done"), "{rows:?}");
    // Full-length trials: 30 s of the paper scripts, one authority sample per Ts = 0.1 s.
    for r in &rows {
        assert_eq!(r["planned_s"], 30.0, "{r}");
        assert_eq!(r["metrics"]["steps"], 300, "{r}");
        assert_eq!(r["dropped"], 0, "{r}");
    }
    let order = |who: &str| -> Vec<String> {
        rows.iter()
            .filter(|r| r["participant"] == who)
            .map(|r| format!("{}/{}", r["condition"], r["scenario"]))
            .collect()
    };
    let (p1, p2) = (order("P01"), order("P02"));
    assert_eq!((p1.len(), p2.len()), (4, 4));
    assert_ne!(p1, p2, "counterbalanced: the participants' orders differ");
    let mut cells = p1.clone();
    cells.sort();
    let mut cells2 = p2.clone();
    cells2.sort();
    assert_eq!(cells, cells2, "each participant gets every cell once");
    // The table and the report on stdout, the plots on disk.
    assert_eq!(
        stdout.lines().filter(|l| l.contains(" done ")).count(),
        8,
        "{stdout}"
    );
    assert!(stdout.contains("summary per condition"), "{stdout}");
    for f in ["conditions.png", "conditions.svg"] {
        assert!(out.join("report").join(f).is_file(), "{f}");
    }
    // Non-cooperative: adaptive below fixed for every participant.
    let d = |who: &str, cond: &str| {
        rows.iter()
            .find(|r| {
                r["participant"] == who && r["condition"] == cond && r["scenario"] == "noncoop"
            })
            .and_then(|r| r["metrics"]["mean_abs_differential_torque_nm"].as_f64())
            .unwrap_or(f64::NAN)
    };
    for who in ["P01", "P02"] {
        assert!(d(who, "adaptive") < d(who, "fixed"), "{who}: {rows:?}");
    }
}

/// An already running daemon: the envelope is checked on `--daemon-config`, and only when that
/// file is the config the daemon publishes the hash of.
#[test]
fn a_running_daemon_is_checked_through_its_config_file_and_hash() {
    require_netns();
    let _g = serial();
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let port = 17977;
    let cfg = |torque: f64| {
        format!(
            "[loop]\nclock = \"realtime\"\n[limits]\ntorque_max_nm = {torque}\n[publish]\n\
             wheel_state_decimation = 10\nstatus_hz = 10\n[lcm]\nurl = \"{}\"\n",
            url(port)
        )
    };
    let running = dir.path().join("running.toml");
    let other = dir.path().join("other.toml");
    std::fs::write(&running, cfg(5.0)).unwrap_or_else(|e| panic!("{e}"));
    std::fs::write(&other, cfg(4.0)).unwrap_or_else(|e| panic!("{e}"));
    let mut hscd = Command::new(hscd_bin())
        .arg("--config")
        .arg(&running)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap_or_else(|e| panic!("{e}"));
    let proto = write_protocol(
        dir.path(),
        &protocol_text("\"P1\"", "fixed", 2.0, &["noncoop"]).replace(
            "[[conditions]]\nname = \"fixed\"\nkind = \"fixed\"\nz_a = { b_nms_per_rad = 0.01, k_nm_per_rad = 1.0 }\n",
            "",
        ),
    );
    let run = |config: &Path, out: &str| {
        Command::new(env!("CARGO_BIN_EXE_hsc-trial"))
            .arg("run")
            .arg(&proto)
            .arg("--out")
            .arg(dir.path().join(out))
            .args(["--rehearse", "--no-report", "--lcm-url", &url(port)])
            .arg("--daemon-config")
            .arg(config)
            .output()
            .unwrap_or_else(|e| panic!("{e}"))
    };
    let wrong = run(&other, "wrong");
    let right = run(&running, "right");
    let _ = hscd.kill();
    let _ = hscd.wait();
    let err = String::from_utf8_lossy(&wrong.stderr);
    assert_eq!(wrong.status.code(), Some(1), "{err}");
    assert!(
        err.contains("not the config checked against the envelope"),
        "{err}"
    );
    assert!(
        !dir.path().join("wrong/P1").exists(),
        "no trial against the wrong config"
    );
    let err = String::from_utf8_lossy(&right.stderr);
    assert!(right.status.success(), "{err}");
    let rows = results(&dir.path().join("right"));
    assert_eq!(rows.len(), 1);
    assert_eq!(rows[0]["outcome"], "done");
    // Without a config file there is nothing to check the envelope against.
    let o = Command::new(env!("CARGO_BIN_EXE_hsc-trial"))
        .arg("run")
        .arg(&proto)
        .arg("--out")
        .arg(dir.path().join("none"))
        .args(["--lcm-url", &url(port)])
        .output()
        .unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(o.status.code(), Some(3));
    assert!(String::from_utf8_lossy(&o.stderr).contains("--daemon-config"));
}

/// (step, K_A, B_A) of every HSC_AUTHORITY step in a trial's log.
fn authority_sequence(log: &Path) -> Vec<(i64, u64, u64)> {
    use hsc_lcmtypes::hsc::authority_t;
    use lcm::Message;
    let mut r = lcm::log::LogReader::open(log).unwrap_or_else(|e| panic!("{e}"));
    let mut out = Vec::new();
    while let Ok(Some(ev)) = r.next_event() {
        if ev.channel == "HSC_AUTHORITY"
            && let Ok(a) = authority_t::decode(&ev.data)
        {
            out.push((
                a.step,
                a.k_a_nm_per_rad.to_bits(),
                a.b_a_nms_per_rad.to_bits(),
            ));
        }
    }
    out
}

/// Lockstep rehearsal: the same protocol twice gives the same Z_A sequence (the daemon takes
/// each sample's intent in at that sample, whatever the wall-clock timing), bit for bit, though
/// the trial starts on another tick in each run (the idle daemon free-runs).
#[test]
fn two_rehearsals_publish_the_same_authority_sequence() {
    require_netns();
    let _g = serial();
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let text = protocol_text("\"P1\"", "fixed", 2.0, &["noncoop"]).replace(
        "[[conditions]]\nname = \"fixed\"\nkind = \"fixed\"\nz_a = { b_nms_per_rad = 0.01, k_nm_per_rad = 1.0 }\n",
        "",
    );
    // Each trial 3 s (a top-level key, before the first table).
    let text = text.replacen("rest_s = 30.0\n", "rest_s = 30.0\ntrial_s = 3.0\n", 1);
    let proto = write_protocol(dir.path(), &text);
    let run = |name: &str| {
        let out = dir.path().join(name);
        let o = trial_cmd(&proto, &out, 17978)
            .arg("--no-report")
            .output()
            .unwrap_or_else(|e| panic!("{e}"));
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        authority_sequence(&out.join("P1/trial-000-adaptive-noncoop/log.lcm"))
    };
    let (a, b) = (run("a"), run("b"));
    assert_eq!(a.len(), 30, "3 s at Ts 0.1");
    assert_eq!(
        a.iter().map(|x| x.0).collect::<Vec<_>>(),
        (0..30).collect::<Vec<i64>>()
    );
    assert_eq!(a, b, "the two rehearsals' Z_A sequences differ");
    // The controller did act (not a trivially equal constant sequence).
    let moved = a.windows(2).filter(|w| w[0].1 != w[1].1).count();
    assert!(moved >= 3, "K_A barely moved: {a:?}");
}

/// Every event of a log: (timestamp, channel, data).
fn log_events(log: &Path) -> Vec<(i64, String, Vec<u8>)> {
    let mut r = lcm::log::LogReader::open(log).unwrap_or_else(|e| panic!("{e}"));
    let mut out = Vec::new();
    while let Some(ev) = r
        .next_event()
        .unwrap_or_else(|e| panic!("{}: {e}", log.display()))
    {
        out.push((ev.timestamp_us, ev.channel, ev.data));
    }
    out
}

/// HSC_STATUS without the fields daemon/README.md lists as not reproducible (the bus side's
/// counters and ages, read by the publisher when it sends the status).
fn status_without_bus_side(data: &[u8]) -> hsc_lcmtypes::hsc::status_t {
    use lcm::Message;
    let mut s = hsc_lcmtypes::hsc::status_t::decode(data).unwrap_or_else(|e| panic!("{e}"));
    for v in [
        &mut s.human_intent_age_ms,
        &mut s.automation_intent_age_ms,
        &mut s.trial_cmd_age_ms,
    ] {
        *v = 0.0;
    }
    for v in [
        &mut s.human_intent_received,
        &mut s.automation_intent_received,
        &mut s.trial_cmd_received,
        &mut s.estop_received,
        &mut s.human_intent_rejected,
        &mut s.automation_intent_rejected,
        &mut s.trial_cmd_rejected,
        &mut s.estop_rejected,
        &mut s.human_intent_dropped,
        &mut s.automation_intent_dropped,
        &mut s.trial_cmd_dropped,
        &mut s.road_torque_received,
        &mut s.road_torque_rejected,
        &mut s.road_torque_clipped,
        &mut s.road_torque_dropped,
        &mut s.road_torque_ignored,
        &mut s.sim_human_received,
        &mut s.sim_human_rejected,
        &mut s.sim_human_dropped,
        &mut s.sim_human_ignored,
    ] {
        *v = 0;
    }
    s
}

/// The check: the README's main job twice into two folders. results.csv and
/// results.json, and every trial's record and manifest, are identical byte for byte; every
/// log has the same events with the same timestamps, channels and bytes, except the fields
/// daemon/README.md lists as wall-clock by definition (HSC_AUTHORITY `solver_time_us`, the
/// bus-side counters and ages of HSC_STATUS), compared field by field without them. And the
/// two simulated participants (the same model) get identical metrics in the same cell.
#[test]
fn two_rehearsals_of_the_main_job_are_identical() {
    use hsc_lcmtypes::hsc::authority_t;
    use lcm::Message;
    require_netns();
    let _g = serial();
    // Rehearsal a is the shared one (the main job's), b a second run of the same command: a
    // difference between any two runs still fails here. a must have run in one go, as b does.
    // b skips the report (2.4 s of plotting here), which hsc-trial draws after the last trial
    // from the files compared below and which changes none of them.
    let first = paper_rehearsal();
    assert!(
        first.output.status.success() && !first.retried,
        "the shared rehearsal needed --retry-failed or failed: {}",
        String::from_utf8_lossy(&first.output.stderr)
    );
    let a = first.out.clone();
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let b = dir.path().join("trial-out");
    let o = trial_cmd(&paper_example(), &b, PAPER_PORT)
        .arg("--no-report")
        .output()
        .unwrap_or_else(|e| panic!("{e}"));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let bytes = |p: &Path| std::fs::read(p).unwrap_or_else(|e| panic!("{}: {e}", p.display()));
    for f in ["results.csv", "results.json"] {
        assert!(bytes(&a.join(f)) == bytes(&b.join(f)), "{f} differs");
    }
    let rows = results(&a);
    assert_eq!(rows.len(), 8);
    let (mut events, mut masked) = (0usize, 0usize);
    for r in &rows {
        assert_eq!(r["outcome"], "done", "{r}");
        let folder = r["folder"].as_str().unwrap_or("");
        for f in ["trial.json", "log.lcm.manifest.json"] {
            let p = Path::new(folder).join(f);
            assert!(
                bytes(&a.join(&p)) == bytes(&b.join(&p)),
                "{} differs",
                p.display()
            );
        }
        let la = log_events(&a.join(folder).join("log.lcm"));
        let lb = log_events(&b.join(folder).join("log.lcm"));
        assert_eq!(la.len(), lb.len(), "{folder}: event counts");
        assert_eq!(la.len() as u64, r["events"].as_u64().unwrap_or(0));
        assert!(
            la.windows(2).all(|w| w[0].0 <= w[1].0),
            "{folder}: timestamps go back"
        );
        for (i, (x, y)) in la.iter().zip(&lb).enumerate() {
            assert_eq!((x.0, &x.1), (y.0, &y.1), "{folder}: event {i}");
            events += 1;
            if x.2 == y.2 {
                continue;
            }
            masked += 1;
            match x.1.as_str() {
                "HSC_STATUS" => assert_eq!(
                    status_without_bus_side(&x.2),
                    status_without_bus_side(&y.2),
                    "{folder}: event {i}"
                ),
                "HSC_AUTHORITY" => {
                    let wall = |d: &[u8]| {
                        let mut m = authority_t::decode(d).unwrap_or_else(|e| panic!("{e}"));
                        m.solver_time_us = 0.0;
                        m
                    };
                    assert_eq!(wall(&x.2), wall(&y.2), "{folder}: event {i}");
                }
                other => panic!("{folder}: event {i} on {other} differs"),
            }
        }
    }
    eprintln!("{events} events compared, {masked} equal only without the wall-clock fields");
    // The same cell of the two participants (one simulated model): the same metrics.
    for r in rows.iter().filter(|r| r["participant"] == "P01") {
        let twin = rows
            .iter()
            .find(|x| {
                x["participant"] == "P02"
                    && x["condition"] == r["condition"]
                    && x["scenario"] == r["scenario"]
            })
            .unwrap_or_else(|| panic!("no P02 twin of {r}"));
        assert_eq!(r["metrics"], twin["metrics"], "{r}\n{twin}");
        assert_eq!(r["events"], twin["events"]);
    }
}
