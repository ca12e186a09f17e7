//! hsc-replay on driving trials: a lockstep rehearsal with hsc-drive as the world (road torque
//! and simulated participant over HSC_ROAD_TORQUE / HSC_SIM_HUMAN, both journalled by hscd)
//! verifies identical; an altered road torque fails at the first tick it covers, naming the
//! field; the adaptive trial's counterfactual under the fixed condition (the world re-run in
//! process) equals the real fixed rehearsal, and so does a real-time adaptive trial's (run as
//! its lockstep rehearsal); without the world's files it is refused by name; an
//! `hscd --sim-scenario` recording verifies given its scenario's name.
//!
//! The sessions run hscd on UDP multicast: only inside a private network namespace
//! (`HSC_NETNS=1`, ttl=0; `scripts/test` makes it), port 17966.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;

use hsc_lcmtypes::hsc::{road_torque_t, trial_cmd_t};
use lcm::Message;

use crate::support::{
    alter_log, copy_bundle, fixture_dir, journal, record_around_hscd, rehash_log, replay,
    require_netns, run_trials, serial, text,
};

const ADAPTIVE: &str = "[[conditions]]\nname = \"adaptive\"\nkind = \"adaptive\"\neps_nm = 0.1\n";
const FIXED: &str = "[[conditions]]\nname = \"fixed\"\nkind = \"fixed\"\n";

/// One participant, the obstacle scenario cut to 3 s, rehearsed in lockstep with hsc-drive as
/// the world under `conditions` (in order), on port 17966: the trial folders (bundles) in
/// trial order.
fn rehearse(dir: &Path, conditions: &str) -> Vec<PathBuf> {
    trials(dir, conditions, true)
}

/// [`rehearse`]'s protocol run in lockstep (`rehearse`) or in real time (hsc-drive too).
fn trials(dir: &Path, conditions: &str, rehearse: bool) -> Vec<PathBuf> {
    require_netns();
    let scenario = Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("../../drive/examples/scenarios/obstacle-human.toml");
    let protocol = format!(
        "name = \"replay-drive\"\nparticipants = [\"P01\"]\norder = \"fixed\"\nseed = 3\n\
         rest_s = 0.0\ntrial_s = 3.0\n\
         [envelope]\ntorque_max_nm = 5.0\nk_a_max_nm_per_rad = 10.0\nb_a_max_nms_per_rad = 1.0\n\
         {conditions}\
         [[scenarios]]\nname = \"obstacle\"\ndrive = {:?}\n",
        scenario.display().to_string()
    );
    let _g = serial();
    run_trials(dir, &protocol, rehearse, 17966)
}

/// Both conditions, adaptive then fixed.
fn rehearsal() -> &'static [PathBuf] {
    static R: OnceLock<Vec<PathBuf>> = OnceLock::new();
    R.get_or_init(|| {
        let dir = fixture_dir("drive-rehearsal");
        let folders = rehearse(&dir, &format!("{ADAPTIVE}{FIXED}"));
        assert_eq!(folders.len(), 2, "{folders:?}");
        folders
    })
}

/// The fixed condition alone, its daemon's first trial like the adaptive one of
/// [`rehearsal`] (what one daemon carries from trial to trial, the safety counters and the
/// previous condition, is then the same for both).
fn fixed_first() -> &'static Path {
    static R: OnceLock<Vec<PathBuf>> = OnceLock::new();
    &R.get_or_init(|| {
        let dir = fixture_dir("drive-fixed-first");
        let folders = rehearse(&dir, FIXED);
        assert_eq!(folders.len(), 1, "{folders:?}");
        folders
    })[0]
}

/// Both conditions in real time, adaptive then fixed (hscd and hsc-drive on the wall clock), on
/// the bus URL of the rehearsals (the URL is part of the config hash every status carries).
fn real_time() -> &'static [PathBuf] {
    static R: OnceLock<Vec<PathBuf>> = OnceLock::new();
    R.get_or_init(|| {
        let dir = fixture_dir("drive-real-time");
        let folders = trials(&dir, &format!("{ADAPTIVE}{FIXED}"), false);
        assert_eq!(folders.len(), 2, "{folders:?}");
        folders
    })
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
    let mut first_tick = None;
    let altered = alter_log(&b, |channel, data| {
        let mut m = road_torque_t::decode(data)
            .ok()
            .filter(|m| channel == "HSC_ROAD_TORQUE" && m.seq == line.seq)?;
        m.torque_nm += 0.5;
        first_tick = Some(m.tick);
        Some(m.encode().unwrap_or_else(|e| panic!("{e}")))
    });
    assert_eq!(altered, 1);
    rehash_log(&b);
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

/// The adaptive driving rehearsal replayed under the fixed condition (ε, Z_A and solver of
/// the real fixed trial's START_TRIAL), with the world (vehicle, road torque, simulated
/// participant) re-run in process beside the loop, equals the real fixed rehearsal of the same
/// participant and scenario message for message; it is a bundle that verifies, with the
/// driving metrics in its table, and it is not the adaptive session again.
#[test]
fn a_driving_counterfactual_equals_the_fixed_rehearsal() {
    let (adaptive, fixed) = (&rehearsal()[0], fixed_first());
    let f = start_trial(fixed);
    assert_eq!(f.condition, trial_cmd_t::CONDITION_FIXED);
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let cf = dir.path().join("cf");
    let o = replay(&[
        "counterfactual",
        &adaptive.display().to_string(),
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
        &cf.display().to_string(),
    ]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}");
    assert!(
        out.contains("drive.lane_rms_m"),
        "the driving metrics: {out}"
    );
    let o = replay(&[
        "compare",
        &cf.display().to_string(),
        &fixed.display().to_string(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    // The world's metrics too: the re-run world drove as the real fixed trial's did.
    let metrics = |d: &Path| {
        let t = std::fs::read_to_string(d.join("drive.jsonl")).unwrap_or_else(|e| panic!("{e}"));
        let v: serde_json::Value = serde_json::from_str(t.trim()).unwrap_or_else(|e| panic!("{e}"));
        v["metrics"].clone()
    };
    assert_eq!(metrics(&cf), metrics(fixed));
    let o = replay(&["verify", &cf.display().to_string()]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let o = replay(&[
        "compare",
        &cf.display().to_string(),
        &adaptive.display().to_string(),
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
}

/// A driving counterfactual needs hsc-trial's world files: a rehearsal without its trial
/// record (the trial's length), or a real-time trial without its participant file, is refused
/// by name (exit 3) and nothing is written; so is a real-time trial that did not run to its
/// end (no rehearsal of it to run).
#[test]
fn a_driving_counterfactual_without_the_world_files_is_refused_by_name() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let cf = dir.path().join("cf");
    let counterfactual = |b: &Path| {
        replay(&[
            "counterfactual",
            &b.display().to_string(),
            "--condition",
            "fixed",
            "--out",
            &cf.display().to_string(),
        ])
    };
    for (from, role, name) in [
        (rehearsal()[0].as_path(), "trial", "lockstep"),
        (real_time()[0].as_path(), "participant", "real-time"),
    ] {
        let b = dir.path().join(name);
        copy_bundle(from, &b);
        let mut m = hsc_replay::bundle::load(&b).unwrap_or_else(|e| panic!("{e}"));
        m.files.remove(role);
        hsc_replay::bundle::write(&b, &m).unwrap_or_else(|e| panic!("{e}"));
        let o = counterfactual(&b);
        let out = text(&o);
        assert_eq!(o.status.code(), Some(3), "{name}: {out}");
        assert!(
            out.contains(&format!(
                "the driving world cannot be re-run: the bundle names no {role} file"
            )),
            "{name}: {out}"
        );
    }
    // A real-time trial that did not run to its end (here: its DISARM left out of the journal)
    // has no rehearsal to run.
    let b = dir.path().join("unfinished");
    copy_bundle(&real_time()[0], &b);
    let lines = journal(&b);
    let last_cmd = lines
        .iter()
        .rposition(|l| l.channel == "HSC_TRIAL_CMD")
        .unwrap_or_else(|| panic!("no trial command"));
    let kept: Vec<_> = lines
        .into_iter()
        .enumerate()
        .filter(|(i, _)| *i != last_cmd)
        .map(|(_, l)| l)
        .collect();
    std::fs::write(
        b.join("journal.jsonl"),
        hsc_replay::bundle::journal_text(&kept),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let mut m = hsc_replay::bundle::load(&b).unwrap_or_else(|e| panic!("{e}"));
    m.files.insert(
        "journal".into(),
        hsc_replay::bundle::file_entry(&b, "journal.jsonl").unwrap_or_else(|e| panic!("{e}")),
    );
    hsc_replay::bundle::write(&b, &m).unwrap_or_else(|e| panic!("{e}"));
    let o = counterfactual(&b);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(3), "{out}");
    assert!(out.contains("needs a trial that ran to its end"), "{out}");
    assert!(!cf.exists(), "nothing written");
}

/// A real-time driving trial (adaptive) under the fixed condition runs as its lockstep
/// rehearsal (the world re-run beside the loop from the trial's start, hsc-trial's lockstep
/// command ticks): a lockstep counterfactual bundle that verifies, equal to the real fixed
/// rehearsal of the same participant and scenario message for message but for the first
/// status's window (the daemon's run before the trial) and the rounding of loop-time floats
/// (loop seconds from another start tick); its driving metrics are the
/// rehearsal's; the table's original column is the recorded real-time trial's.
///
/// The run's second trial (fixed, its bundle with the run's history) likewise equals the
/// rehearsal's second trial (fixed after adaptive: the same condition carried over) but for the
/// statuses' clip counters, which each daemon carried over from its first trial: a later trial
/// needs no history, as ARM in lockstep resets the simulated wheel, its noise and the
/// telemetry's decimation.
#[test]
fn a_real_time_driving_trials_counterfactual_is_its_rehearsal() {
    let rt = real_time();
    is_its_rehearsal(&rt[0], fixed_first(), &[]);
    let m = hsc_replay::bundle::check(&rt[1]).unwrap_or_else(|e| panic!("{e}"));
    assert!(m.files.contains_key("history_journal"), "{m:?}");
    is_its_rehearsal(&rt[1], &rehearsal()[1], &["clip_count", "clip_peak_nm"]);
}

/// `rt`'s counterfactual under the settings of `fixed`'s START_TRIAL against `fixed`; the status
/// fields in `carried` may differ too (what each daemon carried over from its earlier trials).
fn is_its_rehearsal(rt: &Path, fixed: &Path, carried: &[&str]) {
    let m = hsc_replay::bundle::check(rt).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(m.clock, "realtime");
    let f = start_trial(fixed);
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let cf = dir.path().join("cf");
    let o = replay(&[
        "counterfactual",
        &rt.display().to_string(),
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
        &cf.display().to_string(),
    ]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}");
    let m = hsc_replay::bundle::check(&cf).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        (m.kind.as_str(), m.clock.as_str()),
        ("counterfactual", "lockstep-hold")
    );
    let o = replay(&["verify", &cf.display().to_string()]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));

    // Against the rehearsal, message by message (ticks, stamps, seqs aside): bit for bit but
    // for the first status's window (the ticks since the daemon's status before the trial: its
    // run before the trial) and the last bits of a few floats that the loop computes in seconds
    // of loop time (tick × period: the age of the world's inputs, a preview read between its
    // samples), which the tick the trial started on (the real-time ARM's here, 202 in the
    // rehearsal) rounds otherwise.
    let load = |d: &Path| hsc_replay::session::load(d).unwrap_or_else(|e| panic!("{e}"));
    let (a, b) = (load(&cf), load(fixed));
    let reg = hsc_tools::schema::Registry::hsc().unwrap_or_else(|e| panic!("{e}"));
    let in_trial = |s: &hsc_replay::session::Session, ch: &str| -> Vec<Vec<u8>> {
        let (f, l) = (s.first_tick(), s.last_tick());
        s.outputs[ch]
            .iter()
            .filter(|o| u64::try_from(o.tick).is_ok_and(|t| (f..=l).contains(&t)))
            .map(|o| o.data.clone())
            .collect()
    };
    let (mut identical, mut rounded) = (0, 0);
    for ch in hsc_replay::session::OUTPUT_CHANNELS {
        let (x, y) = (in_trial(&a, ch), in_trial(&b, ch));
        assert_eq!(x.len(), y.len(), "{ch}: as many messages");
        for (i, (mx, my)) in x.iter().zip(&y).enumerate() {
            let diffs = hsc_replay::compare::diff_message(
                &reg,
                ch,
                mx,
                my,
                hsc_replay::compare::Policy::Aligned,
            )
            .unwrap_or_else(|e| panic!("{e}"));
            if diffs.is_empty() {
                identical += 1;
                continue;
            }
            rounded += 1;
            for d in &diffs {
                if ch == "HSC_STATUS"
                    && ((i == 0 && d.field == "window_ticks")
                        || carried.contains(&d.field.as_str()))
                {
                    continue;
                }
                let num = |v: &str| {
                    v.parse::<f64>()
                        .unwrap_or_else(|_| panic!("{ch} {i}: {d:?}"))
                };
                let (p, q) = (num(&d.recorded), num(&d.replayed));
                assert!(
                    (p - q).abs() <= 1e-9 * p.abs().max(1.0),
                    "{ch} message {i}: {d:?}"
                );
            }
        }
    }
    eprintln!("{identical} messages identical, {rounded} within rounding");
    assert!(
        identical > 4000 && rounded * 10 < identical,
        "{identical} identical, {rounded} within rounding"
    );
    let metrics = |d: &Path| {
        let t = std::fs::read_to_string(d.join("drive.jsonl")).unwrap_or_else(|e| panic!("{e}"));
        let v: serde_json::Value = serde_json::from_str(t.trim()).unwrap_or_else(|e| panic!("{e}"));
        v["metrics"].clone()
    };
    assert_eq!(metrics(&cf), metrics(fixed));
    assert_ne!(metrics(&cf), metrics(rt));
    // The original column: the recorded real-time trial's metrics (its own tick count).
    let trial: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(rt.join("trial.json")).unwrap_or_else(|e| panic!("{e}")),
    )
    .unwrap_or_else(|e| panic!("{e}"));
    let csv = std::fs::read_to_string(cf.join("comparison.csv")).unwrap_or_else(|e| panic!("{e}"));
    let ticks = csv
        .lines()
        .find_map(|l| l.strip_prefix("ticks,"))
        .unwrap_or_else(|| panic!("{csv}"));
    assert_eq!(
        ticks.split(',').next(),
        Some(trial["metrics"]["ticks"].to_string().as_str()),
        "{csv}"
    );
}

/// The trial's START_TRIAL as the log holds it.
fn start_trial(dir: &Path) -> trial_cmd_t {
    let mut r = lcm::log::LogReader::open(dir.join("log.lcm")).unwrap_or_else(|e| panic!("{e}"));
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

/// An `hscd --sim-scenario` session recorded from the daemon's start: its intents come from the
/// daemon's built-in scenario, not from the bus, and the bundle does not name it: verify
/// refuses it by name (exit 3) without `--sim-scenario NAME`, and with it replays identical.
#[test]
fn a_sim_scenario_session_verifies_given_its_scenario() {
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
    let _g = serial();
    record_around_hscd(
        url,
        &cfg,
        &journal,
        &session,
        2.5,
        &["--sim-scenario", "paper-coop", "--duration", "0.5"],
    );
    let o = replay(&["verify", &session.display().to_string()]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(3), "{out}");
    assert!(out.contains("an hscd --sim-scenario session"), "{out}");
    assert!(out.contains("--sim-scenario NAME"), "{out}");
    // Given the name hscd ran with, the built-in scenario is replayed: identical.
    let o = replay(&[
        "verify",
        &session.display().to_string(),
        "--sim-scenario",
        "paper-coop",
    ]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}");
    assert!(out.contains("messages identical"), "{out}");
    // Another scenario's intents differ.
    let o = replay(&[
        "verify",
        &session.display().to_string(),
        "--sim-scenario",
        "paper-noncoop",
    ]);
    assert_eq!(o.status.code(), Some(1), "{}", text(&o));
}
