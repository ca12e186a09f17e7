//! The loop's side of the driving world's inputs (see `world.rs` for the rules): [`WorldInputs`]
//! holds HSC_ROAD_TORQUE and HSC_SIM_HUMAN as the loop took them from their queues, and gives
//! the road torque added this tick (before the safety stage) and the simulated human's target
//! when it comes from the bus. The `LoopCore` methods at the end feed it the tick's facts.

use hsc_control::Impedance;
use hsc_drivers::DriverSet;

use super::core::LoopCore;
use super::io::{InputChannel, Inputs, RoadSample, SimHumanSample, WORLD_PER_TICK};
use super::params::LoopParams;
use super::telemetry::Telemetry;
use super::world::{Track, fade};
use crate::config::SimHumanSource;

/// The simulated human's target from HSC_SIM_HUMAN at one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct SimTarget {
    /// Target angle, rad.
    pub angle_rad: f64,
    /// Target rate, rad/s.
    pub rate_rad_s: f64,
    /// The simulated human's impedance.
    pub z_h: Impedance,
}

/// What the world inputs report in HSC_STATUS (as of the last tick).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub(super) struct WorldStatus {
    /// Road torque added, N·m.
    pub road_torque_nm: f64,
    /// The road torque was stale (faded, or none held).
    pub road_stale: bool,
    /// The simulated human followed HSC_SIM_HUMAN.
    pub sim_human_active: bool,
    /// Its message was stale.
    pub sim_human_stale: bool,
}

/// The driving world's inputs the loop holds.
#[derive(Debug, Default)]
pub(super) struct WorldInputs {
    road: Track<RoadSample>,
    sim_human: Track<SimHumanSample>,
    /// This lockstep trial has taken an HSC_SIM_HUMAN in (from then on it waits for them).
    sim_human_in_trial: bool,
    status: WorldStatus,
}

/// Pops one queue, journalling each message taken at `tick` (whatever the loop then does with
/// it): a replay hands it over before that tick and the loop takes it exactly there.
fn journalled<'a, T>(
    pop: impl Fn() -> Option<T> + 'a,
    out: &'a Telemetry,
    tick: u64,
    channel: InputChannel,
    id: impl Fn(&T) -> (i64, i64) + 'a,
) -> impl FnMut() -> Option<T> + 'a {
    move || {
        pop().inspect(|m| {
            let (seq, recv_utime) = id(m);
            out.journal(tick, channel, seq, recv_utime);
        })
    }
}

/// HSC_ROAD_TORQUE's queue, each message journalled as the loop takes it.
fn road_queue<'a>(
    inputs: &'a Inputs,
    out: &'a Telemetry,
    tick: u64,
) -> impl FnMut() -> Option<RoadSample> + 'a {
    journalled(
        || inputs.road.pop(),
        out,
        tick,
        InputChannel::RoadTorque,
        |m: &RoadSample| (m.seq, m.recv_utime),
    )
}

/// HSC_SIM_HUMAN's queue, each message journalled as the loop takes it.
fn sim_human_queue<'a>(
    inputs: &'a Inputs,
    out: &'a Telemetry,
    tick: u64,
) -> impl FnMut() -> Option<SimHumanSample> + 'a {
    journalled(
        || inputs.sim_human.pop(),
        out,
        tick,
        InputChannel::SimHuman,
        |m: &SimHumanSample| (m.seq, m.recv_utime),
    )
}

impl WorldInputs {
    /// Forgets every held message (a lockstep world reset: the next trial starts without the
    /// one before it).
    pub(super) fn forget(&mut self) {
        self.road = Track::default();
        self.sim_human = Track::default();
    }

    /// A trial starts: it has taken no HSC_SIM_HUMAN in yet.
    pub(super) fn trial_started(&mut self) {
        self.sim_human_in_trial = false;
    }

    /// As of the last tick, for HSC_STATUS.
    pub(super) fn status(&self) -> WorldStatus {
        self.status
    }

    /// Outside a lockstep trial: the newest message of each input takes effect now, valid
    /// from `valid_from_s(recv_utime)`.
    pub(super) fn take_newest(
        &mut self,
        inputs: &Inputs,
        out: &Telemetry,
        tick: u64,
        valid_from_s: impl Fn(i64) -> f64,
    ) {
        let road = road_queue(inputs, out, tick);
        self.road
            .take_newest(road, WORLD_PER_TICK, tick, |m| valid_from_s(m.recv_utime));
        let sim = sim_human_queue(inputs, out, tick);
        self.sim_human
            .take_newest(sim, WORLD_PER_TICK, tick, |m| valid_from_s(m.recv_utime));
    }

    /// Inside lockstep trial `trial_id`: whether the inputs the trial waits for cover `tick`
    /// (taking messages from the queues as needed): the road torque when `[road] source =
    /// "bus"`, the simulated human when `[sim_human] source = "bus"` or once this trial has
    /// taken one in (`"auto"`; never with `sim_human_used` false: a scenario, or `"intent"`).
    /// `None`: all there; `Some(what)`: the missing one.
    pub(super) fn missing(
        &mut self,
        inputs: &Inputs,
        out: &Telemetry,
        p: &LoopParams,
        tick: u64,
        trial_id: i32,
        sim_human_used: bool,
    ) -> Option<&'static str> {
        let period_s = p.period_s();
        let road = road_queue(inputs, out, tick);
        if p.road_from_bus && !self.road.cover(road, tick, trial_id, period_s) {
            return Some("no HSC_ROAD_TORQUE covering the tick");
        }
        if !sim_human_used {
            return None;
        }
        let sim = sim_human_queue(inputs, out, tick);
        let covered = self.sim_human.cover(sim, tick, trial_id, period_s);
        self.sim_human_in_trial |= covered;
        let needed = p.sim_human_source == SimHumanSource::Bus || self.sim_human_in_trial;
        if needed && !covered {
            return Some("no HSC_SIM_HUMAN covering the tick");
        }
        None
    }

    /// The road torque added to the automation's command at `tick`, N·m (already scaled and
    /// bounded by `[road]` on the bus side): the value in use, faded once stale; exactly the
    /// covering message's value when `coverage` names a lockstep trial. Updates the status.
    pub(super) fn road_torque_nm(
        &mut self,
        p: &LoopParams,
        tick: u64,
        now_s: f64,
        coverage: Option<i32>,
    ) -> f64 {
        let (nm, stale) = if !p.road_from_bus {
            (0.0, false)
        } else if let Some(h) = self.road.held().copied() {
            let covered = coverage.is_some_and(|id| self.road.covers(tick, id));
            let (factor, stale) = if covered {
                (1.0, false)
            } else {
                let age_s = (now_s - h.valid_from_s).max(0.0);
                fade(age_s, p.road_stale_timeout_s, p.road_fade_s)
            };
            (h.value.torque_nm * factor, stale)
        } else {
            (0.0, true)
        };
        self.status.road_torque_nm = nm;
        self.status.road_stale = stale;
        nm
    }

    /// The simulated human's target from HSC_SIM_HUMAN at `tick`, or None (the intent-driven
    /// human acts): `sim_human_used` false (a scenario, or `[sim_human] source = "intent"`),
    /// none taken in, stale, or (`coverage`: a lockstep trial) no message covering the tick.
    /// Between messages the target is held, its angle extrapolated with its rate from the tick
    /// it is for. Updates the status.
    fn sim_target(
        &mut self,
        p: &LoopParams,
        tick: u64,
        now_s: f64,
        coverage: Option<i32>,
        sim_human_used: bool,
    ) -> Option<SimTarget> {
        self.status.sim_human_active = false;
        self.status.sim_human_stale = false;
        if !sim_human_used {
            return None;
        }
        let h = self.sim_human.held().copied()?;
        let fresh = match coverage {
            Some(id) => self.sim_human.covers(tick, id),
            None => now_s - h.valid_from_s <= p.sim_human_stale_timeout_s,
        };
        if !fresh {
            self.status.sim_human_stale = true;
            return None;
        }
        self.status.sim_human_active = true;
        let held_s = tick.saturating_sub(h.start_tick) as f64 * p.period_s();
        let m = h.value;
        Some(SimTarget {
            angle_rad: m.target_angle_rad + m.target_rate_rad_s * held_s,
            rate_rad_s: m.target_rate_rad_s,
            z_h: m.z_h,
        })
    }

    /// Loop time since each value in use became valid, s (status): the road torque's (when it
    /// comes from the bus) and the simulated human's.
    pub(super) fn ages_s(&self, road_from_bus: bool, now_s: f64) -> (Option<f64>, Option<f64>) {
        let age = |from: f64| (now_s - from).max(0.0);
        (
            self.road
                .held()
                .filter(|_| road_from_bus)
                .map(|h| age(h.valid_from_s)),
            self.sim_human.held().map(|h| age(h.valid_from_s)),
        )
    }
}

impl<S: DriverSet> LoopCore<S> {
    /// Outside a lockstep trial: the newest world messages take effect now. Their age is
    /// counted from their bus receive time on the real-time clock, from now (daemon time) on
    /// the manual clock, as for the intents.
    pub(super) fn take_world(&mut self) {
        let (now_s, manual, tl) = (self.now.s, self.out.manual(), self.trial.timeline());
        let from = |recv_utime: i64| {
            if manual {
                now_s
            } else {
                tl.loop_time_s(recv_utime).min(now_s)
            }
        };
        self.world_in
            .take_newest(&self.shared.inputs, &self.out, self.now.tick, from);
    }

    /// Inside a lockstep trial: the world input this tick still waits for, if any
    /// ([`WorldInputs::missing`]).
    pub(super) fn world_missing(&mut self) -> Option<&'static str> {
        // No trial: nothing to wait for.
        let trial = self.trial.running()?;
        let used = self.sim_human_used();
        self.world_in.missing(
            &self.shared.inputs,
            &self.out,
            &self.p,
            self.now.tick,
            trial.id,
            used,
        )
    }

    /// HSC_SIM_HUMAN can drive the simulated human: no scenario, `[sim_human]` not "intent".
    fn sim_human_used(&self) -> bool {
        !self.trial.scripted() && self.p.sim_human_source != SimHumanSource::Intent
    }

    /// The running trial's id when the held world values are read by coverage this tick (a
    /// lockstep trial).
    fn world_by_coverage(&self) -> Option<i32> {
        if self.lockstep_in_trial() {
            self.trial.running().map(|t| t.id)
        } else {
            None
        }
    }

    /// The road torque added this tick ([`WorldInputs::road_torque_nm`]).
    pub(super) fn road_torque_now(&mut self) -> f64 {
        let coverage = self.world_by_coverage();
        self.world_in
            .road_torque_nm(&self.p, self.now.tick, self.now.s, coverage)
    }

    /// The simulated human's target this tick ([`WorldInputs::sim_target`]).
    pub(super) fn sim_target_now(&mut self) -> Option<SimTarget> {
        let (coverage, used) = (self.world_by_coverage(), self.sim_human_used());
        self.world_in
            .sim_target(&self.p, self.now.tick, self.now.s, coverage, used)
    }
}
