//! hsc-replay against real sessions: bundles made by `hsc-trial --start-daemon` (a lockstep
//! rehearsal of 2 participants × 2 conditions, and a real-time run), then `verify` (passes;
//! fails at the right tick naming the field when an input, the config or the seed differs),
//! the refusal of a bundle without its journal, `counterfactual --condition fixed` equal to the
//! real fixed rehearsal, a sweep of 3 values on 4 bundles writing 12 bundles, and the
//! recordings of `hsc-log record --bundle` (the simulated set in real time, and the hardware
//! set on `hsc-bridge-emu`) verifying from the daemon's start.
//!
//! The sessions run hscd on UDP multicast: only inside a private network namespace
//! (`HSC_NETNS=1`, ttl=0; `scripts/test` makes it), ports 17961 (both rehearsals, one after
//! the other), 17962, 17964 and 17965.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::sync::OnceLock;

use hsc_lcmtypes::hsc::{automation_intent_t, trial_cmd_t};
use lcm::Message;

use crate::support::{
    alter_log, bin, copy_bundle, counterfactual_as_fixed, first_start_trial, fixture_dir, journal,
    record_around_hscd, rehash_log, replay, require_netns, run_trials, serial, text,
};

const PROTOCOL: &str = "name = \"replay\"\nparticipants = [PARTICIPANTS]\norder = \"fixed\"\n\
    seed = 5\nrest_s = 0.0\ntrial_s = TRIAL_S\n\
    [envelope]\ntorque_max_nm = 5.0\nk_a_max_nm_per_rad = 10.0\nb_a_max_nms_per_rad = 1.0\n\
    CONDITIONS    [[scenarios]]\nname = \"noncoop\"\nscript = \"paper-noncoop\"\n";

const ADAPTIVE: &str = "[[conditions]]\nname = \"adaptive\"\nkind = \"adaptive\"\neps_nm = 0.1\n";
const FIXED: &str = "[[conditions]]\nname = \"fixed\"\nkind = \"fixed\"\n\
    z_a = { b_nms_per_rad = 0.01, k_nm_per_rad = 1.0 }\n";

/// Runs a protocol with hsc-trial (`--start-daemon`, `--rehearse` when `rehearse`) and returns
/// the trial folders (bundles) in trial order.
fn run_protocol(
    dir: &Path,
    participants: &str,
    conditions: &str,
    trial_s: f64,
    rehearse: bool,
    port: u16,
) -> Vec<PathBuf> {
    let protocol = PROTOCOL
        .replace("PARTICIPANTS", participants)
        .replace("CONDITIONS", conditions)
        .replace("TRIAL_S", &trial_s.to_string());
    run_trials(dir, &protocol, rehearse, port)
}

/// The lockstep rehearsal: P1 adaptive, P1 fixed, P2 adaptive, P2 fixed (2 s each).
fn rehearsal() -> &'static [PathBuf] {
    static R: OnceLock<Vec<PathBuf>> = OnceLock::new();
    R.get_or_init(|| {
        require_netns();
        let _g = serial();
        let dir = fixture_dir("rehearsal");
        let folders = run_protocol(
            &dir,
            "\"P1\", \"P2\"",
            &format!("{ADAPTIVE}{FIXED}"),
            2.0,
            true,
            17961,
        );
        assert_eq!(folders.len(), 4, "{folders:?}");
        folders
    })
}

/// P1's fixed trial alone, the first (and only) trial of its daemon: what the daemon carries
/// from one trial to the next (the safety counters, the previous condition) is the same as
/// for the adaptive trial of [`rehearsal`], which was its daemon's first too.
/// The same bus URL as [`rehearsal`] (one after the other, under [`serial`]): the URL is part of
/// the config and so of the config hash every status carries.
fn fixed_first() -> &'static Path {
    static R: OnceLock<Vec<PathBuf>> = OnceLock::new();
    &R.get_or_init(|| {
        require_netns();
        let _g = serial();
        let dir = fixture_dir("fixed-first");
        let folders = run_protocol(&dir, "\"P1\"", FIXED, 2.0, true, 17961);
        assert_eq!(folders.len(), 1, "{folders:?}");
        folders
    })[0]
}

#[test]
fn every_rehearsal_bundle_verifies_identical() {
    for b in rehearsal() {
        let o = replay(&["verify", &b.display().to_string()]);
        let out = text(&o);
        assert_eq!(o.status.code(), Some(0), "{out}");
        assert!(
            out.contains("identical:") && out.contains("messages identical"),
            "{out}"
        );
    }
    let m = hsc_replay::bundle::check(&rehearsal()[0]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        (m.kind.as_str(), m.clock.as_str()),
        ("trial", "lockstep-hold")
    );
    assert_eq!(m.condition.as_deref(), Some("adaptive"));
    assert!(
        m.software
            .iter()
            .any(|p| p.name == "hscd" && p.version.starts_with("hscd "))
    );
}

#[test]
fn a_bundle_without_its_journal_is_refused_naming_it() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let b = dir.path().join("b");
    copy_bundle(&rehearsal()[0], &b);
    std::fs::remove_file(b.join("journal.jsonl")).unwrap_or_else(|e| panic!("{e}"));
    let o = replay(&["verify", &b.display().to_string()]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(3), "{out}");
    assert!(
        out.contains("incomplete bundle: the journal is missing"),
        "{out}"
    );
}

#[test]
fn an_altered_input_fails_at_its_tick_naming_the_field() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let b = dir.path().join("b");
    copy_bundle(&rehearsal()[1], &b);
    // The 6th automation intent the loop took in (sample 5 of the trial): its preview moved.
    let line = journal(&b)
        .into_iter()
        .filter(|l| l.channel == "HSC_AUTOMATION_INTENT")
        .nth(5)
        .unwrap_or_else(|| panic!("no 6th automation intent"));
    let altered = alter_log(&b, |channel, data| {
        let mut m = automation_intent_t::decode(data)
            .ok()
            .filter(|m| channel == "HSC_AUTOMATION_INTENT" && m.seq == line.seq)?;
        for a in &mut m.preview_angle_rad {
            *a += 0.05;
        }
        Some(m.encode().unwrap_or_else(|e| panic!("{e}")))
    });
    assert_eq!(altered, 1);
    // Unchanged manifest: the log is not the one the bundle was made with.
    let o = replay(&["verify", &b.display().to_string()]);
    assert_eq!(o.status.code(), Some(3), "{}", text(&o));
    assert!(
        text(&o).contains("the log (log.lcm) is not the file"),
        "{}",
        text(&o)
    );
    rehash_log(&b);
    let o = replay(&["verify", &b.display().to_string()]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(1), "{out}");
    assert!(
        out.contains(&format!("DIFFERENT at tick {} on HSC_AUTHORITY", line.tick)),
        "the controller step of that sample differs first ({line:?}):\n{out}"
    );
    assert!(out.contains("tau_a_nm: recorded"), "{out}");
    assert!(
        out.contains(&format!("HSC_AUTOMATION_INTENT seq {}", line.seq)),
        "that tick's inputs are listed:\n{out}"
    );
}

#[test]
fn another_config_or_seed_fails_at_the_first_tick_naming_the_field() {
    let b = &rehearsal()[0];
    let first = journal(b)[0].tick;
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let cfg = std::fs::read_to_string(b.join("hscd.toml")).unwrap_or_else(|e| panic!("{e}"));
    let other = dir.path().join("other.toml");
    let changed = cfg.replace("overrun_fault_s = 2.0", "overrun_fault_s = 3.0");
    assert_ne!(
        changed, cfg,
        "the generated config sets overrun_fault_s = 2.0"
    );
    std::fs::write(&other, changed).unwrap_or_else(|e| panic!("{e}"));
    let o = replay(&[
        "verify",
        &b.display().to_string(),
        "--config",
        &other.display().to_string(),
    ]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(1), "{out}");
    assert!(
        out.contains(&format!("DIFFERENT at tick {first} on HSC_STATUS")),
        "{out}"
    );
    assert!(out.contains("config_hash: recorded"), "{out}");

    let o = replay(&["verify", &b.display().to_string(), "--seed", "7"]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(1), "{out}");
    assert!(
        out.contains(&format!("DIFFERENT at tick {first} on HSC_WHEEL_STATE")),
        "{out}"
    );
    assert!(out.contains("grip_force_n: recorded"), "{out}");
    // --from/--to: a window without any difference of the seed... there is none (the grip
    // noise differs on every tick), so a window is checked on the unchanged replay instead.
    let o = replay(&[
        "verify",
        &b.display().to_string(),
        "--from",
        &(first + 500).to_string(),
        "--to",
        &(first + 900).to_string(),
    ]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}");
    assert!(out.contains("identical: 401 ticks"), "{out}");
}

#[test]
fn the_adaptive_session_replayed_fixed_equals_the_fixed_rehearsal() {
    let (adaptive, fixed) = (&rehearsal()[0], fixed_first());
    let f = first_start_trial(fixed);
    assert_eq!(f.condition, trial_cmd_t::CONDITION_FIXED);
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let cf = dir.path().join("cf");
    let o = counterfactual_as_fixed(adaptive, &f, &cf);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}");
    assert!(out.contains("mean_authority_share"), "the table: {out}");
    let o = replay(&[
        "compare",
        &cf.display().to_string(),
        &fixed.display().to_string(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    // The counterfactual is a bundle of the same shape: it verifies too.
    let o = replay(&["verify", &cf.display().to_string()]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    // And it is not simply the adaptive session again.
    let o = replay(&[
        "compare",
        &cf.display().to_string(),
        &adaptive.display().to_string(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
    let m = hsc_replay::bundle::check(&cf).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(m.kind, "counterfactual");
    assert_eq!(m.condition.as_deref(), Some("fixed"));
}

#[test]
fn a_sweep_over_3_values_on_4_bundles_writes_12_bundles() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let out = dir.path().join("sweep");
    let mut args = vec!["counterfactual".to_string()];
    args.extend(rehearsal().iter().map(|b| b.display().to_string()));
    args.extend(
        [
            "--condition",
            "adaptive",
            "--sweep",
            "eps=0.05,0.1,0.2",
            "--jobs",
            "2",
            "--out",
        ]
        .map(String::from),
    );
    args.push(out.display().to_string());
    let refs: Vec<&str> = args.iter().map(String::as_str).collect();
    let o = replay(&refs);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let mut bundles = Vec::new();
    for b in std::fs::read_dir(&out).unwrap_or_else(|e| panic!("{e}")) {
        for v in std::fs::read_dir(b.unwrap_or_else(|e| panic!("{e}")).path())
            .unwrap_or_else(|e| panic!("{e}"))
        {
            let p = v.unwrap_or_else(|e| panic!("{e}")).path();
            let m = hsc_replay::bundle::check(&p).unwrap_or_else(|e| panic!("{e}"));
            bundles.push((p, m));
        }
    }
    assert_eq!(bundles.len(), 12, "{bundles:?}");
    let mut changes: Vec<String> = bundles
        .iter()
        .filter_map(|(_, m)| m.counterfactual.as_ref().map(|c| c.changes.join(" ")))
        .collect();
    changes.sort();
    changes.dedup();
    assert_eq!(
        changes,
        [
            "condition=adaptive eps=0.05",
            "condition=adaptive eps=0.1",
            "condition=adaptive eps=0.2"
        ]
    );
}

/// Both trials of a real-time hsc-trial run verify: the first from its own inputs, the second
/// from the daemon's history its bundle carries.
#[test]
fn a_real_time_session_verifies_identical() {
    require_netns();
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let folders = {
        let _g = serial();
        run_protocol(
            dir.path(),
            "\"P1\"",
            &format!("{ADAPTIVE}{FIXED}"),
            1.0,
            false,
            17962,
        )
    };
    assert_eq!(folders.len(), 2);
    let m = hsc_replay::bundle::check(&folders[0]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(m.clock, "realtime");
    // The first trial of the daemon: nothing came before its first input.
    let o = replay(&["verify", &folders[0].display().to_string()]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}");
    assert!(out.contains("messages identical"), "{out}");
    // The second: the wheel and the grip noise ran on from the first; its bundle carries the
    // daemon's history (the first trial's inputs), replayed from tick 0, and verifies.
    let m = hsc_replay::bundle::check(&folders[1]).unwrap_or_else(|e| panic!("{e}"));
    assert!(m.files.contains_key("history_journal"), "{m:?}");
    let o = replay(&["verify", &folders[1].display().to_string()]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}");
    assert!(out.contains("messages identical"), "{out}");
    // Without it, the replay from the trial's own bundle differs (what the history is for).
    let dir2 = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let b = dir2.path().join("b");
    copy_bundle(&folders[1], &b);
    let mut m = hsc_replay::bundle::load(&b).unwrap_or_else(|e| panic!("{e}"));
    m.files.remove("history_journal");
    m.files.remove("history_log");
    hsc_replay::bundle::write(&b, &m).unwrap_or_else(|e| panic!("{e}"));
    let o = replay(&["verify", &b.display().to_string()]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
}

/// `hsc-log record --bundle` from before hscd starts until after it stopped (real time, no
/// inputs): the whole session, tick 0 to the shutdown, verifies.
#[test]
fn a_recording_from_the_daemon_start_verifies_identical() {
    require_netns();
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let d = dir.path();
    let url = "udpm://239.255.76.67:17964?ttl=0";
    let cfg = d.join("hscd.in.toml");
    std::fs::write(
        &cfg,
        format!("[drivers]\nset = \"sim\"\n[lcm]\nurl = \"{url}\"\n"),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let journal = d.join("run.journal.jsonl");
    let session = d.join("s");
    let _g = serial();
    record_around_hscd(url, &cfg, &journal, &session, 3.0, &["--duration", "1.0"]);
    let m = hsc_replay::bundle::check(&session).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        (m.kind.as_str(), m.clock.as_str()),
        ("recording", "realtime")
    );
    let o = replay(&["verify", &session.display().to_string()]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}");
    assert!(out.contains("identical: 1000 ticks (0..=999)"), "{out}");
}

/// A hardware session on `hsc-bridge-emu` (the rig's microcontroller on a pseudo-terminal),
/// recorded with `hsc-log record --bundle` from the daemon's start with a wheel state on every
/// tick: replayed from its recorded encoder and grip samples, it verifies.
#[test]
fn a_hardware_emulator_session_verifies_identical() {
    require_netns();
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let d = dir.path();
    let url = "udpm://239.255.76.67:17965?ttl=0";
    let link = d.join("tty");
    let cal = d.join("rig.toml");
    hsc_drivers::hardware::HardwareCalibration::nominal()
        .save(&cal)
        .unwrap_or_else(|e| panic!("{e}"));
    let cfg = d.join("hscd.in.toml");
    std::fs::write(
        &cfg,
        format!(
            "[loop]\nrate_hz = 250\n[watchdog]\nencoder_timeout_s = 0.2\ngrip_timeout_s = 0.3\n\
             motor_command_timeout_s = 0.2\nbridge_heartbeat_timeout_s = 0.3\n\
             overrun_fault_s = 2.0\n[publish]\nwheel_state_decimation = 1\n\
             [drivers]\nset = \"hardware\"\n[drivers.hardware]\ndevice = \"{}\"\n\
             calibration = \"{}\"\n[lcm]\nurl = \"{url}\"\n",
            link.display(),
            cal.display()
        ),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let journal = d.join("run.journal.jsonl");
    let session = d.join("s");
    let _g = serial();
    /// The emulator, stopped however the test ends.
    struct Emu(std::process::Child);
    impl Drop for Emu {
        fn drop(&mut self) {
            let _ = self.0.kill();
            let _ = self.0.wait();
        }
    }
    let _emu = Emu(Command::new(bin("hsc-bridge-emu"))
        .arg("--link")
        .arg(&link)
        .args(["--duration", "30", "-q"])
        .stdout(std::process::Stdio::null())
        .spawn()
        .unwrap_or_else(|e| panic!("hsc-bridge-emu: {e}")));
    let t0 = std::time::Instant::now();
    while std::fs::symlink_metadata(&link).is_err() {
        assert!(t0.elapsed().as_secs() < 10, "the emulator did not come up");
        std::thread::sleep(std::time::Duration::from_millis(10));
    }
    record_around_hscd(url, &cfg, &journal, &session, 5.0, &["--duration", "2.0"]);
    let m = hsc_replay::bundle::check(&session).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(m.driver_set, "hardware");
    let o = replay(&["verify", &session.display().to_string()]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}");
    assert!(out.contains("identical: 500 ticks (0..=499)"), "{out}");
}
