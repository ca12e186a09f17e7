//! The trial and controller sub-state of `LoopCore` ([`TrialSlot`]): the scenario driving the
//! run (if any), the running trial, the condition and Z_A bookkeeping ([`ControlState`]) and
//! the loop's timeline, whose trial start it keeps in step with the trial. Pure: the tick and
//! loop time are passed in. What a trial boundary publishes (TRIAL_START / TRIAL_END) and what
//! else it resets stays in `commands.rs`.

use hsc_control::{Condition, Impedance, Scenario, Solver};

use super::intent::Timeline;
use super::io::TrialParams;
use super::params::LoopParams;

/// A running trial.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct Trial {
    /// The tick of its controller sample 0.
    pub start_tick: u64,
    /// Loop time of that tick, s.
    pub start_s: f64,
    /// Its id (trial_cmd_t.trial_id; 0 for a scenario's).
    pub id: i32,
}

/// The controller's per-trial state (read through [`TrialSlot::ctl`], changed only by the
/// slot's methods).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(super) struct ControlState {
    pub condition: Condition,
    pub solver: Solver,
    pub eps_nm: f64,
    pub fixed_z_a: Impedance,
    /// Z_A(0) of the next adaptive trial.
    pub z_a_initial: Impedance,
    /// Z_A acting now (Z_A(k) inside a trial).
    pub z_a: Impedance,
    /// Z_A(k+1), taking effect at the next slot.
    pub z_a_next: Impedance,
    pub human_preview_held: bool,
    pub automation_preview_held: bool,
}

/// The scenario, the running trial, its controller state and the timeline. A part of
/// `LoopCore`.
#[derive(Debug)]
pub(super) struct TrialSlot {
    scenario: Option<Scenario>,
    running: Option<Trial>,
    ctl: ControlState,
    timeline: Timeline,
}

impl TrialSlot {
    /// No trial running, the condition of `p`; `scenario`: the run is driven by it;
    /// `epoch_utime`: wall-clock µs at loop time 0.
    pub(super) fn new(p: &LoopParams, scenario: Option<Scenario>, epoch_utime: i64) -> Self {
        Self {
            scenario,
            running: None,
            ctl: ControlState {
                condition: p.condition,
                solver: p.solver,
                eps_nm: p.eps_nm,
                fixed_z_a: p.fixed_z_a,
                z_a_initial: p.z_a_initial,
                z_a: p.fixed_z_a,
                z_a_next: p.fixed_z_a,
                human_preview_held: false,
                automation_preview_held: false,
            },
            timeline: Timeline {
                epoch_utime,
                trial_start_s: None,
                ts_s: p.ts_s,
            },
        }
    }

    /// The scenario driving the run (intents, Z_H), if any.
    pub(super) fn scenario(&self) -> Option<&Scenario> {
        self.scenario.as_ref()
    }

    /// A scenario drives the run (bus intents and world inputs are not used).
    pub(super) fn scripted(&self) -> bool {
        self.scenario.is_some()
    }

    /// The running trial.
    pub(super) fn running(&self) -> Option<Trial> {
        self.running
    }

    /// The running trial's id as published (-1 outside a trial).
    pub(super) fn wire_id(&self) -> i32 {
        self.running.map_or(-1, |t| t.id)
    }

    /// The controller state (condition, ε, solver, Z_A now and next).
    pub(super) fn ctl(&self) -> &ControlState {
        &self.ctl
    }

    /// The loop's timeline (its trial start is the running trial's).
    pub(super) fn timeline(&self) -> Timeline {
        self.timeline
    }

    /// Controller sample of `tick` (0 outside a trial), `ticks_per_ts` ticks a sample.
    pub(super) fn sample_of(&self, tick: u64, ticks_per_ts: u64) -> u64 {
        self.running
            .map_or(0, |t| (tick - t.start_tick) / ticks_per_ts)
    }

    /// The condition, fixed Z_A and adaptive Z_A(0) of `p` (a scenario's trial at start-up).
    pub(super) fn use_configured(&mut self, p: &LoopParams) {
        self.ctl.condition = p.condition;
        self.ctl.fixed_z_a = p.fixed_z_a;
        self.ctl.z_a_initial = p.z_a_initial;
    }

    /// A START_TRIAL's or SET_CONDITION's condition, ε, solver and fixed Z_A (also Z_A(0) of
    /// the next adaptive trial); outside a trial the fixed Z_A is rendered from now on.
    pub(super) fn take_params(&mut self, p: &TrialParams) {
        self.ctl.condition = p.condition;
        self.ctl.solver = p.solver;
        self.ctl.eps_nm = p.eps_nm;
        self.ctl.fixed_z_a = p.fixed_z_a;
        self.ctl.z_a_initial = p.fixed_z_a;
        if self.running.is_none() {
            self.ctl.z_a = p.fixed_z_a;
            self.ctl.z_a_next = p.fixed_z_a;
        }
    }

    /// Trial `id` starts at `tick` (loop time `now_s`): sample 0 is now, Z_A(0) per the
    /// condition.
    pub(super) fn begin(&mut self, tick: u64, now_s: f64, id: i32) {
        let z0 = match self.ctl.condition {
            Condition::Adaptive => self.ctl.z_a_initial,
            Condition::Fixed => self.ctl.fixed_z_a,
        };
        self.ctl.z_a = z0;
        self.ctl.z_a_next = z0;
        self.running = Some(Trial {
            start_tick: tick,
            start_s: now_s,
            id,
        });
        self.timeline.trial_start_s = Some(now_s);
    }

    /// The running trial ends.
    pub(super) fn end(&mut self) {
        self.running = None;
        self.timeline.trial_start_s = None;
        // Outside a trial the fixed impedance is rendered (Armed: fading in against it).
        self.ctl.z_a = self.ctl.fixed_z_a;
        self.ctl.z_a_next = self.ctl.fixed_z_a;
    }

    /// Controller slot `k` starts: Z_A(k), computed one slot earlier, takes effect (at k = 0
    /// the trial's Z_A(0)). Returns it.
    pub(super) fn slot_starts(&mut self, k: u64) -> Impedance {
        if k > 0 {
            self.ctl.z_a = self.ctl.z_a_next;
        }
        self.ctl.z_a
    }

    /// Whether the slot's previews held their last sample (status_t.*_preview_held).
    pub(super) fn set_previews_held(&mut self, human: bool, automation: bool) {
        self.ctl.human_preview_held = human;
        self.ctl.automation_preview_held = automation;
    }

    /// The slot computed Z_A(k+1), taking effect at the next slot.
    pub(super) fn set_next(&mut self, z_a_next: Impedance) {
        self.ctl.z_a_next = z_a_next;
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::config::Config;

    fn slot() -> (TrialSlot, LoopParams) {
        let p = LoopParams::from_config(&Config::default(), None);
        (TrialSlot::new(&p, None, 0), p)
    }

    fn params(condition: Condition, fixed_z_a: Impedance, p: &LoopParams) -> TrialParams {
        TrialParams {
            condition,
            eps_nm: p.eps_nm,
            solver: p.solver,
            fixed_z_a,
            trial_id: 7,
        }
    }

    #[test]
    fn the_timeline_and_z_a_follow_the_trial() {
        let (mut s, p) = slot();
        let (z0, fixed) = (Impedance::new(0.5, 5.0), Impedance::new(0.2, 2.0));
        s.take_params(&params(Condition::Adaptive, fixed, &p));
        assert_eq!((s.ctl().z_a, s.wire_id()), (fixed, -1));
        s.ctl.z_a_initial = z0;
        s.begin(100, 0.1, 7);
        assert_eq!(s.timeline().trial_start_s, Some(0.1));
        assert_eq!((s.ctl().z_a, s.wire_id()), (z0, 7));
        assert_eq!(s.sample_of(100 + 2 * p.ticks_per_ts + 1, p.ticks_per_ts), 2);
        // Z_A(k+1) takes effect at slot k + 1, not at slot 0.
        s.set_next(Impedance::new(0.9, 9.0));
        assert_eq!(s.slot_starts(0), z0);
        assert_eq!(s.slot_starts(1), Impedance::new(0.9, 9.0));
        // New params inside a trial leave the rendered Z_A alone.
        s.take_params(&params(Condition::Fixed, Impedance::new(0.1, 1.0), &p));
        assert_eq!(s.ctl().z_a, Impedance::new(0.9, 9.0));
        s.end();
        assert_eq!(s.timeline().trial_start_s, None);
        assert_eq!(s.running(), None);
        assert_eq!(s.ctl().z_a, Impedance::new(0.1, 1.0));
        assert_eq!(s.ctl().z_a_next, Impedance::new(0.1, 1.0));
    }
}
