//! The hard clip's counters of a replay that starts mid-session (`hsc_replay::clips`): a
//! real-time recording that joined a running daemon, whose first status (decimated: one every
//! 100 ticks) comes 80 ticks after the trial's ARM, with clips in between. Its statuses count
//! those clips, which a restore of that status's counters before the ARM counted twice.
//!
//! The session is made in process, without the bus: the daemon's loop from its start
//! ([`hsc_daemon::replay::Replay`] run from tick 0 with every input: what hscd publishes, as
//! the recordings of `sessions` verify from the daemon's start) cut to the part a late
//! recorder holds (its log from tick 10, after the daemon's start event), made a bundle as
//! `hsc-log record --bundle` makes one. A torque bound of 0.05 N·m and a fixed K_A of 10 N·m/rad
//! on a 1 rad automation preview clip from ~50 ticks after the ARM on (the slew limit's ramp).

use std::path::Path;

use hsc_daemon::config::Config;
use hsc_daemon::replay::{Input, InputChannel, Output, Replay, ReplayOptions};
use hsc_lcmtypes::hsc::{automation_intent_t, status_t, trial_cmd_t};
use lcm::Message;
use lcm::log::LogWriter;

use crate::support::{replay, text};

/// The daemon's loop time 0, wall-clock µs.
const EPOCH_UTIME: i64 = 1_800_000_000_000_000;
/// The recorder's first tick (the daemon started before it).
const CUT: u64 = 10;
/// The trial's ARM, its first input.
const ARM: u64 = 20;
/// The last tick run.
const LAST: u64 = 450;

/// The daemon's config: real-time clock, a status every 100 ticks, a wheel state every tick, a
/// torque bound the trial's torque reaches within 50 ticks of its ARM (ε below it, as the
/// config requires). The bus URL is never opened (no bus here); it is part of the config hash.
const CONFIG: &str = "[loop]\nclock = \"realtime\"\n[drivers]\nset = \"sim\"\n\
    [controller]\neps_nm = 0.02\n[limits]\ntorque_max_nm = 0.05\n\
    [publish]\nwheel_state_decimation = 1\nstatus_hz = 10\n\
    [lcm]\nurl = \"udpm://239.255.76.67:17968?ttl=0\"\n";

/// One input: its tick, channel, payload, receive stamp.
type Sent = (u64, InputChannel, Vec<u8>, i64);

/// ARM, START_TRIAL (fixed, K_A `k_a`), an automation intent every 50 ticks (a constant 1 rad
/// preview).
fn inputs(k_a: f64) -> Vec<Sent> {
    let stamp = |t: u64| EPOCH_UTIME + i64::try_from(t * 1000).unwrap_or(0);
    let cmd = |t: u64, seq: i64, command: i8| trial_cmd_t {
        utime: stamp(t) - 1,
        seq,
        command,
        source: "test".into(),
        condition: trial_cmd_t::CONDITION_FIXED,
        epsilon_nm: 0.02,
        solver: trial_cmd_t::SOLVER_CLAMP,
        fixed_b_a_nms_per_rad: 0.01,
        fixed_k_a_nm_per_rad: k_a,
        trial_id: 1,
        ..Default::default()
    };
    let mut v: Vec<Sent> = vec![
        (
            ARM,
            InputChannel::TrialCmd,
            enc(&cmd(ARM, 1, trial_cmd_t::CMD_ARM)),
            stamp(ARM),
        ),
        (
            ARM + 2,
            InputChannel::TrialCmd,
            enc(&cmd(ARM + 2, 2, trial_cmd_t::CMD_START_TRIAL)),
            stamp(ARM + 2),
        ),
    ];
    for (i, t) in (ARM + 1..LAST).step_by(50).enumerate() {
        let m = automation_intent_t {
            utime: stamp(t) - 1,
            seq: i64::try_from(i).unwrap_or(0) + 1,
            preview_start_utime: stamp(t),
            preview_start_sample: -1,
            ts_s: 0.01,
            n: 50,
            preview_angle_rad: vec![1.0; 50],
            source: "test".into(),
        };
        v.push((t, InputChannel::AutomationIntent, enc(&m), stamp(t)));
    }
    v.sort_by_key(|s| s.0);
    v
}

fn enc(m: &impl Message) -> Vec<u8> {
    m.encode().unwrap_or_else(|e| panic!("{e}"))
}

/// The daemon's run from tick 0 to [`LAST`] on `inputs`, fed at their ticks: its outputs (the
/// journal records included).
fn daemon_run(inputs: &[Sent]) -> Vec<Output> {
    let cfg = Config::from_toml_str(CONFIG, "hscd.toml").unwrap_or_else(|e| panic!("{e}"));
    let opts = ReplayOptions {
        epoch_utime: EPOCH_UTIME,
        lockstep: false,
        hold: false,
    };
    let mut r = Replay::sim(&cfg, opts).unwrap_or_else(|e| panic!("{e}"));
    let mut out = Vec::new();
    for t in 0..=LAST {
        for (_, channel, data, recv_utime) in inputs.iter().filter(|i| i.0 == t) {
            r.feed(Input::Message {
                channel: *channel,
                data,
                recv_utime: *recv_utime,
            })
            .unwrap_or_else(|e| panic!("{e}"));
        }
        r.tick(t, t * 1_000_000, &mut out);
    }
    out
}

/// The statuses of `outputs` from tick `from` on.
fn statuses(outputs: &[Output], from: i64) -> Vec<status_t> {
    outputs
        .iter()
        .filter_map(|o| match o {
            Output::Status(s) if s.tick >= from => Some((**s).clone()),
            _ => None,
        })
        .collect()
}

/// The run made a bundle in `dir` as a recorder from tick [`CUT`] on holds it (its log, the
/// run's journal, the config): `hsc_replay::bundle::write_recording_bundle`'s, as
/// `hsc-log record --bundle` writes it.
fn recording(dir: &Path, inputs: &[Sent], outputs: &[Output]) -> std::path::PathBuf {
    let session = dir.join("s");
    std::fs::create_dir_all(&session).unwrap_or_else(|e| panic!("{e}"));
    let log = session.join("log.lcm");
    let mut w = LogWriter::create(&log).unwrap_or_else(|e| panic!("{e}"));
    let stamp = |t: u64| EPOCH_UTIME + i64::try_from(t * 1000).unwrap_or(0);
    let mut journal = Vec::new();
    for t in CUT..=LAST {
        for (_, channel, data, recv_utime) in inputs.iter().filter(|i| i.0 == t) {
            w.write_event(
                *recv_utime,
                hsc_daemon::replay::channel_name(*channel),
                data,
            )
            .unwrap_or_else(|e| panic!("{e}"));
        }
        for o in outputs
            .iter()
            .filter(|o| o.tick() == i64::try_from(t).unwrap_or(-1))
        {
            if let Some(line) = hsc_replay::counterfactual::journal_line(o) {
                journal.push(line);
            } else {
                let data = o.encode().unwrap_or_else(|| panic!("{o:?}"));
                w.write_event(stamp(t), o.channel(), &data)
                    .unwrap_or_else(|e| panic!("{e}"));
            }
        }
    }
    w.flush().unwrap_or_else(|e| panic!("{e}"));
    let cfg = dir.join("hscd.in.toml");
    std::fs::write(&cfg, CONFIG).unwrap_or_else(|e| panic!("{e}"));
    let j = dir.join("run.journal.jsonl");
    std::fs::write(&j, hsc_replay::bundle::journal_text(&journal))
        .unwrap_or_else(|e| panic!("{e}"));
    hsc_replay::bundle::write_recording_bundle(&log, &cfg, &j, "udpm://239.255.76.67:17968?ttl=0")
        .unwrap_or_else(|e| panic!("{e:#}"))
}

/// Verify: identical, the first status's count included (before the calibration, the clips of
/// ticks 20..=100 were restored before tick 20 and counted again: `clip_count` at tick 100
/// differed). A counterfactual under K_A = 0.5 (clipping later) has the statuses the daemon
/// would have published under it: calibrated on the recorded inputs, not on its own run.
#[test]
fn a_mid_session_recording_whose_first_window_clips_verifies_identical() {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let sent = inputs(10.0);
    let run = daemon_run(&sent);
    let b = recording(dir.path(), &sent, &run);
    let s = hsc_replay::session::load(&b).unwrap_or_else(|e| panic!("{e}"));
    assert!(!s.from_daemon_start, "a mid-session recording");
    assert_eq!(s.first_tick(), ARM);
    let first = hsc_replay::clips::first_status(&s, ARM).unwrap_or_else(|| panic!("a status"));
    assert_eq!(
        first.tick, 100,
        "the first status comes 80 ticks after the ARM"
    );
    assert!(
        first.clip_count > 5,
        "the window before it clips: {}",
        first.clip_count
    );
    let o = replay(&["verify", &b.display().to_string()]);
    let out = text(&o);
    assert_eq!(o.status.code(), Some(0), "{out}");
    assert!(out.contains("identical: 430 ticks (20..=449)"), "{out}");

    let truth = statuses(&daemon_run(&inputs(0.5)), 100);
    let counted: Vec<i64> = truth.iter().map(|s| s.clip_count).collect();
    assert!(
        counted[0] < first.clip_count && counted.last() > Some(&0),
        "K_A = 0.5 clips, later: {counted:?}"
    );
    let cf = dir.path().join("cf");
    let o = replay(&[
        "counterfactual",
        &b.display().to_string(),
        "--condition",
        "fixed",
        "--set",
        "z_a=0.01,0.5",
        "--out",
        &cf.display().to_string(),
    ]);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    let c = hsc_replay::session::load(&cf).unwrap_or_else(|e| panic!("{e}"));
    let got: Vec<(i64, i64, f64)> = c.outputs["HSC_STATUS"]
        .iter()
        .filter_map(|m| status_t::decode(&m.data).ok())
        .map(|m| (m.tick, m.clip_count, m.clip_peak_nm))
        .collect();
    let want: Vec<(i64, i64, f64)> = truth
        .iter()
        .map(|m| (m.tick, m.clip_count, m.clip_peak_nm))
        .collect();
    assert_eq!(got, want);
}
