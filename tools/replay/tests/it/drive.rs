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

use hsc_lcmtypes::hsc::{road_torque_t, status_t, trial_cmd_t};
use lcm::Message;

use crate::support::{
    alter_log, copy_bundle, counterfactual_as_fixed, drop_from_log, first_start_trial, fixture_dir,
    journal, record_around_hscd, rehash_log, replay, require_netns, run_trials, serial, text,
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
    let f = first_start_trial(fixed);
    assert_eq!(f.condition, trial_cmd_t::CONDITION_FIXED);
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let cf = dir.path().join("cf");
    let o = counterfactual_as_fixed(adaptive, &f, &cf);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}");
    assert!(
        out.contains("drive.lane_rms_m"),
        "the driving metrics: {out}"
    );
    compares_identical(&cf, fixed);
    // The world's metrics too: the re-run world drove as the real fixed trial's did.
    assert_eq!(drive_metrics(&cf), drive_metrics(fixed));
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

/// Both trials of a real-time driving run verify identical. The adaptive one under the fixed
/// condition runs as its lockstep
/// rehearsal (the world re-run beside the loop from the trial's start, hsc-trial's lockstep
/// command ticks, armed on a rehearsal's first trial's tick): a lockstep counterfactual bundle
/// that verifies and equals the real fixed rehearsal of the same participant and scenario
/// message for message (`compare`), with its driving metrics; the table's original column is
/// the recorded real-time trial's.
///
/// The run's second trial (fixed, its bundle with the run's history), planned on the tick the
/// rehearsal's second trial armed on (`plan_at`), equals that trial (fixed after adaptive: the
/// same condition carried over) bit for bit but for the first status's window and the
/// statuses' clip peak, which each daemon carried over from its own first trial (the two first
/// trials reached different peaks; neither clipped, so the counts are compared): the planned
/// trial carries exactly the real-time daemon's counters before its ARM (its first trial's
/// last status). A later trial needs no history for the run itself, as ARM in lockstep resets
/// the simulated wheel, its noise and the telemetry's decimation (the counters are replayed
/// from it).
#[test]
fn a_real_time_driving_trials_counterfactual_is_its_rehearsal() {
    let rt = real_time();
    let fixed = fixed_first();
    let m = hsc_replay::bundle::check(&rt[0]).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(m.clock, "realtime");
    // The world's road torque and hands are sent before the ARM (hsc-drive's `ready` follows
    // its first block). Whether hscd took them a tick before the ARM or on its tick is timing;
    // when before, the first trial names the run's history too, and its replay runs from tick 0
    // with them (without it the replay from the ARM missed the grip they set: under load,
    // trial-000 differed at its ARM tick). Either way it verifies, below.
    let arm_tick = journal(&rt[0])[0].tick;
    let run_dir = rt[0]
        .parent()
        .and_then(Path::parent)
        .unwrap_or_else(|| panic!("{}: not in a run folder", rt[0].display()));
    let run_journal = std::fs::read_to_string(run_dir.join("hscd.journal.jsonl"))
        .unwrap_or_else(|e| panic!("the run's journal: {e}"));
    let run_journal =
        hsc_replay::bundle::parse_journal(&run_journal).unwrap_or_else(|e| panic!("{e}"));
    let before_arm = run_journal.iter().any(|l| l.tick < arm_tick);
    assert_eq!(
        m.files.contains_key("history_journal"),
        before_arm,
        "inputs before the first trial's ARM: {before_arm}; {m:?}"
    );
    // (Both real-time trials verify as recorded, the world's journalled messages fed back.)
    for b in rt {
        let o = replay(&["verify", &b.display().to_string()]);
        assert_eq!(o.status.code(), Some(0), "{}: {}", b.display(), text(&o));
    }
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    // The first status after a real-time ARM comes tens of ticks into the fade-in (statuses
    // are decimated), its clip counters already holding the trial's own first torques (a peak
    // of 1.2e-4 N·m once in CI), which the re-planned first trial must not carry (zero before
    // any ARM, as in the rehearsal's daemon): a copy whose first status after the ARM is the
    // first with a peak (those before it left out, as if never published).
    let arm = i64::try_from(journal(&rt[0])[0].tick).unwrap_or(i64::MAX);
    let statuses = |d: &Path| -> Vec<status_t> {
        hsc_replay::session::load(d)
            .unwrap_or_else(|e| panic!("{e}"))
            .outputs["HSC_STATUS"]
            .iter()
            .filter_map(|o| status_t::decode(&o.data).ok())
            .collect()
    };
    let peaked = statuses(&rt[0])
        .into_iter()
        .find(|m| m.tick >= arm && m.clip_peak_nm > 0.0)
        .unwrap_or_else(|| panic!("no torque in the trial"))
        .tick;
    let src = dir.path().join("rt0");
    copy_bundle(&rt[0], &src);
    drop_from_log(&src, |channel, data| {
        channel == "HSC_STATUS"
            && status_t::decode(data).is_ok_and(|m| (arm..peaked).contains(&m.tick))
    });
    rehash_log(&src);
    let kept = statuses(&src).into_iter().find(|m| m.tick >= arm);
    assert!(
        kept.as_ref()
            .is_some_and(|m| m.tick == peaked && m.clip_peak_nm > 0.0),
        "{kept:?}"
    );
    let sets = settings_of(fixed);
    let cf = dir.path().join("cf");
    let mut args = vec![
        "counterfactual".to_string(),
        src.display().to_string(),
        "--out".to_string(),
        cf.display().to_string(),
    ];
    for s in &sets {
        args.extend(["--set".to_string(), s.clone()]);
    }
    let o = replay(&args.iter().map(String::as_str).collect::<Vec<_>>());
    let out = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}");
    assert!(out.contains("drive.lane_rms_m"), "{out}");
    let m = hsc_replay::bundle::check(&cf).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(
        (m.kind.as_str(), m.clock.as_str()),
        ("counterfactual", "lockstep-hold")
    );
    let o = replay(&["verify", &cf.display().to_string()]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    compares_identical(&cf, fixed);
    assert_eq!(drive_metrics(&cf), drive_metrics(fixed));
    assert_ne!(drive_metrics(&cf), drive_metrics(&rt[0]));
    // The original column: the recorded real-time trial's metrics (its own tick count).
    let trial: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(rt[0].join("trial.json")).unwrap_or_else(|e| panic!("{e}")),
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

    // The second trial, on the ticks of the rehearsal's second trial.
    let later = &rehearsal()[1];
    let m = hsc_replay::bundle::check(&rt[1]).unwrap_or_else(|e| panic!("{e}"));
    assert!(m.files.contains_key("history_journal"), "{m:?}");
    let s = hsc_replay::session::load(&rt[1]).unwrap_or_else(|e| panic!("{e}"));
    let arm = journal(later)[0].tick;
    let planned = hsc_replay::rehearsal::plan_at(&s, arm).unwrap_or_else(|e| panic!("{e}"));
    // It carries what the real-time daemon had counted just before its ARM: its first trial's
    // counters, which its last status (after that trial's DISARM, before this ARM; nothing
    // counts while disarmed) shows.
    let last = statuses(&rt[0])
        .pop()
        .unwrap_or_else(|| panic!("no status"));
    let disarm = journal(&rt[0])
        .iter()
        .rev()
        .find(|l| l.channel == "HSC_TRIAL_CMD")
        .map_or(u64::MAX, |l| l.tick);
    assert!(
        u64::try_from(last.tick).is_ok_and(|t| t > disarm),
        "{last:?}"
    );
    assert_eq!(
        planned.carried_clips,
        Some(hsc_replay::clips::ClipCounters::of(&last))
    );
    let v = hsc_replay::counterfactual::variants(&settings_of(later), &[])
        .unwrap_or_else(|e| panic!("{e}"));
    let cf2 = dir.path().join("cf2");
    hsc_replay::counterfactual::make(&planned, &v[0], &cf2).unwrap_or_else(|e| panic!("{e:#}"));
    let load = |d: &Path| hsc_replay::session::load(d).unwrap_or_else(|e| panic!("{e}"));
    let (a, b) = (load(&cf2), load(later));
    let reg = hsc_tools::schema::Registry::hsc().unwrap_or_else(|e| panic!("{e}"));
    let in_trial = |s: &hsc_replay::session::Session, ch: &str| -> Vec<Vec<u8>> {
        let (f, l) = (s.first_tick(), s.last_tick());
        s.outputs[ch]
            .iter()
            .filter(|o| u64::try_from(o.tick).is_ok_and(|t| (f..=l).contains(&t)))
            .map(|o| o.data.clone())
            .collect()
    };
    let (mut identical, mut carried) = (0, 0);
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
            for d in &diffs {
                assert!(
                    ch == "HSC_STATUS"
                        && ((i == 0 && d.field == "window_ticks") || d.field == "clip_peak_nm"),
                    "{ch} message {i}: {d:?}"
                );
            }
            if diffs.is_empty() {
                identical += 1;
            } else {
                carried += 1;
            }
        }
    }
    assert!(identical > 4000, "{identical} identical, {carried} carried");
    assert_eq!(drive_metrics(&cf2), drive_metrics(later));
}

/// The `--set` items of `dir`'s START_TRIAL (condition, ε, Z_A, solver).
fn settings_of(dir: &Path) -> Vec<String> {
    let f = first_start_trial(dir);
    vec![
        format!(
            "condition={}",
            if f.condition == trial_cmd_t::CONDITION_FIXED {
                "fixed"
            } else {
                "adaptive"
            }
        ),
        format!("eps={}", f.epsilon_nm),
        format!("z_a={},{}", f.fixed_b_a_nms_per_rad, f.fixed_k_a_nm_per_rad),
        if f.solver == trial_cmd_t::SOLVER_BOUNDED {
            "solver=bounded".to_string()
        } else {
            "solver=clamp".to_string()
        },
    ]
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
        // overrun_fault_s = 2 as the other real-time tests: a host stall on a loaded CI
        // machine must not latch OVERRUN (a timing fact that a replay cannot reproduce).
        format!(
            "[drivers]\nset = \"sim\"\n[lcm]\nurl = \"{url}\"\n[watchdog]\noverrun_fault_s = 2.0\n"
        ),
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

/// A driving bundle's world metrics (its `drive.jsonl`).
fn drive_metrics(dir: &Path) -> serde_json::Value {
    let t = std::fs::read_to_string(dir.join("drive.jsonl")).unwrap_or_else(|e| panic!("{e}"));
    let v: serde_json::Value = serde_json::from_str(t.trim()).unwrap_or_else(|e| panic!("{e}"));
    v["metrics"].clone()
}

/// `hsc-replay compare a b` finds the two bundles identical (exit 0).
fn compares_identical(a: &Path, b: &Path) {
    let o = replay(&[
        "compare",
        &a.display().to_string(),
        &b.display().to_string(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
}
