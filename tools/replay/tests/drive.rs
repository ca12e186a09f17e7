//! hsc-replay on driving trials: a lockstep rehearsal with hsc-drive as the world (road torque
//! and simulated participant over HSC_ROAD_TORQUE / HSC_SIM_HUMAN, both journalled by hscd)
//! verifies identical; an altered road torque fails at the first tick it covers, naming the
//! field; a counterfactual of a driving trial is refused by name (exit 3).
//!
//! The sessions run hscd on UDP multicast: only inside a private network namespace
//! (`HSC_NETNS=1`, ttl=0; `scripts/test` makes it), port 17966.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::OnceLock;

use hsc_lcmtypes::hsc::road_torque_t;
use lcm::Message;
use lcm::log::{LogReader, LogWriter};

fn require_netns() {
    assert!(
        std::env::var("HSC_NETNS").as_deref() == Ok("1"),
        "these tests run hscd on UDP multicast and must run inside a private network namespace \
         with HSC_NETNS=1: run HSC_TEST_ONLY=1 scripts/test -p hsc-replay-tool"
    );
}

fn bin(name: &str) -> PathBuf {
    let p = Path::new(env!("CARGO_BIN_EXE_hsc-replay")).with_file_name(name);
    assert!(
        p.is_file(),
        "{} is missing: build the workspace first (`cargo build --workspace`; scripts/test does)",
        p.display()
    );
    p
}

fn replay(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_hsc-replay"))
        .args(args)
        .arg("-q")
        .output()
        .unwrap_or_else(|e| panic!("hsc-replay: {e}"))
}

fn text(o: &Output) -> String {
    format!(
        "status {:?}\nstdout:\n{}\nstderr:\n{}",
        o.status.code(),
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr)
    )
}

/// One participant, both conditions, the obstacle scenario cut to 3 s, rehearsed in lockstep
/// with hsc-drive as the world: the two trial folders (bundles) in trial order.
fn rehearsal() -> &'static [PathBuf] {
    static R: OnceLock<(tempfile::TempDir, Vec<PathBuf>)> = OnceLock::new();
    &R.get_or_init(|| {
        require_netns();
        let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
        let scenario = Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../drive/examples/scenarios/obstacle-human.toml");
        let protocol = dir.path().join("protocol.toml");
        let text_ = format!(
            "name = \"replay-drive\"\nparticipants = [\"P01\"]\norder = \"fixed\"\nseed = 3\n\
             rest_s = 0.0\ntrial_s = 3.0\n\
             [envelope]\ntorque_max_nm = 5.0\nk_a_max_nm_per_rad = 10.0\nb_a_max_nms_per_rad = 1.0\n\
             [[conditions]]\nname = \"adaptive\"\nkind = \"adaptive\"\neps_nm = 0.1\n\
             [[conditions]]\nname = \"fixed\"\nkind = \"fixed\"\n\
             [[scenarios]]\nname = \"obstacle\"\ndrive = {:?}\n",
            scenario.display().to_string()
        );
        std::fs::write(&protocol, text_).unwrap_or_else(|e| panic!("{e}"));
        let out = dir.path().join("out");
        let o = Command::new(bin("hsc-trial"))
            .arg("run")
            .arg(&protocol)
            .arg("--out")
            .arg(&out)
            .args(["--start-daemon", "--rehearse", "--no-report", "-q"])
            .args(["--lcm-url", "udpm://239.255.76.67:17966?ttl=0"])
            .arg("--hscd")
            .arg(bin("hscd"))
            .env_remove("RUST_LOG")
            .output()
            .unwrap_or_else(|e| panic!("hsc-trial: {e}"));
        assert!(o.status.success(), "hsc-trial run: {}", text(&o));
        let results: serde_json::Value = serde_json::from_str(
            &std::fs::read_to_string(out.join("results.json")).unwrap_or_else(|e| panic!("{e}")),
        )
        .unwrap_or_else(|e| panic!("{e}"));
        let folders: Vec<PathBuf> = results
            .as_array()
            .unwrap_or_else(|| panic!("results.json"))
            .iter()
            .map(|r| out.join(r["folder"].as_str().unwrap_or_default()))
            .collect();
        assert_eq!(folders.len(), 2, "{folders:?}");
        (dir, folders)
    })
    .1
}

fn journal(dir: &Path) -> Vec<hsc_replay::bundle::JournalLine> {
    let t = std::fs::read_to_string(dir.join("journal.jsonl")).unwrap_or_else(|e| panic!("{e}"));
    hsc_replay::bundle::parse_journal(&t).unwrap_or_else(|e| panic!("{e}"))
}

fn copy_bundle(from: &Path, to: &Path) {
    std::fs::create_dir_all(to).unwrap_or_else(|e| panic!("{e}"));
    for e in std::fs::read_dir(from).unwrap_or_else(|e| panic!("{e}")) {
        let e = e.unwrap_or_else(|e| panic!("{e}"));
        if e.path().is_file() {
            std::fs::copy(e.path(), to.join(e.file_name())).unwrap_or_else(|e| panic!("{e}"));
        }
    }
}

#[test]
fn every_driving_rehearsal_bundle_verifies_identical() {
    for b in rehearsal() {
        let j = journal(b);
        for ch in ["HSC_ROAD_TORQUE", "HSC_SIM_HUMAN"] {
            assert!(
                j.iter().filter(|l| l.channel == ch).count() > 10,
                "{} journals no {ch}",
                b.display()
            );
        }
        let o = replay(&["verify", &b.display().to_string()]);
        let out = text(&o);
        assert_eq!(o.status.code(), Some(0), "{}: {out}", b.display());
        assert!(out.contains("identical:"), "{out}");
    }
}

#[test]
fn an_altered_road_torque_fails_at_its_first_tick_naming_the_field() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let b = dir.path().join("b");
    copy_bundle(&rehearsal()[1], &b);
    // The 100th road torque the loop took: its value raised by 0.5 N·m.
    let line = journal(&b)
        .into_iter()
        .filter(|l| l.channel == "HSC_ROAD_TORQUE")
        .nth(100)
        .unwrap_or_else(|| panic!("no 100th road torque"));
    let src = b.join("log.lcm");
    let tmp = b.join("log.tmp");
    let mut first_tick = None;
    {
        let mut r = LogReader::open(&src).unwrap_or_else(|e| panic!("{e}"));
        let mut w = LogWriter::create(&tmp).unwrap_or_else(|e| panic!("{e}"));
        while let Some(ev) = r.next_event().unwrap_or_else(|e| panic!("{e}")) {
            let mut data = ev.data.clone();
            if ev.channel == "HSC_ROAD_TORQUE"
                && let Ok(mut m) = road_torque_t::decode(&ev.data)
                && m.seq == line.seq
            {
                m.torque_nm += 0.5;
                first_tick = Some(m.tick);
                data = m.encode().unwrap_or_else(|e| panic!("{e}"));
            }
            w.write_event(ev.timestamp_us, &ev.channel, &data)
                .unwrap_or_else(|e| panic!("{e}"));
        }
        w.flush().unwrap_or_else(|e| panic!("{e}"));
    }
    std::fs::rename(&tmp, &src).unwrap_or_else(|e| panic!("{e}"));
    let mut m = hsc_replay::bundle::load(&b).unwrap_or_else(|e| panic!("{e}"));
    m.files.insert(
        "log".into(),
        hsc_replay::bundle::file_entry(&b, "log.lcm").unwrap_or_else(|e| panic!("{e}")),
    );
    hsc_replay::bundle::write(&b, &m).unwrap_or_else(|e| panic!("{e}"));
    let first_tick =
        first_tick.unwrap_or_else(|| panic!("road torque seq {} not in the log", line.seq));
    let o = replay(&["verify", &b.display().to_string()]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(1), "{out}");
    assert!(
        out.contains(&format!(
            "DIFFERENT at tick {first_tick} on HSC_WHEEL_STATE"
        )),
        "the first tick the altered block covers differs ({line:?}):\n{out}"
    );
    assert!(out.contains("torque_requested_nm: recorded"), "{out}");
}

#[test]
fn a_counterfactual_of_a_driving_trial_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let b = &rehearsal()[0];
    let o = replay(&[
        "counterfactual",
        &b.display().to_string(),
        "--condition",
        "fixed",
        "--out",
        &dir.path().join("cf").display().to_string(),
    ]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(3), "{out}");
    assert!(
        out.contains("a driving trial has no counterfactual in this build"),
        "{out}"
    );
    assert!(!dir.path().join("cf").exists(), "nothing written");
}

/// An `hscd --sim-scenario` session recorded from the daemon's start: its intents come from the
/// daemon's built-in scenario, not from the bus, so verify refuses it by name (exit 3).
#[test]
fn a_sim_scenario_session_is_refused_by_name() {
    require_netns();
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let d = dir.path();
    let url = "udpm://239.255.76.67:17967?ttl=0";
    let cfg = d.join("hscd.in.toml");
    std::fs::write(
        &cfg,
        format!("[drivers]\nset = \"sim\"\n[lcm]\nurl = \"{url}\"\n"),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let journal = d.join("run.journal.jsonl");
    let session = d.join("s");
    std::fs::create_dir_all(&session).unwrap_or_else(|e| panic!("{e}"));
    let rec = Command::new(bin("hsc-log"))
        .args(["record", "-q", "--lcm-url", url, "-c", "HSC_.*"])
        .args(["--duration", "2.5"])
        .arg("-o")
        .arg(session.join("log.lcm"))
        .arg("--bundle")
        .arg("--daemon-config")
        .arg(&cfg)
        .arg("--journal")
        .arg(&journal)
        .spawn()
        .unwrap_or_else(|e| panic!("hsc-log: {e}"));
    std::thread::sleep(std::time::Duration::from_millis(500));
    let o = Command::new(bin("hscd"))
        .arg("--config")
        .arg(&cfg)
        .arg("--input-journal")
        .arg(&journal)
        .args(["--sim-scenario", "paper-coop", "--duration", "0.5"])
        .env_remove("RUST_LOG")
        .output()
        .unwrap_or_else(|e| panic!("hscd: {e}"));
    assert!(o.status.success(), "hscd: {}", text(&o));
    let o = rec.wait_with_output().unwrap_or_else(|e| panic!("{e}"));
    assert!(o.status.success(), "hsc-log record: {}", text(&o));
    let o = replay(&["verify", &session.display().to_string()]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(3), "{out}");
    assert!(out.contains("an hscd --sim-scenario session"), "{out}");
}
