//! Per-trial metrics from the recorded log, over the trial's running window: the controller
//! steps (`HSC_AUTHORITY`) and wheel ticks (`HSC_WHEEL_STATE` in RUNNING) of this trial id.
//!
//! - differential torque d = tau_H − tau_A: mean |d| (the published conflict) and RMS;
//! - mean authority share K_A/(K_H + K_A) (as published);
//! - RMS of theta_S − theta_H over the running ticks;
//! - time with |tau_H + tau_A| below eps: steps below it × Ts;
//! - faults: the OR of every fault bit seen during the trial.

use std::path::Path;

use anyhow::Context;
use hsc_lcmtypes::channels::names;
use hsc_lcmtypes::hsc::{authority_t, status_t, wheel_state_t};
use lcm::Message;
use lcm::log::LogReader;
use serde::{Deserialize, Serialize};

/// The per-trial controller metrics (the paper's section 5), over the trial's running window.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
pub struct TrialMetrics {
    /// Controller steps in the running window.
    pub steps: u64,
    /// Wheel-state ticks in the running window.
    pub ticks: u64,
    /// Mean of |τ_H − τ_A| over the steps, N·m.
    pub mean_abs_differential_torque_nm: f64,
    /// RMS of τ_H − τ_A over the steps, N·m.
    pub rms_differential_torque_nm: f64,
    /// Mean authority share K_A / (K_A + K_H) over the steps.
    pub mean_authority_share: f64,
    /// RMS of θ_S − θ_H over the running window's ticks, rad.
    pub rms_theta_s_minus_theta_h_rad: f64,
    /// Steps whose total torque was below eps in magnitude, times Ts, s.
    pub time_total_torque_below_eps_s: f64,
    /// Every fault bit any wheel state showed (OR).
    pub fault_flags: i32,
}

/// Running sums, fed message by message (pure).
#[derive(Debug, Default)]
pub struct Accumulator {
    trial_id: i32,
    ts_s: f64,
    steps: u64,
    abs_d: f64,
    sq_d: f64,
    share: f64,
    below: u64,
    faults: i32,
    /// Tick range of this trial's steps, to pick its wheel states.
    first_tick: Option<i64>,
    last_tick: i64,
    wheel: Vec<(i64, f64)>,
}

impl Accumulator {
    /// Sums for trial `trial_id`; `ts_s` is the controller's Ts.
    pub fn new(trial_id: i32, ts_s: f64) -> Self {
        Self {
            trial_id,
            ts_s,
            ..Self::default()
        }
    }

    /// Take in a controller step (other trials' are ignored).
    pub fn authority(&mut self, a: &authority_t) {
        if a.trial_id != self.trial_id {
            return;
        }
        let d = a.tau_h_nm - a.tau_a_nm;
        self.steps += 1;
        self.abs_d += d.abs();
        self.sq_d += d * d;
        self.share += a.authority_share;
        if a.total_nm.abs() < a.epsilon_nm {
            self.below += 1;
        }
        self.first_tick = Some(self.first_tick.map_or(a.tick, |t| t.min(a.tick)));
        self.last_tick = self.last_tick.max(a.tick);
    }

    /// Take in a wheel state (kept while RUNNING; its fault bits always count).
    pub fn wheel(&mut self, w: &wheel_state_t) {
        if w.state == status_t::STATE_RUNNING {
            self.wheel.push((w.tick, w.angle_rad - w.theta_h_rad));
        }
        self.faults |= w.fault_flags;
    }

    /// The metrics: the running window is the trial's first step to one Ts past its last.
    pub fn finish(self) -> TrialMetrics {
        let n = self.steps.max(1) as f64;
        let mut ticks = 0u64;
        let mut sq = 0.0;
        if let Some(first) = self.first_tick {
            // The trial's running window: its first step to one Ts past its last.
            let last = self.last_tick + (self.last_tick - first) / (self.steps.max(2) as i64 - 1);
            for (tick, e) in &self.wheel {
                if (first..=last).contains(tick) {
                    ticks += 1;
                    sq += e * e;
                }
            }
        }
        TrialMetrics {
            steps: self.steps,
            ticks,
            mean_abs_differential_torque_nm: self.abs_d / n,
            rms_differential_torque_nm: (self.sq_d / n).sqrt(),
            mean_authority_share: self.share / n,
            rms_theta_s_minus_theta_h_rad: (sq / ticks.max(1) as f64).sqrt(),
            time_total_torque_below_eps_s: self.below as f64 * self.ts_s,
            fault_flags: self.faults,
        }
    }
}

/// Reads the log and computes the metrics of trial `trial_id` (Ts of the daemon's controller).
pub fn from_log(path: &Path, trial_id: i32, ts_s: f64) -> anyhow::Result<TrialMetrics> {
    let mut acc = Accumulator::new(trial_id, ts_s);
    let mut reader =
        LogReader::open(path).with_context(|| format!("opening {}", path.display()))?;
    while let Some(ev) = reader
        .next_event()
        .with_context(|| format!("reading {}", path.display()))?
    {
        match ev.channel.as_str() {
            names::AUTHORITY => {
                if let Ok(a) = authority_t::decode(&ev.data) {
                    acc.authority(&a);
                }
            }
            names::WHEEL_STATE => {
                if let Ok(w) = wheel_state_t::decode(&ev.data) {
                    acc.wheel(&w);
                }
            }
            _ => {}
        }
    }
    Ok(acc.finish())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sums_only_this_trial_and_its_running_ticks() {
        let mut acc = Accumulator::new(3, 0.1);
        for (k, d) in [(0i64, 1.0), (1, -3.0)] {
            acc.authority(&authority_t {
                trial_id: 3,
                tick: 100 * k,
                step: k,
                tau_h_nm: d,
                tau_a_nm: 0.0,
                total_nm: d,
                epsilon_nm: 2.0,
                authority_share: 0.25 + 0.5 * k as f64,
                ..Default::default()
            });
        }
        acc.authority(&authority_t {
            trial_id: 4,
            tau_h_nm: 100.0,
            ..Default::default()
        });
        for tick in 0..200 {
            acc.wheel(&wheel_state_t {
                tick,
                state: status_t::STATE_RUNNING,
                angle_rad: 0.5,
                theta_h_rad: if tick % 2 == 0 { 0.0 } else { 1.0 },
                ..Default::default()
            });
        }
        acc.wheel(&wheel_state_t {
            tick: 500,
            state: status_t::STATE_RUNNING,
            angle_rad: 50.0,
            ..Default::default()
        });
        let m = acc.finish();
        assert_eq!(m.steps, 2);
        assert_eq!(m.ticks, 200, "tick 500 is outside the running window");
        assert!((m.mean_abs_differential_torque_nm - 2.0).abs() < 1e-12);
        assert!((m.rms_differential_torque_nm - 5f64.sqrt()).abs() < 1e-12);
        assert!((m.mean_authority_share - 0.5).abs() < 1e-12);
        assert!((m.rms_theta_s_minus_theta_h_rad - 0.5).abs() < 1e-12);
        assert!((m.time_total_torque_below_eps_s - 0.1).abs() < 1e-12);
        assert_eq!(m.fault_flags, 0);
    }
}
