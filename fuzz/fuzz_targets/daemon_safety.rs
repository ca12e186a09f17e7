//! The daemon's input path fed arbitrary decoded messages and events, tick by tick: bus
//! validation (`hsc_daemon::bus::validate`), the intent timeline (`runtime::intent`), the
//! state machine and the safety stage, wired as `runtime::core` wires them.
//!
//! Properties, every tick:
//! - the motor torque is finite and within ±`torque_max_nm`, and exactly 0 when the state does
//!   not enable torque or a fault is present;
//! - every transition the state machine takes satisfies `is_allowed`, and a refused event
//!   leaves the state unchanged;
//! - nothing panics (arithmetic overflow included: fuzz builds keep debug assertions).
#![no_main]

use arbitrary::Arbitrary;
use hsc_control::Impedance;
use hsc_daemon::bus::validate::{self, CommandLimits, SeqTracker};
use hsc_daemon::config::Config;
use hsc_daemon::runtime::intent::{Timeline, value_at};
use hsc_daemon::runtime::io::{CommandKind, IntentSample};
use hsc_daemon::runtime::params::controller_config;
use hsc_daemon::safety::{FaultKind, FaultSet, SafetyInput, SafetyStage};
use hsc_daemon::state::{DaemonState, Event, StateMachine, is_allowed};
use hsc_lcmtypes::hsc::{automation_intent_t, human_intent_t, trial_cmd_t};
use libfuzzer_sys::fuzz_target;

#[derive(Debug, Arbitrary)]
struct Preview {
    utime: i64,
    seq: i64,
    preview_start_utime: i64,
    preview_start_sample: i64,
    ts_s: f64,
    n: i32,
    angles: Vec<f64>,
    source: u8,
}

#[derive(Debug, Arbitrary)]
enum BusMsg {
    Human {
        p: Preview,
        k_h: f64,
        b_h: f64,
    },
    Automation(Preview),
    Command {
        seq: i64,
        command: i8,
        condition: i8,
        epsilon_nm: f64,
        solver: i8,
        b_a: f64,
        k_a: f64,
        trial_id: i32,
        source: u8,
    },
    EStop,
    /// Operator events not carried by trial_cmd_t.
    ResetEStop,
    LoopFault(u8),
}

#[derive(Debug, Arbitrary)]
struct Tick {
    /// Tick interval: a small index into plausible values, or raw bits.
    dt: Result<u8, f64>,
    msg: Option<BusMsg>,
    z_a: (f64, f64),
    wheel_angle_rad: f64,
    wheel_rate_rad_s: f64,
    encoder_age_s: f64,
    recv_delay_us: i64,
}

#[derive(Debug, Arbitrary)]
struct Input {
    epoch_utime: i64,
    ticks: Vec<Tick>,
}

const DTS: [f64; 4] = [0.001, 0.002, 0.0005, 0.1];

fn preview_msgs(p: &Preview) -> (automation_intent_t, human_intent_t) {
    let a = automation_intent_t {
        utime: p.utime,
        seq: p.seq,
        preview_start_utime: p.preview_start_utime,
        preview_start_sample: p.preview_start_sample,
        ts_s: p.ts_s,
        n: p.n,
        preview_angle_rad: p.angles.iter().copied().take(1100).collect(),
        source: format!("s{}", p.source % 4),
    };
    let h = human_intent_t {
        utime: p.utime,
        seq: p.seq,
        preview_start_utime: p.preview_start_utime,
        preview_start_sample: p.preview_start_sample,
        ts_s: p.ts_s,
        n: p.n,
        preview_angle_rad: a.preview_angle_rad.clone(),
        ..Default::default()
    };
    (a, h)
}

struct Rig {
    sm: StateMachine,
    active_faults: FaultSet,
}

impl Rig {
    fn apply(&mut self, event: Event, now_s: f64) {
        let from = self.sm.state();
        match self.sm.handle(event, now_s) {
            Ok(t) => {
                assert_eq!(t.from, from);
                assert!(
                    is_allowed(t.from, t.to),
                    "{} -> {} by {:?}",
                    t.from,
                    t.to,
                    event
                );
                assert_eq!(self.sm.state(), t.to);
            }
            Err(r) => assert_eq!(
                (r.state, self.sm.state()),
                (from, from),
                "refusal moved state"
            ),
        }
    }
}

fuzz_target!(|input: Input| {
    let cfg = Config::default();
    let limits = hsc_daemon::runtime::safety_limits(&cfg);
    let lim = cfg.limits();
    let cmd_limits = CommandLimits {
        torque_max_nm: lim.torque_max_nm,
        z_max: Impedance::new(lim.b_a_max_nms_per_rad, lim.k_a_max_nm_per_rad),
        controller: controller_config(&cfg),
    };
    let mut stage = SafetyStage::new(limits);
    let mut rig = Rig {
        sm: StateMachine::new(0.0),
        active_faults: FaultSet::EMPTY,
    };
    let mut seqs = (
        SeqTracker::default(),
        SeqTracker::default(),
        SeqTracker::default(),
    );
    let mut automation: Option<IntentSample> = None;
    let mut human: Option<IntentSample> = None;
    // A wall-clock epoch as the loop takes it (2023..2026), not an arbitrary i64.
    let epoch_utime = 1_700_000_000_000_000 + input.epoch_utime.rem_euclid(100_000_000_000_000);
    let mut timeline = Timeline {
        epoch_utime,
        trial_start_s: None,
        ts_s: 0.1,
    };
    let mut now_s = 0.0_f64;
    rig.apply(Event::Started, now_s);

    for tick in input.ticks.iter().take(2000) {
        let dt_s = match tick.dt {
            Ok(i) => DTS[usize::from(i) % DTS.len()],
            Err(raw) => raw,
        };
        if (now_s + dt_s).is_finite() {
            now_s += dt_s;
        }
        // The bus side: what the loop sees is only what validation accepted.
        let recv_utime = timeline.epoch_utime.saturating_add((now_s * 1e6) as i64);
        let recv_utime = recv_utime.saturating_sub(tick.recv_delay_us.clamp(0, 1_000_000));
        match &tick.msg {
            Some(BusMsg::Automation(p)) => {
                let (a, _) = preview_msgs(p);
                if let Ok(s) = validate::automation_intent(&a, recv_utime)
                    && seqs.0.check(&a.source, s.seq)
                {
                    automation = Some(s);
                }
            }
            Some(BusMsg::Human { p, k_h, b_h }) => {
                let (_, mut h) = preview_msgs(p);
                h.k_h_nm_per_rad = *k_h;
                h.b_h_nms_per_rad = *b_h;
                if let Ok(s) = validate::human_intent(&h, recv_utime)
                    && seqs.1.check("h", s.seq)
                {
                    human = Some(s);
                }
            }
            Some(BusMsg::Command {
                seq,
                command,
                condition,
                epsilon_nm,
                solver,
                b_a,
                k_a,
                trial_id,
                source,
            }) => {
                let m = trial_cmd_t {
                    seq: *seq,
                    command: *command,
                    condition: *condition,
                    epsilon_nm: *epsilon_nm,
                    solver: *solver,
                    fixed_b_a_nms_per_rad: *b_a,
                    fixed_k_a_nm_per_rad: *k_a,
                    trial_id: *trial_id,
                    ..Default::default()
                };
                // CMD_ESTOP stops whatever its seq (as the bus does); the rest need a fresh seq.
                let fresh = m.command == trial_cmd_t::CMD_ESTOP
                    || seqs.2.check(&format!("c{}", source % 4), m.seq);
                if fresh && let Ok(v) = validate::trial_command(&m, &cmd_limits) {
                    let event = match v.kind {
                        CommandKind::Arm => Some(Event::Arm),
                        CommandKind::Disarm => Some(Event::Disarm),
                        CommandKind::StartTrial => Some(Event::StartTrial),
                        CommandKind::StopTrial => Some(Event::StopTrial),
                        CommandKind::AckFault => Some(Event::AckFault {
                            active_faults: rig.active_faults,
                        }),
                        CommandKind::EStop => Some(Event::EStop),
                        CommandKind::SetCondition | CommandKind::Ping => None,
                    };
                    if let Some(e) = event {
                        rig.apply(e, now_s);
                        timeline.trial_start_s =
                            (rig.sm.state() == DaemonState::Running).then_some(now_s);
                    }
                }
            }
            Some(BusMsg::EStop) => rig.apply(Event::EStop, now_s),
            Some(BusMsg::ResetEStop) => rig.apply(Event::ResetEStop, now_s),
            Some(BusMsg::LoopFault(k)) => {
                let kind = FaultKind::ALL[usize::from(*k) % FaultKind::ALL.len()];
                rig.apply(Event::Fault(kind), now_s);
            }
            None => {}
        }

        // Intent at the tick time, as the loop computes it.
        let at = |m: &Option<IntentSample>| {
            m.as_ref()
                .map(|m| value_at(m, timeline.preview_origin_s(m), now_s))
        };
        let (theta_a_rad, theta_a_rate_rad_s) =
            at(&automation).map_or((0.0, 0.0), |v| (v.angle_rad, v.rate_rad_s));
        let _ = at(&human);
        let intent_age_s = automation.as_ref().map_or(f64::INFINITY, |m| {
            (now_s - timeline.loop_time_s(m.recv_utime)).max(0.0)
        });

        let state = rig.sm.state();
        let input = SafetyInput {
            now_s,
            dt_s,
            torque_enabled: state.torque_enabled(),
            sensors_live: state.sensors_live(),
            z_a: Impedance::new(tick.z_a.0, tick.z_a.1),
            theta_a_rad,
            theta_a_rate_rad_s,
            wheel_angle_rad: tick.wheel_angle_rad,
            wheel_rate_rad_s: tick.wheel_rate_rad_s,
            intent_age_s,
            encoder_age_s: tick.encoder_age_s,
            road_torque_nm: 0.0,
        };
        let out = stage.step(&input);
        let t = out.torque_nm;
        assert!(t.is_finite(), "torque {t} not finite for {input:?}");
        assert!(
            t.abs() <= limits.torque_max_nm,
            "torque {t} beyond ±{}",
            limits.torque_max_nm
        );
        if !state.torque_enabled() || !out.faults.is_empty() {
            assert_eq!(
                t, 0.0,
                "torque {t} with state {} and faults {:?}",
                state, out.faults
            );
        }
        for kind in out.faults.iter() {
            rig.apply(Event::Fault(kind), now_s);
        }
        rig.active_faults = out.faults;
    }
});
