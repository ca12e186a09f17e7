//! The world's side of the bus contract (lcmtypes/README.md, "Driving simulator integration"),
//! sans-IO: wheel states and events in, the messages to publish out. The binary wraps it with
//! a socket; tests drive it directly.
//!
//! Real time: every wheel state steps the world once; every `block_ticks` ticks the road
//! torque and the hands go out (`tick = -1`: apply on arrival); at every controller sample of
//! a trial (and every Ts outside one) both intents; the vehicle state every `vehicle_every`
//! ticks.
//!
//! Lockstep (`hscd --clock manual --lockstep`): nothing happens outside a trial. On
//! `KIND_TRIAL_START` (t0, id) the world resets and sends block [t0, t0 + B) of road torque
//! and hands (`valid_ticks = B`, `trial_id = id`) and the intents of sample 0; each wheel state
//! of the trial steps the world once, in tick order, and the wheel state of tick t0 + mB − 1
//! releases block m; that of tick t0 + k·(Ts/dt) − 1 releases the intents of sample k. So every
//! value hscd applies is a function of the wheel states alone: bit-exact. Nothing is sent for
//! ticks past the scenario's duration: hscd then waits at tick t0 + duration, where the trial
//! driver's STOP_TRIAL ends the trial on the same tick in every rehearsal.
//!
//! Stamps: every message's `utime` is the `utime` of the wheel state (or event) it was
//! computed from, and its `seq` too (strictly increasing per channel, since each channel gets
//! at most one message per tick), so a rehearsal's messages do not depend on the wall clock.

use hsc_drive::World;
use hsc_drive::metrics::DriveSummary;
use hsc_lcmtypes::hsc::{
    automation_intent_t, event_t, human_intent_t, road_torque_t, sim_human_t, vehicle_state_t,
    wheel_state_t,
};

/// `hsc-drive run`'s defaults (hsc-trial starts hsc-drive with them: an offline re-run of a
/// trial's world, `hsc-replay counterfactual`, uses the same).
pub const DEFAULT_TICK_HZ: f64 = 1000.0;
/// Default ticks per road-torque/hands block ([`LinkConfig::block_ticks`]).
pub const DEFAULT_BLOCK_TICKS: u64 = 10;
/// Default ticks between vehicle states ([`LinkConfig::vehicle_every`]).
pub const DEFAULT_VEHICLE_EVERY: u64 = 10;

/// The `source` of every message the world sends for `scenario` (`hsc-drive <name>`).
pub fn source_of(scenario: &hsc_drive::Scenario) -> String {
    format!("hsc-drive {}", scenario.name)
}

/// How the world keeps time with hscd.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Mode {
    /// hscd runs on its own clock: every wheel state steps the world, blocks apply on arrival.
    RealTime,
    /// `hscd --clock manual --lockstep`: blocks and intents released by the wheel states of a
    /// trial (see the module docs), bit-exact.
    Lockstep,
}

/// The link's settings.
#[derive(Debug, Clone)]
pub struct LinkConfig {
    /// How the world keeps time with hscd.
    pub mode: Mode,
    /// hscd's tick period, s.
    pub dt_s: f64,
    /// The controller period Ts, s (a whole number of ticks).
    pub ts_s: f64,
    /// The controller horizon Np (the intents carry Np + 1 samples).
    pub np: usize,
    /// Ticks per road-torque/hands block (divides Ts/dt).
    pub block_ticks: u64,
    /// Ticks between vehicle states.
    pub vehicle_every: u64,
    /// `source` of every message.
    pub source: String,
}

/// Why a configuration is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum LinkError {
    /// Ts / dt is not a whole number (≥ 1).
    #[error("Ts = {ts_s} s is not a whole number of ticks of {dt_s} s")]
    TsNotWholeTicks {
        /// The controller period, s.
        ts_s: f64,
        /// The tick period, s.
        dt_s: f64,
    },
    /// `block_ticks` does not divide the ticks of one controller sample.
    #[error("block of {block} ticks does not divide the {per_sample} ticks of one Ts")]
    Block {
        /// `block_ticks`.
        block: u64,
        /// Ticks per controller sample (Ts / dt).
        per_sample: u64,
    },
    /// A count that must be positive is 0.
    #[error("{what} must be at least 1")]
    Zero {
        /// The setting's name (`block_ticks`, `vehicle_every`, `np`).
        what: &'static str,
    },
}

impl LinkConfig {
    /// Ticks per controller sample.
    pub fn ticks_per_sample(&self) -> Result<u64, LinkError> {
        let r = self.ts_s / self.dt_s;
        let n = r.round();
        if !(n >= 1.0 && (r - n).abs() < 1e-9 * n) {
            return Err(LinkError::TsNotWholeTicks {
                ts_s: self.ts_s,
                dt_s: self.dt_s,
            });
        }
        Ok(n as u64)
    }

    fn validate(&self) -> Result<u64, LinkError> {
        let per_sample = self.ticks_per_sample()?;
        if self.block_ticks == 0 {
            return Err(LinkError::Zero {
                what: "block_ticks",
            });
        }
        if self.vehicle_every == 0 {
            return Err(LinkError::Zero {
                what: "vehicle_every",
            });
        }
        if self.np == 0 {
            return Err(LinkError::Zero { what: "np" });
        }
        if per_sample % self.block_ticks != 0 {
            return Err(LinkError::Block {
                block: self.block_ticks,
                per_sample,
            });
        }
        Ok(per_sample)
    }
}

/// A message to publish.
#[derive(Debug, Clone, PartialEq)]
pub enum Out {
    /// HSC_ROAD_TORQUE: a block of road-feel torque.
    Road(road_torque_t),
    /// HSC_SIM_HUMAN: the simulated participant's hands for a block.
    Hands(sim_human_t),
    /// HSC_HUMAN_INTENT: the participant's intent over the horizon.
    Human(human_intent_t),
    /// HSC_AUTOMATION_INTENT: the planner's intent over the horizon.
    Automation(automation_intent_t),
    /// HSC_VEHICLE_STATE: the vehicle's pose and speed.
    Vehicle(vehicle_state_t),
}

/// A trial that ended, with its driving metrics.
#[derive(Debug, Clone, PartialEq, serde::Serialize)]
pub struct TrialDone {
    /// hscd's trial id (from KIND_TRIAL_START).
    pub trial_id: i32,
    /// The trial's first tick t0.
    pub first_tick: i64,
    /// Ticks stepped, t0 through the last wheel state's tick inclusive.
    pub ticks: u64,
    /// Why hscd ended it (the event's text).
    pub reason: String,
    /// The world's driving metrics over the trial.
    pub metrics: DriveSummary,
}

#[derive(Debug, Clone, Copy)]
struct Running {
    id: i32,
    t0: i64,
    /// The last wheel tick stepped.
    last_tick: i64,
}

/// The world on the bus.
#[derive(Debug)]
pub struct Link {
    cfg: LinkConfig,
    per_sample: u64,
    /// Ticks in the scenario's duration (lockstep sends nothing beyond).
    duration_ticks: u64,
    world: World,
    trial: Option<Running>,
    /// Real time: the last wheel tick stepped (outside trials too).
    last_tick: Option<i64>,
    /// The running trial ended on this tick (hscd's KIND_TRIAL_END) with this reason; it is
    /// finished once the wheel states before it have been stepped.
    ending: Option<(i64, String)>,
    /// Wheel states that skipped ticks (real time: stepped over; lockstep: a broken run).
    gaps: u64,
    preview: Vec<f64>,
}

impl Link {
    /// A link for `world` (freshly built from its scenario); refuses an inconsistent `cfg`.
    pub fn new(cfg: LinkConfig, world: World) -> Result<Self, LinkError> {
        let per_sample = cfg.validate()?;
        let preview = vec![0.0; cfg.np + 1];
        let duration_ticks = (world.scenario().duration_s / cfg.dt_s).round() as u64;
        Ok(Self {
            cfg,
            per_sample,
            duration_ticks,
            world,
            trial: None,
            last_tick: None,
            ending: None,
            gaps: 0,
            preview,
        })
    }

    /// The driving world as stepped so far.
    pub fn world(&self) -> &World {
        &self.world
    }

    /// Ticks of the scenario's duration.
    pub fn duration_ticks(&self) -> u64 {
        self.duration_ticks
    }

    /// Wheel states that arrived with ticks missing before them.
    pub fn gaps(&self) -> u64 {
        self.gaps
    }

    /// The running trial's id.
    pub fn trial_id(&self) -> Option<i32> {
        self.trial.map(|t| t.id)
    }

    /// An HSC_EVENT: trial start resets the world (and in lockstep sends the first block);
    /// trial end returns the trial's metrics.
    pub fn on_event(&mut self, ev: &event_t, out: &mut Vec<Out>) -> Option<TrialDone> {
        match ev.kind {
            event_t::KIND_TRIAL_START => {
                self.world.reset();
                let t0 = ev.tick;
                self.trial = Some(Running {
                    id: ev.trial_id,
                    t0,
                    last_tick: t0 - 1,
                });
                // Both modes start the trial with a fresh block and sample 0's intents, so the
                // first ticks never see the previous trial's road.
                self.block(t0, ev.utime, t0 - 1, out);
                self.intents(Some(0), ev.utime, ev.utime, out);
                self.vehicle(ev.utime, t0 - 1, out);
                None
            }
            event_t::KIND_TRIAL_END => {
                let t = self.trial?;
                if t.id != ev.trial_id {
                    return None;
                }
                // hscd publishes events and wheel states on separate queues: the trial's last
                // wheel states may still be on their way. Finish once they are stepped.
                let cap = t.t0 + i64::try_from(self.duration_ticks).unwrap_or(i64::MAX);
                self.ending = Some((ev.tick.min(cap), ev.text.clone()));
                self.try_finish()
            }
            _ => None,
        }
    }

    /// An HSC_WHEEL_STATE; returns the trial that it completed, if any.
    pub fn on_wheel(&mut self, ws: &wheel_state_t, out: &mut Vec<Out>) -> Option<TrialDone> {
        match self.cfg.mode {
            Mode::Lockstep => self.on_wheel_lockstep(ws, out),
            Mode::RealTime => self.on_wheel_real_time(ws, out),
        }
        self.try_finish()
    }

    /// The ended trial, once every wheel state before its end was stepped.
    fn try_finish(&mut self) -> Option<TrialDone> {
        let (end, _) = self.ending.as_ref()?;
        let t = self.trial?;
        if t.last_tick + 1 < *end {
            return None;
        }
        Some(self.finish_now())
    }

    /// Finishes an ended trial with what was stepped (the caller gave up waiting for its last
    /// wheel states: lost on the way).
    pub fn finish_pending(&mut self) -> Option<TrialDone> {
        self.ending.as_ref()?;
        self.trial?;
        Some(self.finish_now())
    }

    /// Whether a trial has ended and waits for its last wheel states.
    pub fn is_ending(&self) -> bool {
        self.ending.is_some()
    }

    fn finish_now(&mut self) -> TrialDone {
        let (_, reason) = self.ending.take().unwrap_or_default();
        let t = self.trial.take().unwrap_or(Running {
            id: -1,
            t0: 0,
            last_tick: -1,
        });
        TrialDone {
            trial_id: t.id,
            first_tick: t.t0,
            ticks: u64::try_from(t.last_tick - t.t0 + 1).unwrap_or(0),
            reason,
            metrics: self.world.metrics(),
        }
    }

    fn on_wheel_lockstep(&mut self, ws: &wheel_state_t, out: &mut Vec<Out>) {
        let Some(mut t) = self.trial else { return };
        if ws.tick <= t.last_tick {
            return; // before the trial, or a repeat
        }
        let mut end = t.t0 + i64::try_from(self.duration_ticks).unwrap_or(i64::MAX);
        if let Some((ended, _)) = &self.ending {
            end = end.min(*ended);
        }
        if ws.tick >= end {
            return; // past the scenario: hscd waits at `end` for the trial driver's stop
        }
        if ws.tick != t.last_tick + 1 {
            // hscd waits for every block, so a gap means wheel states were lost (decimation,
            // a full socket): the run is no longer exact. Step over the gap with this angle.
            self.gaps += 1;
        }
        while t.last_tick < ws.tick {
            self.world.step(ws.angle_rad, ws.rate_rad_s);
            t.last_tick += 1;
        }
        self.trial = Some(t);
        let next = ws.tick + 1;
        let since = u64::try_from(next - t.t0).unwrap_or(0);
        if since >= self.duration_ticks {
            self.vehicle(ws.utime, ws.tick, out);
            return;
        }
        if since % self.cfg.block_ticks == 0 {
            self.block(next, ws.utime, ws.tick, out);
        }
        if since % self.per_sample == 0 {
            let k = (since / self.per_sample) as i64;
            self.intents(Some(k), ws.utime, ws.utime, out);
        }
        if since % self.cfg.vehicle_every == 0 {
            self.vehicle(ws.utime, ws.tick, out);
        }
    }

    fn on_wheel_real_time(&mut self, ws: &wheel_state_t, out: &mut Vec<Out>) {
        if self.trial.is_some_and(|t| ws.tick < t.t0) {
            return; // from before the trial started (the world was reset since)
        }
        if let (Some((end, _)), Some(t)) = (&self.ending, &mut self.trial)
            && ws.tick >= *end
        {
            // Past the trial's end: it is complete (the metrics cover the trial alone).
            t.last_tick = t.last_tick.max(*end - 1);
            return;
        }
        let steps = match self.last_tick {
            Some(last) if ws.tick <= last => return,
            Some(last) => {
                if ws.tick != last + 1 {
                    self.gaps += 1;
                }
                ws.tick - last
            }
            None => 1,
        };
        for _ in 0..steps.min(1000) {
            self.world.step(ws.angle_rad, ws.rate_rad_s);
        }
        self.last_tick = Some(ws.tick);
        if let Some(t) = &mut self.trial {
            t.last_tick = ws.tick;
        }
        let next = ws.tick + 1;
        // Inside a trial count from its start (the samples hscd computes at); outside, from 0.
        let origin = self.trial.map_or(0, |t| t.t0);
        let since = u64::try_from(next - origin).unwrap_or(0);
        if since % self.cfg.block_ticks == 0 {
            self.block(-1, ws.utime, ws.tick, out);
        }
        if since % self.per_sample == 0 {
            let sample = self.trial.map(|_| (since / self.per_sample) as i64);
            let dt_us = (self.cfg.dt_s * 1e6).round() as i64;
            self.intents(sample, ws.utime, ws.utime + dt_us, out);
        }
        if since % self.cfg.vehicle_every == 0 {
            self.vehicle(ws.utime, ws.tick, out);
        }
    }

    /// Road torque and hands for ticks [tick, tick + B) (`tick = -1`: on arrival).
    fn block(&self, tick: i64, utime: i64, wheel_tick: i64, out: &mut Vec<Out>) {
        let trial_id = self.trial.map_or(-1, |t| t.id);
        let valid_ticks = if tick < 0 {
            1
        } else {
            i32::try_from(self.cfg.block_ticks).unwrap_or(i32::MAX)
        };
        out.push(Out::Road(road_torque_t {
            utime,
            seq: utime,
            tick,
            valid_ticks,
            wheel_tick,
            trial_id,
            torque_nm: self.world.road_torque_nm(),
            source: self.cfg.source.clone(),
        }));
        let h = self.world.hands();
        out.push(Out::Hands(sim_human_t {
            utime,
            seq: utime,
            tick,
            valid_ticks,
            wheel_tick,
            trial_id,
            target_angle_rad: h.angle_rad,
            target_rate_rad_s: h.rate_rad_s,
            k_h_nm_per_rad: h.k_h_nm_per_rad,
            b_h_nms_per_rad: h.b_h_nms_per_rad,
            source: self.cfg.source.clone(),
        }));
    }

    /// Both intents from the world now: `sample` = the controller sample of preview sample 0
    /// (`None`: align by `start_utime`).
    fn intents(&mut self, sample: Option<i64>, utime: i64, start_utime: i64, out: &mut Vec<Out>) {
        let h = self.world.hands();
        let n = i32::try_from(self.preview.len()).unwrap_or(i32::MAX);
        self.world.human_preview(self.cfg.ts_s, &mut self.preview);
        out.push(Out::Human(human_intent_t {
            utime,
            seq: utime,
            preview_start_utime: start_utime,
            preview_start_sample: sample.unwrap_or(-1),
            ts_s: self.cfg.ts_s,
            n,
            preview_angle_rad: self.preview.clone(),
            k_h_nm_per_rad: h.k_h_nm_per_rad,
            b_h_nms_per_rad: h.b_h_nms_per_rad,
            source: self.cfg.source.clone(),
        }));
        self.world
            .automation_preview(self.cfg.ts_s, &mut self.preview);
        out.push(Out::Automation(automation_intent_t {
            utime,
            seq: utime,
            preview_start_utime: start_utime,
            preview_start_sample: sample.unwrap_or(-1),
            ts_s: self.cfg.ts_s,
            n,
            preview_angle_rad: self.preview.clone(),
            source: self.cfg.source.clone(),
        }));
    }

    fn vehicle(&self, utime: i64, wheel_tick: i64, out: &mut Vec<Out>) {
        let r = self.world.report();
        out.push(Out::Vehicle(vehicle_state_t {
            utime,
            seq: utime,
            wheel_tick,
            x_m: r.x_m,
            y_m: r.y_m,
            heading_rad: r.heading_rad,
            speed_m_s: r.speed_m_s,
            yaw_rate_rad_s: r.yaw_rate_rad_s,
            lateral_velocity_m_s: r.lateral_velocity_m_s,
            road_wheel_angle_rad: r.road_wheel_angle_rad,
            s_m: r.s_m,
            lane: r.lane,
            lane_offset_m: r.lane_offset_m,
            human_path_offset_m: r.human_path_offset_m,
            automation_path_offset_m: r.automation_path_offset_m,
            road_torque_nm: r.road_torque_nm,
            // The schema's "no obstacle": a large finite number (JSON and CSV readers choke on
            // infinities).
            obstacle_clearance_m: if r.obstacle_clearance_m.is_finite() {
                r.obstacle_clearance_m
            } else {
                1e9
            },
            flags: r.flags,
            trial_id: self.trial.map_or(-1, |t| t.id),
            source: self.cfg.source.clone(),
        }));
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hsc_drive::Scenario;

    fn world() -> World {
        let sc = Scenario::from_toml(
            include_str!("../../../drive/examples/scenarios/curvy-coop.toml"),
            "curvy-coop.toml",
            |_| Err(std::io::Error::other("no files")),
        )
        .expect("scenario");
        let p = sc.participant.clone();
        World::new(sc, p, 3, 1e-3)
    }

    fn link(mode: Mode) -> Link {
        let cfg = LinkConfig {
            mode,
            dt_s: 1e-3,
            ts_s: 0.1,
            np: 20,
            block_ticks: 10,
            vehicle_every: 10,
            source: "test".into(),
        };
        Link::new(cfg, world()).expect("link")
    }

    fn start(t0: i64, id: i32) -> event_t {
        event_t {
            utime: 1_000_000 + t0 * 1000,
            tick: t0,
            kind: event_t::KIND_TRIAL_START,
            trial_id: id,
            ..Default::default()
        }
    }

    fn wheel(tick: i64, angle: f64) -> wheel_state_t {
        wheel_state_t {
            utime: 1_000_000 + tick * 1000,
            tick,
            angle_rad: angle,
            ..Default::default()
        }
    }

    #[test]
    fn lockstep_blocks_and_intents_follow_the_wheel_ticks() {
        let mut l = link(Mode::Lockstep);
        let mut out = Vec::new();
        l.on_wheel(&wheel(4, 0.0), &mut out);
        assert!(out.is_empty(), "nothing outside a trial");
        l.on_event(&start(500, 7), &mut out);
        let kinds: Vec<_> = out.iter().map(std::mem::discriminant).collect();
        assert_eq!(kinds.len(), 5, "{out:?}");
        match &out[0] {
            Out::Road(r) => {
                assert_eq!((r.tick, r.valid_ticks, r.trial_id), (500, 10, 7));
            }
            o => panic!("{o:?}"),
        }
        match &out[2] {
            Out::Human(h) => {
                assert_eq!((h.preview_start_sample, h.n), (0, 21));
                assert_eq!(h.preview_angle_rad.len(), 21);
            }
            o => panic!("{o:?}"),
        }
        out.clear();
        l.on_wheel(&wheel(499, 0.0), &mut out);
        assert!(
            out.is_empty(),
            "a wheel state from before the trial is ignored"
        );
        for t in 500..509 {
            l.on_wheel(&wheel(t, 0.01), &mut out);
        }
        assert!(out.is_empty(), "{out:?}");
        l.on_wheel(&wheel(509, 0.01), &mut out);
        assert!(
            matches!(&out[0], Out::Road(r) if r.tick == 510 && r.wheel_tick == 509),
            "{out:?}"
        );
        out.clear();
        for t in 510..600 {
            l.on_wheel(&wheel(t, 0.01), &mut out);
        }
        let samples: Vec<i64> = out
            .iter()
            .filter_map(|o| match o {
                Out::Human(h) => Some(h.preview_start_sample),
                _ => None,
            })
            .collect();
        assert_eq!(samples, [1]);
        assert_eq!(l.gaps(), 0);
    }

    #[test]
    fn lockstep_sends_nothing_past_the_scenario_and_reports_the_trial() {
        let mut l = link(Mode::Lockstep);
        let mut out = Vec::new();
        l.on_event(&start(0, 1), &mut out);
        let n = l.duration_ticks() as i64;
        out.clear();
        for t in 0..n + 50 {
            l.on_wheel(&wheel(t, 0.0), &mut out);
        }
        let last_road = out
            .iter()
            .filter_map(|o| match o {
                Out::Road(r) => Some(r.tick),
                _ => None,
            })
            .max();
        assert_eq!(
            last_road,
            Some(n - 10),
            "the last block ends at the duration"
        );
        let end = event_t {
            kind: event_t::KIND_TRIAL_END,
            trial_id: 1,
            text: "stopped".into(),
            ..Default::default()
        };
        let done = l
            .on_event(&end, &mut out)
            .expect("the last wheel state was stepped: done");
        assert_eq!(done.ticks, n as u64);
        assert!(
            (done.metrics.duration_s - 60.0).abs() < 1e-6,
            "{:?}",
            done.metrics
        );
    }

    #[test]
    fn a_trial_end_before_its_last_wheel_states_waits_for_them() {
        let mut l = link(Mode::Lockstep);
        let mut out = Vec::new();
        l.on_event(&start(0, 4), &mut out);
        for t in 0..995 {
            assert!(l.on_wheel(&wheel(t, 0.0), &mut out).is_none());
        }
        let end = event_t {
            kind: event_t::KIND_TRIAL_END,
            trial_id: 4,
            tick: 1000,
            ..Default::default()
        };
        assert!(
            l.on_event(&end, &mut out).is_none(),
            "ticks 995..999 are still to come"
        );
        assert!(l.is_ending());
        for t in 995..999 {
            assert!(l.on_wheel(&wheel(t, 0.0), &mut out).is_none());
        }
        let done = l
            .on_wheel(&wheel(999, 0.0), &mut out)
            .expect("done at the last tick");
        assert_eq!(done.ticks, 1000);
        assert!(!l.is_ending());
    }

    #[test]
    fn the_same_wheel_states_give_the_same_messages() {
        let run = || {
            let mut l = link(Mode::Lockstep);
            let mut out = Vec::new();
            l.on_event(&start(100, 2), &mut out);
            for t in 100..2100 {
                l.on_wheel(&wheel(t, 0.002 * ((t as f64) * 0.01).sin()), &mut out);
            }
            out
        };
        assert_eq!(run(), run());
    }

    #[test]
    fn real_time_sends_on_arrival_blocks_and_increasing_seqs() {
        let mut l = link(Mode::RealTime);
        let mut out = Vec::new();
        for t in 0..300 {
            l.on_wheel(&wheel(t, 0.0), &mut out);
        }
        let roads: Vec<&road_torque_t> = out
            .iter()
            .filter_map(|o| match o {
                Out::Road(r) => Some(r),
                _ => None,
            })
            .collect();
        assert_eq!(roads.len(), 30);
        assert!(roads.iter().all(|r| r.tick == -1 && r.trial_id == -1));
        assert!(roads.windows(2).all(|w| w[0].seq < w[1].seq));
        let humans: Vec<i64> = out
            .iter()
            .filter_map(|o| match o {
                Out::Human(h) => Some(h.preview_start_sample),
                _ => None,
            })
            .collect();
        assert_eq!(humans, [-1, -1, -1], "outside a trial: aligned by time");
    }

    #[test]
    fn a_block_must_fit_the_controller_period() {
        let cfg = LinkConfig {
            mode: Mode::Lockstep,
            dt_s: 1e-3,
            ts_s: 0.1,
            np: 20,
            block_ticks: 7,
            vehicle_every: 10,
            source: "t".into(),
        };
        assert!(matches!(
            Link::new(cfg, world()),
            Err(LinkError::Block { block: 7, .. })
        ));
    }
}
