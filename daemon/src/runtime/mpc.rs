//! The controller slot: at the first tick of each Ts slot of a trial, Z_A(k) (computed one slot
//! earlier) takes effect and Z_A(k+1) is computed — the spec's one sample of computation delay.
//!
//! Placement: inline on the loop thread. The step is allocation-free and measured at tens of µs
//! in release builds (daemon/README.md, "MPC placement"), far below the 1 ms period, so a helper
//! thread and its handover would only add latency and failure modes. Its time is published in
//! `authority_t.solver_time_us` and its worst case in the shutdown summary.
//!
//! The inputs are built exactly as `hsc_control::simulate` builds them, so that with a scenario
//! the published Z_A sequence equals the offline one: previews from the intent functions at the
//! sample times t_{k+i} (scenario time, 0 at trial start), Z_H(k) from the scenario's profile,
//! and Z_A(k) the controller's own previous answer (never the safety-limited rendering).

use std::time::Instant;

use hsc_control::regressor::Regressor;
use hsc_control::{Condition, Controller, CostTerms};
use hsc_drivers::DriverSet;

use super::core::LoopCore;
use super::events::LoopEvent;
use super::intent::value_at;
use super::io::AuthorityRecord;

/// The controller and its preview buffers (Np + 1 samples each, allocated once). A part of
/// `LoopCore`.
#[derive(Debug)]
pub(super) struct MpcSlot {
    controller: Box<Controller>,
    preview_h: Vec<f64>,
    preview_a: Vec<f64>,
}

impl MpcSlot {
    /// `controller` with previews of horizon `np`.
    pub(super) fn new(controller: Controller, np: usize) -> Self {
        Self {
            controller: Box::new(controller),
            preview_h: vec![0.0; np + 1],
            preview_a: vec![0.0; np + 1],
        }
    }

    /// Puts `new` (built by the bus side for a START_TRIAL / SET_CONDITION) in place and
    /// returns the old controller, to be freed off the loop thread.
    pub(super) fn replace(&mut self, new: Box<Controller>) -> Box<Controller> {
        std::mem::replace(&mut self.controller, new)
    }
}

impl<S: DriverSet> LoopCore<S> {
    pub(super) fn controller_slot(&mut self, k: u64) {
        let z_a = self.trial.slot_starts(k);
        let z_h = self.z_h(k);
        let ts = self.p.ts_s;

        // theta at samples k-1 and k (for tau(k)) and the previews k..=k+Np.
        let (th_h_prev, th_h_k, th_a_prev, th_a_k);
        let (mut held_h, mut held_a) = (false, false);
        if let Some(sc) = self.trial.scenario() {
            sc.fill_previews(k as usize, &mut self.mpc.preview_h, &mut self.mpc.preview_a);
            let t = sc.t_at(k as usize);
            let tp = t - sc.ts_s();
            th_h_prev = sc.human_intent_rad(tp);
            th_h_k = sc.human_intent_rad(t);
            th_a_prev = sc.automation_intent_rad(tp);
            th_a_k = sc.automation_intent_rad(t);
        } else {
            // A lockstep trial reads its intents in trial time (`lockstep.rs`, TrialFrame).
            let frame = self.trial_frame();
            let t0 = match frame {
                Some(_) => 0.0,
                None => self.trial.running().map_or(self.now.s, |t| t.start_s),
            };
            let at = |i: i64| t0 + (k as i64 + i) as f64 * ts;
            let tl = self.trial.timeline();
            let origin_of = |m: &super::io::IntentSample| match frame {
                Some(f) => f.origin_s(m),
                None => tl.preview_origin_s(m),
            };
            let fill = |msg: &Option<super::io::IntentSample>, out: &mut [f64], held: &mut bool| {
                let Some(m) = msg else {
                    out.fill(0.0);
                    *held = true;
                    return (0.0, 0.0);
                };
                let origin = origin_of(m);
                for (i, v) in out.iter_mut().enumerate() {
                    let val = value_at(m, origin, at(i as i64));
                    *v = val.angle_rad;
                    *held |= val.held;
                }
                (value_at(m, origin, at(-1)).angle_rad, out[0])
            };
            (th_h_prev, th_h_k) = fill(self.intents.human(), &mut self.mpc.preview_h, &mut held_h);
            (th_a_prev, th_a_k) = fill(
                self.intents.automation(),
                &mut self.mpc.preview_a,
                &mut held_a,
            );
        }
        self.trial.set_previews_held(held_h, held_a);

        let started = Instant::now();
        let mut cost = CostTerms::default();
        let (mut active_set_size, mut iterations) = (0, 0);
        let ctl = *self.trial.ctl();
        let z_next = match ctl.condition {
            Condition::Fixed => z_a,
            Condition::Adaptive => {
                let m = &mut self.mpc;
                match m.controller.step(z_a, z_h, &m.preview_h, &m.preview_a) {
                    Ok(out) if out.z_a_next.is_finite() => {
                        cost = out.cost;
                        active_set_size = out.active_set_size;
                        iterations = out.iterations;
                        out.z_a_next
                    }
                    // A failed or non-finite step keeps Z_A (the safety stage still limits it)
                    // and is reported; it never reaches the motor.
                    _ => {
                        self.emit(LoopEvent::SolverFailed);
                        z_a
                    }
                }
            }
        };
        let solver_ns = u64::try_from(started.elapsed().as_nanos()).unwrap_or(u64::MAX);
        self.timing.max_mpc_ns = self.timing.max_mpc_ns.max(solver_ns);

        let tau_h = Regressor::from_samples(th_h_prev, th_h_k, ts).torque_nm(&z_h);
        let tau_a = Regressor::from_samples(th_a_prev, th_a_k, ts).torque_nm(&z_a);
        let rec = AuthorityRecord {
            tick: self.now.tick,
            loop_ns: self.now.ns,
            step: k,
            z_h,
            z_a_next: z_next,
            gamma: self.mpc.controller.dynamics().gamma(z_a, z_next),
            tau_h_nm: tau_h,
            tau_a_nm: tau_a,
            eps_nm: ctl.eps_nm,
            cost,
            active_set_size,
            iterations,
            solver_time_ns: solver_ns,
            preview_held: held_h || held_a,
            condition: ctl.condition,
            solver: ctl.solver,
            trial_id: self.trial.wire_id(),
        };
        self.out.authority(rec);
        self.trial.set_next(z_next);
    }
}
