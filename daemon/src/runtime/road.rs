//! The loop's side of the driving world's inputs (see `world.rs` for the rules): taking
//! HSC_ROAD_TORQUE and HSC_SIM_HUMAN from their queues, the road torque added this tick (before
//! the safety stage) and the simulated human's target when it comes from the bus.

use hsc_control::Impedance;
use hsc_drivers::DriverSet;

use super::core::LoopCore;
use super::io::{AppliedRecord, InputChannel, Outputs, WORLD_PER_TICK};
use super::world::fade;
use crate::config::SimHumanSource;

/// The replay journal's record of a world message taken off its queue at `tick` (whatever the
/// loop then does with it): a replay hands it over before that tick and the loop takes it
/// exactly there (`crate::replay`).
fn journal_taken(outputs: &Outputs, tick: u64, wait: bool) -> impl Fn(InputChannel, i64, i64) + '_ {
    move |channel, seq, recv_utime| {
        let rec = AppliedRecord {
            tick,
            channel,
            seq,
            recv_utime,
        };
        outputs.push_applied(rec, wait);
    }
}

/// The simulated human's target from HSC_SIM_HUMAN at one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct SimTarget {
    pub angle_rad: f64,
    pub rate_rad_s: f64,
    pub z_h: Impedance,
}

impl<S: DriverSet> LoopCore<S> {
    /// Outside a lockstep trial: the newest message of each world input takes effect now. Its
    /// age is counted from its bus receive time on the real-time clock, from now (daemon time)
    /// on the manual clock, as for the intents.
    pub(super) fn take_world(&mut self) {
        let (tick, now_s, manual, tl) = (self.tick, self.now_s, self.wait_outputs, self.timeline);
        let from = |recv_utime: i64| {
            if manual {
                now_s
            } else {
                tl.loop_time_s(recv_utime).min(now_s)
            }
        };
        let (inputs, outputs, wait) =
            (&self.shared.inputs, &self.shared.outputs, self.wait_outputs);
        let journal = journal_taken(outputs, tick, wait);
        self.road.take_newest(
            || {
                inputs
                    .road
                    .pop()
                    .inspect(|m| journal(InputChannel::RoadTorque, m.seq, m.recv_utime))
            },
            WORLD_PER_TICK,
            tick,
            |m| from(m.recv_utime),
        );
        self.sim_human.take_newest(
            || {
                inputs
                    .sim_human
                    .pop()
                    .inspect(|m| journal(InputChannel::SimHuman, m.seq, m.recv_utime))
            },
            WORLD_PER_TICK,
            tick,
            |m| from(m.recv_utime),
        );
    }

    /// Inside a lockstep trial: whether the world inputs the trial waits for cover this tick
    /// (taking messages from the queues as needed): the road torque when `[road] source =
    /// "bus"`, the simulated human when `[sim_human] source = "bus"` or once this trial has
    /// taken one in (`"auto"`). `None`: all there; `Some(what)`: the missing one.
    pub(super) fn world_missing(&mut self) -> Option<&'static str> {
        // No trial: nothing to wait for.
        let trial = self.trial?;
        let (t, period_s) = (self.tick, self.p.period_s());
        let (inputs, outputs, wait) =
            (&self.shared.inputs, &self.shared.outputs, self.wait_outputs);
        let journal = journal_taken(outputs, t, wait);
        let road = || {
            inputs
                .road
                .pop()
                .inspect(|m| journal(InputChannel::RoadTorque, m.seq, m.recv_utime))
        };
        if self.p.road_from_bus && !self.road.cover(road, t, trial.id, period_s) {
            return Some("no HSC_ROAD_TORQUE covering the tick");
        }
        if self.scenario.is_some() || self.p.sim_human_source == SimHumanSource::Intent {
            return None;
        }
        let covered = self.sim_human.cover(
            || {
                inputs
                    .sim_human
                    .pop()
                    .inspect(|m| journal(InputChannel::SimHuman, m.seq, m.recv_utime))
            },
            t,
            trial.id,
            period_s,
        );
        self.sim_human_in_trial |= covered;
        let needed = self.p.sim_human_source == SimHumanSource::Bus || self.sim_human_in_trial;
        if needed && !covered {
            return Some("no HSC_SIM_HUMAN covering the tick");
        }
        None
    }

    /// Whether the held world values are read by coverage this tick (a lockstep trial).
    fn world_by_coverage(&self) -> Option<i32> {
        if self.lockstep_in_trial() {
            self.trial.map(|t| t.id)
        } else {
            None
        }
    }

    /// The road torque added to the automation's command this tick, N·m (already scaled and
    /// bounded by `[road]` on the bus side): the value in use, faded once stale; exactly the
    /// covering message's value inside a lockstep trial. Updates the status fields.
    pub(super) fn road_torque_now(&mut self) -> f64 {
        if !self.p.road_from_bus {
            self.road_status = (0.0, false);
            return 0.0;
        }
        let Some(h) = self.road.held().copied() else {
            self.road_status = (0.0, true);
            return 0.0;
        };
        let covered = self
            .world_by_coverage()
            .is_some_and(|id| self.road.covers(self.tick, id));
        let (factor, stale) = if covered {
            (1.0, false)
        } else {
            let age_s = (self.now_s - h.valid_from_s).max(0.0);
            fade(age_s, self.p.road_stale_timeout_s, self.p.road_fade_s)
        };
        let nm = h.value.torque_nm * factor;
        self.road_status = (nm, stale);
        nm
    }

    /// The simulated human's target from HSC_SIM_HUMAN this tick, or None (the intent-driven
    /// human acts): none taken in, `[sim_human] source = "intent"`, a scenario running, stale,
    /// or (in a lockstep trial) no message covering the tick. Between messages the target is
    /// held, its angle extrapolated with its rate from the tick it is for.
    pub(super) fn sim_target_now(&mut self) -> Option<SimTarget> {
        self.sim_status = (false, false);
        if self.scenario.is_some() || self.p.sim_human_source == SimHumanSource::Intent {
            return None;
        }
        let h = self.sim_human.held().copied()?;
        let fresh = match self.world_by_coverage() {
            Some(id) => self.sim_human.covers(self.tick, id),
            None => self.now_s - h.valid_from_s <= self.p.sim_human_stale_timeout_s,
        };
        if !fresh {
            self.sim_status = (false, true);
            return None;
        }
        self.sim_status = (true, false);
        let held_s = self.tick.saturating_sub(h.start_tick) as f64 * self.p.period_s();
        let m = h.value;
        Some(SimTarget {
            angle_rad: m.target_angle_rad + m.target_rate_rad_s * held_s,
            rate_rad_s: m.target_rate_rad_s,
            z_h: m.z_h,
        })
    }

    /// Loop time since each world value in use became valid, s (status).
    pub(super) fn world_ages_s(&self) -> (Option<f64>, Option<f64>) {
        let age = |from: f64| (self.now_s - from).max(0.0);
        (
            self.road
                .held()
                .filter(|_| self.p.road_from_bus)
                .map(|h| age(h.valid_from_s)),
            self.sim_human.held().map(|h| age(h.valid_from_s)),
        )
    }
}
