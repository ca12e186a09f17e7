//! hscd on the real-time clock, end to end over LCM with our types: trial commands and their
//! answers, E-stop mid-trial, stale intents, invalid inputs, graceful shutdown (the shutdown
//! flag, which hscd's SIGINT/SIGTERM handlers set; `hardening_kill` sends the real signals to
//! the binary). In process on a named `memq://` bus.

use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use crate::common::{Bus, InProcess, memq};
use hsc_lcmtypes::hsc::{
    automation_intent_t, estop_t, event_t, human_intent_t, status_t, trial_cmd_t, wheel_state_t,
};
use lcm::Lcm;

fn now_utime() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_micros() as i64)
}

fn human(seq: i64, angle: f64) -> human_intent_t {
    let t = now_utime();
    human_intent_t {
        utime: t,
        seq,
        preview_start_utime: t,
        preview_start_sample: -1,
        ts_s: 0.1,
        n: 25,
        preview_angle_rad: vec![angle; 25],
        k_h_nm_per_rad: 1.0,
        b_h_nms_per_rad: 0.01,
        source: "e2e-human".into(),
    }
}

fn automation(seq: i64, angle: f64) -> automation_intent_t {
    let t = now_utime();
    automation_intent_t {
        utime: t,
        seq,
        preview_start_utime: t,
        preview_start_sample: -1,
        ts_s: 0.1,
        n: 25,
        preview_angle_rad: vec![angle; 25],
        source: "e2e-planner".into(),
    }
}

/// Publishes fresh intents every 50 ms (human at 0, automation at 0.5 rad) until dropped.
struct IntentStream {
    stop: Arc<AtomicBool>,
    thread: Option<JoinHandle<()>>,
}

impl IntentStream {
    fn start(lcm: Lcm) -> Self {
        let stop = Arc::new(AtomicBool::new(false));
        let s = stop.clone();
        let thread = std::thread::spawn(move || {
            let mut seq = now_utime();
            while !s.load(Ordering::Relaxed) {
                seq += 1;
                let _ = lcm.publish_message("HSC_HUMAN_INTENT", &human(seq, 0.0));
                let _ = lcm.publish_message("HSC_AUTOMATION_INTENT", &automation(seq, 0.5));
                std::thread::sleep(Duration::from_millis(50));
            }
        });
        Self {
            stop,
            thread: Some(thread),
        }
    }

    fn stop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

impl Drop for IntentStream {
    fn drop(&mut self) {
        self.stop();
    }
}

fn assert_accepted(e: &event_t) {
    assert_eq!(e.kind, event_t::KIND_COMMAND_ACCEPTED, "{e:?}");
}

fn assert_rejected(e: &event_t, reason: i16) {
    assert_eq!(e.kind, event_t::KIND_COMMAND_REJECTED, "{e:?}");
    assert_eq!(e.reason, reason, "{e:?}");
}

/// Up, armed, running with fresh intents and torque faded in.
fn running(port: u16, duration: &str) -> (InProcess, Bus, IntentStream) {
    let u = memq(&format!("e2e-commands-{}", port));
    let mut bus = Bus::new(&u);
    let d = InProcess::start(&u, &["--duration", duration]);
    bus.wait_ready();
    let stream = IntentStream::start(bus.lcm.clone());
    let arm = bus.command(trial_cmd_t::CMD_ARM);
    assert_accepted(&bus.send_command(&arm));
    let start = bus.command(trial_cmd_t::CMD_START_TRIAL);
    assert_accepted(&bus.send_command(&start));
    // Fade-in is 1 s; the safety floor keeps K_A near eps / theta_A toward 0.5 rad, against
    // a human holding 0: about 0.07 N·m once faded in.
    bus.wait_wheel(Duration::from_secs(10), |w| {
        w.state == status_t::STATE_RUNNING && w.torque_applied_nm.abs() > 0.03
    });
    (d, bus, stream)
}

#[test]
fn commands_walk_the_state_machine_and_each_is_answered() {
    let _bus = crate::common::bus_shared();
    let u = memq(&format!("e2e-commands-{}", 17711));
    let mut bus = Bus::new(&u);
    let d = InProcess::start(&u, &["--duration", "30"]);
    bus.wait_ready();
    let mut stream = IntentStream::start(bus.lcm.clone());

    let ping = bus.command(trial_cmd_t::CMD_PING);
    assert_accepted(&bus.send_command(&ping));
    let arm = bus.command(trial_cmd_t::CMD_ARM);
    let ev = bus.send_command(&arm);
    assert_accepted(&ev);
    assert_eq!(ev.to_state, status_t::STATE_ARMED);
    // Rejections: bad state, replayed seq, unknown code, bad value. None is acted on.
    let again = bus.command(trial_cmd_t::CMD_ARM);
    assert_rejected(&bus.send_command(&again), event_t::REASON_BAD_STATE);
    let mut replay = arm.clone();
    replay.command = trial_cmd_t::CMD_DISARM;
    assert_rejected(&bus.send_command(&replay), event_t::REASON_STALE_SEQ);
    let unknown = {
        let mut c = bus.command(trial_cmd_t::CMD_PING);
        c.command = 42;
        c
    };
    assert_rejected(&bus.send_command(&unknown), event_t::REASON_UNKNOWN_COMMAND);
    let mut bad = bus.command(trial_cmd_t::CMD_START_TRIAL);
    bad.epsilon_nm = f64::NAN;
    assert_rejected(&bus.send_command(&bad), event_t::REASON_BAD_VALUE);
    let stop_none = bus.command(trial_cmd_t::CMD_STOP_TRIAL);
    assert_rejected(&bus.send_command(&stop_none), event_t::REASON_NO_TRIAL);
    assert!(
        bus.seen
            .events
            .iter()
            .all(|e| e.to_state != status_t::STATE_RUNNING),
        "a rejected START_TRIAL must not start a trial"
    );

    let start = bus.command(trial_cmd_t::CMD_START_TRIAL);
    let ev = bus.send_command(&start);
    assert_accepted(&ev);
    assert_eq!(ev.to_state, status_t::STATE_RUNNING);
    assert!(bus.pump_until(Duration::from_secs(5), |s| {
        s.events
            .iter()
            .any(|e| e.kind == event_t::KIND_TRIAL_START && e.trial_id == 4)
    }));
    // The controller runs every Ts with the trial's id, and the state is published.
    assert!(bus.pump_until(Duration::from_secs(10), |s| {
        s.authority.iter().filter(|a| a.trial_id == 4).count() >= 5
    }));
    let steps: Vec<i64> = bus.seen.authority.iter().map(|a| a.step).collect();
    assert_eq!(steps[..5], [0, 1, 2, 3, 4]);
    let status_ok = |s: &crate::common::Seen| {
        s.status.iter().any(|st| {
            st.state == status_t::STATE_RUNNING
                && st.trial_cmd_rejected >= 3
                && st.trial_cmd_received >= 8
                && !st.human_preview_held
                && st.human_intent_received > 0
                && st.human_intent_age_ms >= 0.0
                && st.version.starts_with("hscd ")
                && st.config_hash.len() == 16
                && st.driver == "sim"
                && st.period_us == 1000.0
                && st.window_ticks > 0
        })
    };
    assert!(
        bus.pump_until(Duration::from_secs(5), status_ok),
        "status: {:?}",
        bus.seen.status.last()
    );

    let stop = bus.command(trial_cmd_t::CMD_STOP_TRIAL);
    assert_accepted(&bus.send_command(&stop));
    assert!(bus.pump_until(Duration::from_secs(5), |s| {
        s.events.iter().any(|e| e.kind == event_t::KIND_TRIAL_END)
    }));
    let disarm = bus.command(trial_cmd_t::CMD_DISARM);
    let ev = bus.send_command(&disarm);
    assert_accepted(&ev);
    assert_eq!(ev.to_state, status_t::STATE_IDLE);
    let idle = bus.wait_wheel(Duration::from_secs(5), |w| {
        w.state == status_t::STATE_IDLE && w.tick > ev.tick
    });
    assert_eq!(idle.torque_applied_nm, 0.0);
    stream.stop();

    // Every command got exactly one answer (the replayed seq got its own).
    let answers = |seq: i64| bus.seen.events.iter().filter(|e| e.cmd_seq == seq).count();
    for seq in [
        ping.seq,
        again.seq,
        unknown.seq,
        bad.seq,
        start.seq,
        stop.seq,
    ] {
        assert_eq!(answers(seq), 1, "seq {seq}");
    }
    assert_eq!(answers(arm.seq), 2, "the ARM and its replay");
    d.stop(); // as SIGTERM does
    let done = d.wait(Duration::from_secs(10));
    assert!(done.status.success(), "{}", done.stderr);
    assert_eq!(done.summary()["signalled"], true);
}

#[test]
fn estop_mid_trial_zeroes_torque_on_the_next_tick() {
    let _bus = crate::common::bus_shared();
    let (d, mut bus, _stream) = running(17712, "30");
    bus.publish(
        "HSC_ESTOP",
        &estop_t {
            utime: now_utime(),
            seq: 1,
            source: "e2e".into(),
            reason: "test".into(),
        },
    );
    let estop = |s: &crate::common::Seen| {
        s.events
            .iter()
            .any(|e| e.kind == event_t::KIND_TRANSITION && e.to_state == status_t::STATE_ESTOP)
    };
    assert!(bus.pump_until(Duration::from_secs(5), estop));
    let ev = bus
        .seen
        .events
        .iter()
        .find(|e| e.to_state == status_t::STATE_ESTOP)
        .cloned()
        .unwrap_or_default();
    assert_eq!(ev.from_state, status_t::STATE_RUNNING);
    bus.pump_until(Duration::from_millis(300), |_| false);
    let at: Vec<&wheel_state_t> = bus
        .seen
        .wheel
        .iter()
        .filter(|w| w.tick >= ev.tick)
        .collect();
    assert!(at.len() > 100, "wheel states after the E-stop");
    assert_eq!(at[0].tick, ev.tick, "the E-stop tick itself is published");
    for w in &at {
        assert_eq!(w.torque_applied_nm, 0.0, "tick {}", w.tick);
        assert_eq!(w.state, status_t::STATE_ESTOP);
    }
    let before = bus.seen.wheel.iter().rev().find(|w| w.tick == ev.tick - 1);
    assert!(before.is_some_and(|w| w.torque_applied_nm.abs() > 0.03 && w.state == status_t::STATE_RUNNING));
    // Nothing re-arms an E-stopped rig.
    let arm = bus.command(trial_cmd_t::CMD_ARM);
    assert_rejected(&bus.send_command(&arm), event_t::REASON_ESTOP_ACTIVE);
    d.stop(); // as SIGINT does
    let done = d.wait(Duration::from_secs(10));
    assert!(done.status.success(), "{}", done.stderr);
    assert_eq!(done.summary()["final_state"], "ESTOP");
}

/// CMD_ESTOP on HSC_TRIAL_CMD acts like HSC_ESTOP: from RUNNING to ESTOP, torque exactly 0 from
/// the tick it took effect on (the first wheel state published after the answer's tick - 1),
/// answered COMMAND_ACCEPTED with its seq, even with a seq that is not fresh.
#[test]
fn estop_command_mid_trial_zeroes_torque_on_the_next_tick() {
    let _bus = crate::common::bus_shared();
    let (d, mut bus, _stream) = running(17716, "30");
    let mut stop = bus.command(trial_cmd_t::CMD_ESTOP);
    // Far below the ARM's seq (1001): an E-stop is never refused for a stale seq.
    stop.seq = 1;
    let ans = bus.send_command(&stop);
    assert_accepted(&ans);
    assert_eq!(ans.command, trial_cmd_t::CMD_ESTOP);
    assert_eq!(ans.to_state, status_t::STATE_ESTOP, "{ans:?}");
    let transition = bus
        .seen
        .events
        .iter()
        .find(|e| e.kind == event_t::KIND_TRANSITION && e.to_state == status_t::STATE_ESTOP)
        .cloned()
        .unwrap_or_else(|| panic!("no transition to ESTOP: {:?}", bus.seen.events));
    assert_eq!(transition.from_state, status_t::STATE_RUNNING);
    assert_eq!(
        transition.tick, ans.tick,
        "E-stop and its answer on one tick"
    );
    assert!(transition.text.contains("HSC_TRIAL_CMD"), "{transition:?}");
    assert!(
        bus.seen
            .events
            .iter()
            .any(|e| e.kind == event_t::KIND_TRIAL_END && e.tick == ans.tick),
        "the trial ends with the E-stop"
    );
    bus.pump_until(Duration::from_millis(300), |_| false);
    let before = bus.seen.wheel.iter().rev().find(|w| w.tick == ans.tick - 1);
    assert!(
        before.is_some_and(|w| w.torque_applied_nm.abs() > 0.03
            && w.state == status_t::STATE_RUNNING),
        "torque was flowing on the tick before: {before:?}"
    );
    let after: Vec<&wheel_state_t> = bus
        .seen
        .wheel
        .iter()
        .filter(|w| w.tick >= ans.tick)
        .collect();
    assert!(after.len() > 100, "wheel states after the E-stop");
    assert_eq!(after[0].tick, ans.tick, "the very next tick is published");
    for w in &after {
        assert_eq!(w.torque_applied_nm, 0.0, "tick {}", w.tick);
        assert_eq!(w.state, status_t::STATE_ESTOP, "tick {}", w.tick);
    }
    // Latched like HSC_ESTOP: a second E-stop is accepted, nothing re-arms.
    let again = bus.command(trial_cmd_t::CMD_ESTOP);
    assert_accepted(&bus.send_command(&again));
    let arm = bus.command(trial_cmd_t::CMD_ARM);
    assert_rejected(&bus.send_command(&arm), event_t::REASON_ESTOP_ACTIVE);
    d.stop(); // as SIGINT does
    let done = d.wait(Duration::from_secs(10));
    assert!(done.status.success(), "{}", done.stderr);
    assert_eq!(done.summary()["final_state"], "ESTOP");
}

#[test]
fn stale_intents_fall_back_to_damping_only() {
    let _bus = crate::common::bus_shared();
    let (d, mut bus, mut stream) = running(17713, "30");
    // Only what is published from now on counts (earlier states may predate the intents).
    let t0 = bus.seen.wheel.last().map_or(0, |w| w.tick);
    let fresh = bus.wait_wheel(Duration::from_secs(5), |w| {
        w.tick > t0 && w.state == status_t::STATE_RUNNING
    });
    assert_eq!(fresh.limiter_flags & wheel_state_t::LIMIT_STALE_FALLBACK, 0);
    stream.stop();
    let stopped_at = Instant::now();
    let t1 = bus.seen.wheel.last().map_or(0, |w| w.tick);
    let stale = bus.wait_wheel(Duration::from_secs(5), |w| {
        w.tick > t1 && w.limiter_flags & wheel_state_t::LIMIT_STALE_FALLBACK != 0
    });
    let waited = stopped_at.elapsed();
    assert!(
        waited > Duration::from_millis(150),
        "stale after {waited:?} (limit 0.25 s)"
    );
    assert_eq!(
        stale.state,
        status_t::STATE_RUNNING,
        "stale is a fallback, not a fault"
    );
    // Once the stiffness has been rate-limited away (50 ms), the torque is damping only:
    // |tau| <= B_stale |rate| (+ end-stop terms, absent here).
    bus.pump_until(Duration::from_millis(400), |_| false);
    let late: Vec<&wheel_state_t> = bus
        .seen
        .wheel
        .iter()
        .filter(|w| w.tick > stale.tick + 100)
        .collect();
    assert!(!late.is_empty());
    for w in late {
        assert!(w.limiter_flags & wheel_state_t::LIMIT_STALE_FALLBACK != 0);
        assert!(
            w.torque_applied_nm.abs() <= 0.05 * w.rate_rad_s.abs() + 1e-9,
            "tick {}: torque {} rate {}",
            w.tick,
            w.torque_applied_nm,
            w.rate_rad_s
        );
    }
    drop(d);
}

#[test]
fn invalid_inputs_are_counted_and_never_reach_the_motor() {
    let _bus = crate::common::bus_shared();
    let (d, mut bus, _stream) = running(17714, "30");
    let from_tick = bus.seen.wheel.last().map_or(0, |w| w.tick);
    let seq = now_utime() + 1_000_000;
    let mut h = human(seq, 0.0);
    h.preview_angle_rad[3] = f64::NAN;
    bus.publish("HSC_HUMAN_INTENT", &h);
    let mut a = automation(seq, 0.5);
    a.preview_angle_rad[0] = f64::INFINITY;
    bus.publish("HSC_AUTOMATION_INTENT", &a);
    let mut k = human(seq + 1, 0.0);
    k.k_h_nm_per_rad = -1.0;
    bus.publish("HSC_HUMAN_INTENT", &k);
    // Wrong type on the channel: the fingerprint does not match.
    let wrong = bus.command(trial_cmd_t::CMD_PING);
    bus.publish("HSC_AUTOMATION_INTENT", &wrong);
    let counted = |s: &crate::common::Seen| {
        s.status
            .iter()
            .any(|st| st.human_intent_rejected >= 2 && st.automation_intent_rejected >= 2)
    };
    assert!(
        bus.pump_until(Duration::from_secs(5), counted),
        "status: {:?}",
        bus.seen.status.last()
    );
    bus.pump_until(Duration::from_millis(300), |_| false);
    for w in bus.seen.wheel.iter().filter(|w| w.tick > from_tick) {
        assert!(w.torque_applied_nm.is_finite() && w.torque_applied_nm.abs() <= 5.0);
        assert!(w.theta_a_rad.is_finite() && w.theta_h_rad.is_finite());
        assert_eq!(
            w.state,
            status_t::STATE_RUNNING,
            "a rejected input is never acted on"
        );
    }
    drop(d);
}

#[test]
fn input_journal_records_each_consumed_input_with_its_tick() {
    let _bus = crate::common::bus_shared();
    let u = memq(&format!("e2e-commands-{}", 17715));
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("{e}"));
    let journal = dir.path().join("inputs.jsonl");
    let j = journal.to_string_lossy().to_string();
    let mut bus = Bus::new(&u);
    let d = InProcess::start(&u, &["--duration", "30", "--input-journal", &j]);
    bus.wait_ready();
    let mut stream = IntentStream::start(bus.lcm.clone());
    let arm = bus.command(trial_cmd_t::CMD_ARM);
    let answer = bus.send_command(&arm);
    bus.pump_until(Duration::from_millis(300), |_| false);
    stream.stop();
    d.stop(); // as SIGTERM does
    let done = d.wait(Duration::from_secs(10));
    assert!(done.status.success(), "{}", done.stderr);
    let text = std::fs::read_to_string(&journal).unwrap_or_else(|e| panic!("{e}"));
    let lines: Vec<serde_json::Value> = text
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect();
    let cmd = lines
        .iter()
        .find(|l| l["channel"] == "HSC_TRIAL_CMD" && l["seq"] == arm.seq)
        .unwrap_or_else(|| panic!("ARM not journalled: {text}"));
    assert_eq!(
        cmd["tick"], answer.tick,
        "journal tick = the tick the command took effect"
    );
    let intents: Vec<&serde_json::Value> = lines
        .iter()
        .filter(|l| l["channel"] == "HSC_AUTOMATION_INTENT")
        .collect();
    assert!(intents.len() >= 3, "{text}");
    assert!(
        intents
            .windows(2)
            .all(|w| w[0]["tick"].as_i64() < w[1]["tick"].as_i64()
                && w[0]["seq"].as_i64() < w[1]["seq"].as_i64())
    );
}
