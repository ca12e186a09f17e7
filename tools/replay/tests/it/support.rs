//! The fixtures every test of this binary shares: the binaries, hsc-trial runs and recordings
//! that make bundles, and the edits a test makes to a bundle's copy.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::{Mutex, MutexGuard};

use lcm::log::{LogReader, LogWriter};

static HEAVY: Mutex<()> = Mutex::new(());

/// One daemon session at a time: the tests run in parallel threads, and two lockstep
/// rehearsals on 2 CPUs make each other's waits time out.
pub fn serial() -> MutexGuard<'static, ()> {
    HEAVY.lock().unwrap_or_else(|p| p.into_inner())
}

/// A fresh directory for a fixture kept in a static (never dropped): under the target dir, one
/// folder per test process, removed by the next run once this process is gone
/// ([`hsc_testkit::process_dir`]; a `TempDir` in a static would stay in /tmp for good).
pub fn fixture_dir(name: &str) -> PathBuf {
    hsc_testkit::process_dir(env!("CARGO_TARGET_TMPDIR"), name)
}

pub fn require_netns() {
    assert!(
        std::env::var("HSC_NETNS").as_deref() == Ok("1"),
        "these tests run hscd on UDP multicast and must run inside a private network namespace \
         with HSC_NETNS=1: run HSC_TEST_ONLY=1 scripts/test -p hsc-replay-tool"
    );
}

/// A workspace binary beside `hsc-replay`.
pub fn bin(name: &str) -> PathBuf {
    let p = Path::new(env!("CARGO_BIN_EXE_hsc-replay")).with_file_name(name);
    assert!(
        p.is_file(),
        "{} is missing: build the workspace first (`cargo build --workspace`; scripts/test does)",
        p.display()
    );
    p
}

pub fn replay(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hsc-replay"))
        .args(args)
        .arg("-q")
        .output()
        .unwrap_or_else(|e| panic!("hsc-replay: {e}"))
}

pub fn text(o: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// Runs the protocol `protocol` (TOML text) with hsc-trial (`--start-daemon`, `--rehearse`
/// when `rehearse`) on `port` and returns the trial folders (bundles) in trial order.
pub fn run_trials(dir: &Path, protocol: &str, rehearse: bool, port: u16) -> Vec<PathBuf> {
    let path = dir.join("protocol.toml");
    std::fs::write(&path, protocol).unwrap_or_else(|e| panic!("{e}"));
    let out = dir.join("out");
    let mut cmd = Command::new(bin("hsc-trial"));
    cmd.arg("run")
        .arg(&path)
        .arg("--out")
        .arg(&out)
        .arg("--start-daemon")
        .args(["--lcm-url", &format!("udpm://239.255.76.67:{port}?ttl=0")])
        .arg("--hscd")
        .arg(bin("hscd"))
        .args(["--no-report", "-q"])
        .env_remove("RUST_LOG");
    if rehearse {
        cmd.arg("--rehearse");
    }
    let o = cmd.output().unwrap_or_else(|e| panic!("hsc-trial: {e}"));
    assert!(o.status.success(), "hsc-trial run: {}", text(&o));
    let results: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(out.join("results.json")).unwrap_or_else(|e| panic!("{e}")),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    results
        .as_array()
        .unwrap_or_else(|| panic!("results.json"))
        .iter()
        .map(|r| out.join(r["folder"].as_str().unwrap_or_default()))
        .collect()
}

/// `hsc-log record --bundle` of `url` for `record_s` into `session`, with hscd (`cfg`,
/// journalling to `journal`, `hscd_args`) started 0.5 s after the recorder and run to its end:
/// a recording from before the daemon's start to after its stop. Returns hscd's output and
/// asserts both succeeded.
pub fn record_around_hscd(
    url: &str,
    cfg: &Path,
    journal: &Path,
    session: &Path,
    record_s: f64,
    hscd_args: &[&str],
) -> Output {
    std::fs::create_dir_all(session).unwrap_or_else(|e| panic!("{e}"));
    let rec = Command::new(bin("hsc-log"))
        .args(["record", "-q", "--lcm-url", url, "-c", "HSC_.*"])
        .args(["--duration", &record_s.to_string()])
        .arg("-o")
        .arg(session.join("log.lcm"))
        .arg("--bundle")
        .arg("--daemon-config")
        .arg(cfg)
        .arg("--journal")
        .arg(journal)
        .spawn()
        .unwrap_or_else(|e| panic!("hsc-log: {e}"));
    std::thread::sleep(std::time::Duration::from_millis(500));
    let o = Command::new(bin("hscd"))
        .arg("--config")
        .arg(cfg)
        .arg("--input-journal")
        .arg(journal)
        .args(hscd_args)
        .env_remove("RUST_LOG")
        .env_remove("HSC_CALIBRATION")
        .output()
        .unwrap_or_else(|e| panic!("hscd: {e}"));
    assert!(o.status.success(), "hscd: {}", text(&o));
    let r = rec.wait_with_output().unwrap_or_else(|e| panic!("{e}"));
    assert!(r.status.success(), "hsc-log record: {}", text(&r));
    o
}

/// A copy of a bundle folder to alter.
pub fn copy_bundle(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap_or_else(|e| panic!("{e}"));
    for e in std::fs::read_dir(from).unwrap_or_else(|e| panic!("{e}")) {
        let e = e.unwrap_or_else(|e| panic!("{e}"));
        if e.path().is_file() {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap_or_else(|e| panic!("{e}"));
        }
    }
    // The run's history (`../../history/…`, outside the trial folder) comes along into the
    // copy itself, the manifest pointing there (same hashes).
    let Ok(mut m) = hsc_replay::bundle::load(to) else {
        return;
    };
    let mut moved = false;
    for f in m.files.values_mut() {
        if let Some(name) = f.path.strip_prefix("../").map(|_| {
            Path::new(&f.path)
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_else(|| panic!("{}: no file name", f.path))
        }) {
            std::fs::copy(from.join(&f.path), to.join(&name)).unwrap_or_else(|e| panic!("{e}"));
            f.path = name;
            moved = true;
        }
    }
    if moved {
        hsc_replay::bundle::write(to, &m).unwrap_or_else(|e| panic!("{e}"));
    }
}

pub fn journal(dir: &Path) -> Vec<hsc_replay::bundle::JournalLine> {
    let t = std::fs::read_to_string(dir.join("journal.jsonl")).unwrap_or_else(|e| panic!("{e}"));
    hsc_replay::bundle::parse_journal(&t).unwrap_or_else(|e| panic!("{e}"))
}

/// Rewrites the bundle's `log.lcm` event by event: `edit(channel, data)` returns the new
/// payload of an event it alters. The manifest is left as it was (see [`rehash_log`]). Returns
/// how many events were altered.
pub fn alter_log(dir: &Path, mut edit: impl FnMut(&str, &[u8]) -> Option<Vec<u8>>) -> usize {
    rewrite_log(dir, |channel, data| edit(channel, data).map(Some))
}

/// [`alter_log`] that leaves out the events `drop(channel, data)` names. Returns how many.
pub fn drop_from_log(dir: &Path, mut drop: impl FnMut(&str, &[u8]) -> bool) -> usize {
    rewrite_log(dir, |channel, data| drop(channel, data).then_some(None))
}

/// The log rewritten: `edit` returns `Some(Some(payload))` for an altered event, `Some(None)`
/// for one left out, `None` to keep it. Returns how many were altered or left out.
fn rewrite_log(dir: &Path, mut edit: impl FnMut(&str, &[u8]) -> Option<Option<Vec<u8>>>) -> usize {
    let src = dir.join("log.lcm");
    let tmp = dir.join("log.tmp");
    let mut altered = 0;
    {
        let mut r = LogReader::open(&src).unwrap_or_else(|e| panic!("{e}"));
        let mut w = LogWriter::create(&tmp).unwrap_or_else(|e| panic!("{e}"));
        while let Some(ev) = r.next_event().unwrap_or_else(|e| panic!("{e}")) {
            let data = match edit(&ev.channel, &ev.data) {
                Some(Some(d)) => {
                    altered += 1;
                    d
                }
                Some(None) => {
                    altered += 1;
                    continue;
                }
                None => ev.data.clone(),
            };
            w.write_event(ev.timestamp_us, &ev.channel, &data)
                .unwrap_or_else(|e| panic!("{e}"));
        }
        w.flush().unwrap_or_else(|e| panic!("{e}"));
    }
    std::fs::rename(&tmp, &src).unwrap_or_else(|e| panic!("{e}"));
    altered
}

/// The bundle's manifest with the log's hash brought up to date (after an edit of the log).
pub fn rehash_log(dir: &Path) {
    let mut b = hsc_replay::bundle::load(dir).unwrap_or_else(|e| panic!("{e}"));
    b.files.insert(
        "log".into(),
        hsc_replay::bundle::file_entry(dir, "log.lcm").unwrap_or_else(|e| panic!("{e}")),
    );
    hsc_replay::bundle::write(dir, &b).unwrap_or_else(|e| panic!("{e}"));
}

/// The first START_TRIAL in a trial folder's log (the settings the trial ran with).
pub fn first_start_trial(dir: &Path) -> hsc_lcmtypes::hsc::trial_cmd_t {
    use hsc_lcmtypes::hsc::trial_cmd_t;
    use lcm::Message;
    let mut r = LogReader::open(dir.join("log.lcm")).unwrap_or_else(|e| panic!("{e}"));
    while let Some(ev) = r.next_event().unwrap_or_else(|e| panic!("{e}")) {
        if ev.channel == "HSC_TRIAL_CMD"
            && let Ok(m) = trial_cmd_t::decode(&ev.data)
            && m.command == trial_cmd_t::CMD_START_TRIAL
        {
            return m;
        }
    }
    panic!("no START_TRIAL in {}", dir.display())
}

/// `hsc-replay counterfactual BUNDLE --condition fixed` with the ε, Z_A and solver of the fixed
/// trial's START_TRIAL `f`, written to `out`.
pub fn counterfactual_as_fixed(
    bundle: &Path,
    f: &hsc_lcmtypes::hsc::trial_cmd_t,
    out: &Path,
) -> Output {
    use hsc_lcmtypes::hsc::trial_cmd_t;
    replay(&[
        "counterfactual",
        &bundle.display().to_string(),
        "--condition",
        "fixed",
        "--set",
        &format!("eps={}", f.epsilon_nm),
        "--set",
        &format!("z_a={},{}", f.fixed_b_a_nms_per_rad, f.fixed_k_a_nm_per_rad),
        "--set",
        if f.solver == trial_cmd_t::SOLVER_BOUNDED {
            "solver=bounded"
        } else {
            "solver=clamp"
        },
        "--out",
        &out.display().to_string(),
    ])
}
