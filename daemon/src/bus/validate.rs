//! Input validation, pure: a decoded message either becomes what the loop consumes or is
//! refused with a reason. Nothing refused here is ever acted on; the bus tasks count it (and
//! trial commands are still answered, by the loop, with the reason).

use std::collections::HashMap;

use hsc_control::{Controller, ControllerConfig, Impedance};
use hsc_lcmtypes::hsc::{
    automation_intent_t, event_t, human_intent_t, road_torque_t, sim_human_t, trial_cmd_t,
};

use super::codes::{condition_from_code, solver_from_code};
use crate::runtime::io::{
    CommandKind, IntentSample, MAX_PREVIEW, RoadSample, SimHumanSample, TrialParams,
};

/// Largest |intent angle| accepted, rad (two turns each way: far beyond any end-stop).
pub const MAX_INTENT_ANGLE_RAD: f64 = 4.0 * std::f64::consts::PI;
/// Largest preview spacing accepted, s, and largest scripted K_H, N·m/rad, and B_H, N·m·s/rad:
/// defined in the config crate, where the tools that send intents read them too.
pub use crate::config::limits::{MAX_B_H_NMS_PER_RAD, MAX_K_H_NM_PER_RAD, MAX_PREVIEW_TS_S};
/// Largest |road_torque_t.torque_nm| accepted, N·m: far beyond any road feel on a steering
/// shaft (a few N·m) and beyond the simulated motor's 66 N·m; larger is a broken sender.
pub const MAX_ROAD_TORQUE_NM: f64 = 100.0;
/// Largest |sim_human_t.target_rate_rad_s| accepted, rad/s.
pub const MAX_SIM_HUMAN_RATE_RAD_S: f64 = 100.0;
/// Largest valid_ticks accepted (a minute at 2 kHz).
pub const MAX_VALID_TICKS: i32 = 120_000;
/// Senders remembered per channel; beyond it the table restarts (seq checks restart too).
pub const MAX_SENDERS: usize = 256;

/// Strictly increasing sequence numbers per sender (`source` string) on one channel.
#[derive(Debug, Default)]
pub struct SeqTracker {
    last: HashMap<String, i64>,
}

impl SeqTracker {
    /// Accepts `seq` from `sender` if it is greater than the last accepted one.
    pub fn check(&mut self, sender: &str, seq: i64) -> bool {
        if let Some(last) = self.last.get_mut(sender) {
            if seq <= *last {
                return false;
            }
            *last = seq;
            return true;
        }
        if self.last.len() >= MAX_SENDERS {
            self.last.clear();
        }
        self.last.insert(sender.to_owned(), seq);
        true
    }
}

struct Preview<'a> {
    utime: i64,
    seq: i64,
    preview_start_utime: i64,
    preview_start_sample: i64,
    ts_s: f64,
    n: i32,
    angles: &'a [f64],
}

fn preview_sample(p: Preview<'_>, recv_utime: i64) -> Result<IntentSample, &'static str> {
    let n = usize::try_from(p.n).map_err(|_| "n must be >= 1")?;
    if n == 0 || n > MAX_PREVIEW {
        return Err("n must be in 1..=1000");
    }
    if p.angles.len() != n {
        return Err("preview length differs from n");
    }
    if !(p.ts_s.is_finite() && p.ts_s > 0.0 && p.ts_s <= MAX_PREVIEW_TS_S) {
        return Err("ts_s must be finite and in (0, 10]");
    }
    if p.preview_start_sample < -1 {
        return Err("preview_start_sample must be >= -1");
    }
    if !p
        .angles
        .iter()
        .all(|a| a.is_finite() && a.abs() <= MAX_INTENT_ANGLE_RAD)
    {
        return Err("preview angles must be finite and within ±4π rad");
    }
    let mut angles_rad = [0.0; MAX_PREVIEW];
    angles_rad[..n].copy_from_slice(p.angles);
    Ok(IntentSample {
        seq: p.seq,
        utime: p.utime,
        recv_utime,
        preview_start_utime: p.preview_start_utime,
        preview_start_sample: p.preview_start_sample,
        ts_s: p.ts_s,
        n,
        angles_rad,
        z_h: None,
    })
}

/// The [`Preview`] of an intent message: human_intent_t and automation_intent_t name these
/// fields alike, but the generated types share no trait to take them through.
macro_rules! preview_of {
    ($m:expr) => {
        Preview {
            utime: $m.utime,
            seq: $m.seq,
            preview_start_utime: $m.preview_start_utime,
            preview_start_sample: $m.preview_start_sample,
            ts_s: $m.ts_s,
            n: $m.n,
            angles: &$m.preview_angle_rad,
        }
    };
}

/// A human intent: preview rules plus a finite, non-negative, bounded Z_H.
pub fn human_intent(m: &human_intent_t, recv_utime: i64) -> Result<IntentSample, &'static str> {
    let (k, b) = (m.k_h_nm_per_rad, m.b_h_nms_per_rad);
    if !(k.is_finite() && (0.0..=MAX_K_H_NM_PER_RAD).contains(&k)) {
        return Err("k_h_nm_per_rad must be finite and in [0, 1000]");
    }
    if !(b.is_finite() && (0.0..=MAX_B_H_NMS_PER_RAD).contains(&b)) {
        return Err("b_h_nms_per_rad must be finite and in [0, 100]");
    }
    let mut s = preview_sample(preview_of!(m), recv_utime)?;
    s.z_h = Some(Impedance::new(b, k));
    Ok(s)
}

/// An automation intent: the preview rules.
pub fn automation_intent(
    m: &automation_intent_t,
    recv_utime: i64,
) -> Result<IntentSample, &'static str> {
    preview_sample(preview_of!(m), recv_utime)
}

/// The tick fields road_torque_t and sim_human_t share.
fn world_range(
    tick: i64,
    valid_ticks: i32,
    wheel_tick: i64,
    trial_id: i32,
) -> Result<u32, &'static str> {
    if tick < -1 {
        return Err("tick must be >= -1");
    }
    if !(1..=MAX_VALID_TICKS).contains(&valid_ticks) {
        return Err("valid_ticks must be in 1..=120000");
    }
    if wheel_tick < -1 {
        return Err("wheel_tick must be >= -1");
    }
    if trial_id < -1 {
        return Err("trial_id must be >= -1");
    }
    u32::try_from(valid_ticks).map_err(|_| "valid_ticks must be >= 1")
}

/// `[road]` gain and bound, applied by [`road_torque`].
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoadLimits {
    /// Factor on the received torque (`[road] gain`, the rig's road-feel scaling).
    pub gain: f64,
    /// Bound on |gain × torque|, N·m (`[road] max_nm`); beyond it the torque is clipped.
    pub max_nm: f64,
}

/// A road torque: finite |torque_nm| ≤ [`MAX_ROAD_TORQUE_NM`] (beyond it the sender is broken
/// and nothing is acted on), the tick fields; then gain × torque clipped to ±max_nm. Returns
/// the sample and whether it was clipped. The seq check is the caller's ([`SeqTracker`]).
pub fn road_torque(
    m: &road_torque_t,
    recv_utime: i64,
    lim: &RoadLimits,
) -> Result<(RoadSample, bool), &'static str> {
    if !(m.torque_nm.is_finite() && m.torque_nm.abs() <= MAX_ROAD_TORQUE_NM) {
        return Err("torque_nm must be finite and within ±100 N·m");
    }
    let valid_ticks = world_range(m.tick, m.valid_ticks, m.wheel_tick, m.trial_id)?;
    let scaled = lim.gain * m.torque_nm;
    let torque_nm = scaled.clamp(-lim.max_nm, lim.max_nm);
    Ok((
        RoadSample {
            seq: m.seq,
            recv_utime,
            tick: m.tick,
            valid_ticks,
            trial_id: m.trial_id,
            torque_nm,
        },
        torque_nm != scaled,
    ))
}

/// A simulated human's hands: finite target within ±4π rad, |rate| ≤ 100 rad/s, Z_H in the
/// intents' ranges, the tick fields.
pub fn sim_human(m: &sim_human_t, recv_utime: i64) -> Result<SimHumanSample, &'static str> {
    let a = m.target_angle_rad;
    if !(a.is_finite() && a.abs() <= MAX_INTENT_ANGLE_RAD) {
        return Err("target_angle_rad must be finite and within ±4π rad");
    }
    let r = m.target_rate_rad_s;
    if !(r.is_finite() && r.abs() <= MAX_SIM_HUMAN_RATE_RAD_S) {
        return Err("target_rate_rad_s must be finite and within ±100 rad/s");
    }
    let (k, b) = (m.k_h_nm_per_rad, m.b_h_nms_per_rad);
    if !(k.is_finite() && (0.0..=MAX_K_H_NM_PER_RAD).contains(&k)) {
        return Err("k_h_nm_per_rad must be finite and in [0, 1000]");
    }
    if !(b.is_finite() && (0.0..=MAX_B_H_NMS_PER_RAD).contains(&b)) {
        return Err("b_h_nms_per_rad must be finite and in [0, 100]");
    }
    let valid_ticks = world_range(m.tick, m.valid_ticks, m.wheel_tick, m.trial_id)?;
    Ok(SimHumanSample {
        seq: m.seq,
        recv_utime,
        tick: m.tick,
        valid_ticks,
        trial_id: m.trial_id,
        target_angle_rad: a,
        target_rate_rad_s: r,
        z_h: Impedance::new(b, k),
    })
}

/// Limits a trial command's condition fields are checked against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CommandLimits {
    /// Largest epsilon_nm a command may ask for, N·m (`limits.torque_max_nm`).
    pub torque_max_nm: f64,
    /// Largest fixed Z_A a command may ask for, per component (`controller.z_max`).
    pub z_max: Impedance,
    /// The daemon's controller config; a command's eps and solver replace those fields.
    pub controller: ControllerConfig,
}

/// A validated trial command.
#[derive(Debug)]
pub struct ValidCommand {
    /// The command code, decoded.
    pub kind: CommandKind,
    /// START_TRIAL / SET_CONDITION: the condition fields (None for every other command).
    pub params: Option<TrialParams>,
    /// ... and a controller built with the command's eps and solver, off the RT thread
    /// (building allocates; the loop swaps the Box in, which does not).
    pub controller: Option<Box<Controller>>,
}

/// A refused command: event_t.REASON_* and why.
pub type Refusal = (i16, &'static str);

/// Code, then (for START_TRIAL / SET_CONDITION) every condition field. The seq check is the
/// caller's ([`SeqTracker`]), as it needs the sender table.
pub fn trial_command(m: &trial_cmd_t, lim: &CommandLimits) -> Result<ValidCommand, Refusal> {
    let kind = CommandKind::from_wire(m.command)
        .ok_or((event_t::REASON_UNKNOWN_COMMAND, "unknown command code"))?;
    if !matches!(kind, CommandKind::StartTrial | CommandKind::SetCondition) {
        return Ok(ValidCommand {
            kind,
            params: None,
            controller: None,
        });
    }
    let bad = |why| (event_t::REASON_BAD_VALUE, why);
    let condition = condition_from_code(m.condition).ok_or(bad("unknown condition"))?;
    let solver = solver_from_code(m.solver).ok_or(bad("unknown solver"))?;
    let eps = m.epsilon_nm;
    if !(eps.is_finite() && eps >= 0.0 && eps <= lim.torque_max_nm) {
        return Err(bad(
            "epsilon_nm must be finite and in [0, limits.torque_max_nm]",
        ));
    }
    let (b, k) = (m.fixed_b_a_nms_per_rad, m.fixed_k_a_nm_per_rad);
    let within = |v: f64, max: f64| v.is_finite() && v >= 0.0 && v <= max;
    if !(within(b, lim.z_max.b_nms_per_rad) && within(k, lim.z_max.k_nm_per_rad)) {
        return Err(bad("fixed Z_A must be finite and in [0, controller.z_max]"));
    }
    if kind == CommandKind::StartTrial && m.trial_id < 0 {
        return Err(bad("trial_id must be >= 0"));
    }
    let cfg = ControllerConfig {
        eps_nm: eps,
        solver,
        ..lim.controller
    };
    let controller = Controller::new(cfg).map_err(|_| bad("controller rejects these values"))?;
    Ok(ValidCommand {
        kind,
        params: Some(TrialParams {
            condition,
            eps_nm: eps,
            solver,
            fixed_z_a: Impedance::new(b, k),
            trial_id: m.trial_id,
        }),
        controller: Some(Box::new(controller)),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn human(angles: Vec<f64>) -> human_intent_t {
        human_intent_t {
            seq: 1,
            ts_s: 0.1,
            n: angles.len() as i32,
            preview_angle_rad: angles,
            k_h_nm_per_rad: 1.0,
            b_h_nms_per_rad: 0.01,
            ..Default::default()
        }
    }

    #[test]
    fn intents_reject_non_finite_out_of_range_and_inconsistent_fields() {
        assert!(human_intent(&human(vec![0.0; 21]), 5).is_ok());
        assert!(human_intent(&human(vec![f64::NAN]), 5).is_err());
        assert!(human_intent(&human(vec![f64::INFINITY]), 5).is_err());
        assert!(human_intent(&human(vec![100.0]), 5).is_err());
        assert!(human_intent(&human(vec![]), 5).is_err());
        let mut m = human(vec![0.0; 3]);
        m.n = 4;
        assert!(human_intent(&m, 5).is_err());
        let mut m = human(vec![0.0]);
        m.k_h_nm_per_rad = f64::NAN;
        assert!(human_intent(&m, 5).is_err());
        let mut m = human(vec![0.0]);
        m.b_h_nms_per_rad = -1.0;
        assert!(human_intent(&m, 5).is_err());
        let mut m = human(vec![0.0]);
        m.ts_s = 0.0;
        assert!(human_intent(&m, 5).is_err());
        let ok = human_intent(&human(vec![0.1, 0.2]), 77).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            (ok.n, ok.recv_utime, ok.preview()),
            (2, 77, &[0.1, 0.2][..])
        );
        assert_eq!(ok.z_h, Some(Impedance::new(0.01, 1.0)));
    }

    #[test]
    fn sequence_numbers_increase_per_sender() {
        let mut t = SeqTracker::default();
        assert!(t.check("a", 5));
        assert!(!t.check("a", 5));
        assert!(!t.check("a", 4));
        assert!(t.check("b", 1));
        assert!(t.check("a", 6));
    }

    fn road(torque_nm: f64) -> road_torque_t {
        road_torque_t {
            seq: 1,
            tick: -1,
            valid_ticks: 1,
            wheel_tick: -1,
            trial_id: -1,
            torque_nm,
            ..Default::default()
        }
    }

    #[test]
    fn road_torques_reject_absurd_values_and_clip_within_the_bound() {
        let lim = RoadLimits {
            gain: 2.0,
            max_nm: 5.0,
        };
        let (s, clipped) = road_torque(&road(1.5), 9, &lim).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            (s.torque_nm, clipped, s.recv_utime, s.tick),
            (3.0, false, 9, -1)
        );
        let (s, clipped) = road_torque(&road(-4.0), 9, &lim).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((s.torque_nm, clipped), (-5.0, true));
        let (s, clipped) = road_torque(&road(100.0), 9, &lim).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!((s.torque_nm, clipped), (5.0, true));
        for bad in [f64::NAN, f64::INFINITY, -f64::INFINITY, 100.5, -1e9] {
            assert!(road_torque(&road(bad), 9, &lim).is_err(), "{bad}");
        }
        let with = |f: fn(&mut road_torque_t)| {
            let mut m = road(1.0);
            f(&mut m);
            road_torque(&m, 0, &lim)
        };
        assert!(with(|m| m.valid_ticks = 0).is_err());
        assert!(with(|m| m.valid_ticks = -3).is_err());
        assert!(with(|m| m.valid_ticks = MAX_VALID_TICKS + 1).is_err());
        assert!(with(|m| m.tick = -2).is_err());
        assert!(with(|m| m.trial_id = -2).is_err());
        assert!(with(|m| m.wheel_tick = -5).is_err());
        assert!(
            with(|m| {
                m.tick = 500;
                m.valid_ticks = 10;
                m.trial_id = 3;
            })
            .is_ok_and(|(s, _)| (s.tick, s.valid_ticks, s.trial_id) == (500, 10, 3))
        );
    }

    #[test]
    fn sim_human_messages_check_target_rate_and_z_h() {
        let ok = sim_human_t {
            seq: 1,
            tick: -1,
            valid_ticks: 1,
            wheel_tick: -1,
            trial_id: -1,
            target_angle_rad: 0.3,
            target_rate_rad_s: -0.5,
            k_h_nm_per_rad: 1.0,
            b_h_nms_per_rad: 0.01,
            ..Default::default()
        };
        let s = sim_human(&ok, 4).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(s.z_h, Impedance::new(0.01, 1.0));
        assert_eq!((s.target_angle_rad, s.target_rate_rad_s), (0.3, -0.5));
        let bad = |f: fn(&mut sim_human_t)| {
            let mut m = ok.clone();
            f(&mut m);
            sim_human(&m, 4).is_err()
        };
        assert!(bad(|m| m.target_angle_rad = f64::NAN));
        assert!(bad(|m| m.target_angle_rad = 20.0));
        assert!(bad(|m| m.target_rate_rad_s = f64::INFINITY));
        assert!(bad(|m| m.target_rate_rad_s = 101.0));
        assert!(bad(|m| m.k_h_nm_per_rad = -1.0));
        assert!(bad(|m| m.b_h_nms_per_rad = f64::NAN));
        assert!(bad(|m| m.valid_ticks = 0));
    }

    fn limits() -> CommandLimits {
        CommandLimits {
            torque_max_nm: 5.0,
            z_max: Impedance::new(1.0, 10.0),
            controller: ControllerConfig {
                z_max: Some(Impedance::new(1.0, 10.0)),
                ..ControllerConfig::default()
            },
        }
    }

    fn start(eps: f64) -> trial_cmd_t {
        trial_cmd_t {
            seq: 1,
            command: trial_cmd_t::CMD_START_TRIAL,
            condition: trial_cmd_t::CONDITION_ADAPTIVE,
            epsilon_nm: eps,
            solver: trial_cmd_t::SOLVER_CLAMP,
            fixed_b_a_nms_per_rad: 0.01,
            fixed_k_a_nm_per_rad: 1.0,
            trial_id: 3,
            ..Default::default()
        }
    }

    #[test]
    fn commands_check_code_and_condition_fields() {
        let v = trial_command(&start(0.1), &limits()).unwrap_or_else(|e| panic!("{e:?}"));
        assert_eq!(v.kind, CommandKind::StartTrial);
        assert!(v.controller.is_some());
        assert_eq!(v.params.map(|p| p.trial_id), Some(3));
        let reason = |m: &trial_cmd_t| trial_command(m, &limits()).err().map(|e| e.0);
        assert_eq!(reason(&start(f64::NAN)), Some(event_t::REASON_BAD_VALUE));
        assert_eq!(reason(&start(-0.1)), Some(event_t::REASON_BAD_VALUE));
        let mut m = start(0.1);
        m.fixed_k_a_nm_per_rad = 11.0;
        assert_eq!(reason(&m), Some(event_t::REASON_BAD_VALUE));
        let mut m = start(0.1);
        m.condition = 9;
        assert_eq!(reason(&m), Some(event_t::REASON_BAD_VALUE));
        let mut m = start(0.1);
        m.command = 42;
        assert_eq!(reason(&m), Some(event_t::REASON_UNKNOWN_COMMAND));
        // Other commands ignore the condition fields.
        let mut m = start(f64::NAN);
        m.command = trial_cmd_t::CMD_ARM;
        assert!(trial_command(&m, &limits()).is_ok());
        // An E-stop is never refused for its other fields.
        m.command = trial_cmd_t::CMD_ESTOP;
        m.trial_id = -5;
        let v = trial_command(&m, &limits()).unwrap_or_else(|e| panic!("{e:?}"));
        assert_eq!(v.kind, CommandKind::EStop);
    }
}
