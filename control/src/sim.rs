//! The offline simulator: runs a scenario in the order of spec §5 and returns per-sample series.
//!
//! Per step k = 0 … N-1: (1) integrate the wheel over [t_k, t_{k+1}] with RK4 substeps, Z_H(k)
//! and Z_A(k) held, intents (and their analytic rates) evaluated at the stage times; (2) compute
//! Z_A(k+1) (adaptive) or keep it (fixed); (3) record Gamma_A(k+1). Samples k = 0 … N are
//! reported.

use serde::Serialize;
use thiserror::Error;

use crate::plant::{WheelState, interaction_torque_nm, rk4_step};
use crate::regressor::Regressor;
use crate::scenario::{Scenario, ScenarioError};
use crate::{Condition, Controller, CostTerms, Impedance, StepError};

/// How [`simulate`] integrates, beyond the scenario itself.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct SimOptions {
    /// RK4 substep; Ts is split into round(Ts / substep) equal substeps (spec: 1 ms).
    pub substep_s: f64,
    /// Run the other solver too at every step and record its cost (`Sample::step`).
    pub compare_solvers: bool,
}

impl Default for SimOptions {
    fn default() -> Self {
        Self {
            substep_s: 1e-3,
            compare_solvers: false,
        }
    }
}

/// Why [`simulate`] stopped without a result.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum SimError {
    /// The scenario failed validation.
    #[error(transparent)]
    Scenario(#[from] ScenarioError),
    /// `SimOptions::substep_s` is not finite and positive (the value given).
    #[error("substep_s must be finite and > 0, got {0}")]
    Substep(f64),
    /// The controller step at sample `k` failed.
    #[error("controller step {k}: {source}")]
    Step {
        /// The sample index.
        k: usize,
        /// Why the step failed.
        source: StepError,
    },
    /// The held impedances make the wheel so stiff that RK4 would need more than
    /// `MAX_SUBSTEPS_PER_TS` substeps over one Ts to stay stable.
    #[error("step {k}: wheel too stiff to integrate (needs {needed} RK4 substeps per Ts)")]
    TooStiff {
        /// The sample index of the interval.
        k: usize,
        /// Substeps per Ts it would need.
        needed: f64,
    },
}

/// Largest |eigenvalue| × h allowed for a substep; RK4's stability limit is about 2.8, and
/// staying well inside it keeps the integration accurate too.
const MAX_EIG_TIMES_H: f64 = 0.5;
/// Refuse to integrate beyond this many substeps per controller period.
pub const MAX_SUBSTEPS_PER_TS: usize = 100_000;

/// Diagnostics of the controller step computed at t_k (absent for fixed runs and k = N).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StepDiagnostics {
    /// As [`crate::StepOutput::cost`].
    pub cost: CostTerms,
    /// As [`crate::StepOutput::active_set_size`].
    pub active_set_size: usize,
    /// As [`crate::StepOutput::iterations`].
    pub iterations: usize,
    /// As [`crate::StepOutput::converged`].
    pub converged: bool,
    /// As [`crate::StepOutput::unconstrained_first_block`].
    pub unconstrained_first_block: Impedance,
    /// As [`crate::StepOutput::alt_solver_cost`].
    pub alt_solver_cost: Option<f64>,
    /// As [`crate::StepOutput::alt_z_a_next`].
    pub alt_z_a_next: Option<Impedance>,
}

/// One reported sample k at t_k = k Ts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Sample {
    /// The sample index, 0 … N.
    pub k: usize,
    /// t_k = k·Ts, s.
    pub t_s: f64,
    /// The automation's damping B_A(k), N·m·s/rad.
    pub b_a: f64,
    /// The automation's stiffness K_A(k), N·m/rad.
    pub k_a: f64,
    /// The human's damping B_H(k), N·m·s/rad.
    pub b_h: f64,
    /// The human's stiffness K_H(k), N·m/rad.
    pub k_h: f64,
    /// The human's intent angle th_H(t_k), rad.
    pub theta_h_rad: f64,
    /// The automation's intent angle th_A(t_k), rad.
    pub theta_a_rad: f64,
    /// The wheel angle th_S(t_k), rad.
    pub theta_s_rad: f64,
    /// The wheel rate thd_S(t_k), rad/s.
    pub omega_s_rad_s: f64,
    /// Theta_H(k)·Z_H(k): the intent torque the cost uses.
    pub tau_h_nm: f64,
    /// Theta_A(k)·Z_A(k).
    pub tau_a_nm: f64,
    /// |tau_H - tau_A|.
    pub d_nm: f64,
    /// Gamma_A(k) = (Z_A(k) - a~ Z_A(k-1))/b~; 0 at k = 0 (no step produced Z_A(0)).
    pub gamma_b: f64,
    /// Gamma_A(k)'s stiffness entry (as `gamma_b`).
    pub gamma_k: f64,
    /// K_H (th_H - th_S) + B_H (dth_H - thd_S), analytic intent rate.
    pub tau_h_int_nm: f64,
    /// K_A (th_A - th_S) + B_A (dth_A - thd_S).
    pub tau_a_int_nm: f64,
    /// The controller step computed at t_k.
    pub step: Option<StepDiagnostics>,
}

/// Everything one [`simulate`] run reports.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct SimResult {
    /// The scenario's name.
    pub scenario: String,
    /// The controller period Ts, s.
    pub ts_s: f64,
    /// RK4 substeps per Ts from `SimOptions::substep_s` (100 for the spec's 1 ms).
    pub substeps_per_ts: usize,
    /// Most substeps any interval actually used: more than `substeps_per_ts` only where the
    /// held impedances made the base substep unstable (never in the paper's runs).
    pub max_substeps_per_ts: usize,
    /// Samples k = 0 … N, in order.
    pub samples: Vec<Sample>,
}

/// Run `scenario` (validated first) and return samples k = 0 … N.
pub fn simulate(scenario: &Scenario, opts: &SimOptions) -> Result<SimResult, SimError> {
    scenario.validate()?;
    if !(opts.substep_s.is_finite() && opts.substep_s > 0.0) {
        return Err(SimError::Substep(opts.substep_s));
    }
    let mut cfg = scenario.controller;
    cfg.compare_solvers = opts.compare_solvers && cfg.z_max.is_some();
    let mut ctl = Controller::new(cfg).map_err(|e| {
        SimError::Scenario(ScenarioError::Invalid {
            name: scenario.name.clone(),
            message: e.to_string(),
        })
    })?;
    let dynamics = ctl.dynamics();
    let ts = cfg.ts_s;
    let n_base = ((ts / opts.substep_s).round() as usize).max(1);
    let mut max_sub = n_base;
    let n = scenario.steps;
    let mut prev_h = vec![0.0; ctl.preview_len()];
    let mut prev_a = vec![0.0; ctl.preview_len()];

    let mut samples = Vec::with_capacity(n + 1);
    let mut wheel = WheelState::default();
    let mut z_a = scenario.z_a0;
    let mut gamma = Impedance::default();
    for k in 0..=n {
        let z_h = scenario.z_h_at(k);
        let mut sample = record(scenario, k, z_h, z_a, gamma, &wheel);
        if k == n {
            samples.push(sample);
            break;
        }
        // (1) the wheel over [t_k, t_{k+1}] with Z_H(k), Z_A(k) held.
        let t_k = scenario.t_at(k);
        let n_sub = substeps(scenario, n_base, z_h, z_a).ok_or_else(|| SimError::TooStiff {
            k,
            needed: stiffness_substeps(scenario, z_h, z_a),
        })?;
        max_sub = max_sub.max(n_sub);
        let h = ts / n_sub as f64;
        for i in 0..n_sub {
            let t0 = t_k + i as f64 * h;
            wheel = rk4_step(&scenario.wheel, &wheel, h, |dt, s| {
                let t = t0 + dt;
                interaction_torque_nm(
                    &z_h,
                    scenario.human_intent_rad(t),
                    scenario.human_intent_rate_rad_s(t),
                    s,
                ) + interaction_torque_nm(
                    &z_a,
                    scenario.automation_intent_rad(t),
                    scenario.automation_intent_rate_rad_s(t),
                    s,
                )
            });
        }
        // (2) Z_A(k+1).
        let z_next = match scenario.condition {
            Condition::Fixed => z_a,
            Condition::Adaptive => {
                scenario.fill_previews(k, &mut prev_h, &mut prev_a);
                let out = ctl
                    .step(z_a, z_h, &prev_h, &prev_a)
                    .map_err(|source| SimError::Step { k, source })?;
                sample.step = Some(StepDiagnostics {
                    cost: out.cost,
                    active_set_size: out.active_set_size,
                    iterations: out.iterations,
                    converged: out.converged,
                    unconstrained_first_block: out.unconstrained_first_block,
                    alt_solver_cost: out.alt_solver_cost,
                    alt_z_a_next: out.alt_z_a_next,
                });
                out.z_a_next
            }
        };
        // (3) Gamma_A(k+1).
        gamma = dynamics.gamma(z_a, z_next);
        z_a = z_next;
        samples.push(sample);
    }
    Ok(SimResult {
        scenario: scenario.name.clone(),
        ts_s: ts,
        substeps_per_ts: n_base,
        max_substeps_per_ts: max_sub,
        samples,
    })
}

/// Substeps one Ts needs so that h × (largest plant eigenvalue bound) stays below
/// `MAX_EIG_TIMES_H`; |eig| <= B_tot/J + sqrt(K_tot/J).
fn stiffness_substeps(sc: &Scenario, z_h: Impedance, z_a: Impedance) -> f64 {
    let j = sc.wheel.j_eq();
    let b = sc.wheel.b_sw_nms_per_rad + z_h.b_nms_per_rad + z_a.b_nms_per_rad;
    let k = z_h.k_nm_per_rad + z_a.k_nm_per_rad;
    (sc.ts_s() * (b / j + (k / j).sqrt()) / MAX_EIG_TIMES_H).ceil()
}

/// The base count, raised when the held impedances would make it unstable; None beyond the cap.
fn substeps(sc: &Scenario, n_base: usize, z_h: Impedance, z_a: Impedance) -> Option<usize> {
    let needed = stiffness_substeps(sc, z_h, z_a);
    // Written so that NaN also lands in None.
    if needed.is_nan() || needed > MAX_SUBSTEPS_PER_TS as f64 {
        return None;
    }
    Some(n_base.max(needed as usize))
}

fn record(
    sc: &Scenario,
    k: usize,
    z_h: Impedance,
    z_a: Impedance,
    gamma: Impedance,
    wheel: &WheelState,
) -> Sample {
    let t = sc.t_at(k);
    let t_prev = t - sc.ts_s();
    let (th_h, th_a) = (sc.human_intent_rad(t), sc.automation_intent_rad(t));
    let tau_h =
        Regressor::from_samples(sc.human_intent_rad(t_prev), th_h, sc.ts_s()).torque_nm(&z_h);
    let tau_a =
        Regressor::from_samples(sc.automation_intent_rad(t_prev), th_a, sc.ts_s()).torque_nm(&z_a);
    Sample {
        k,
        t_s: t,
        b_a: z_a.b_nms_per_rad,
        k_a: z_a.k_nm_per_rad,
        b_h: z_h.b_nms_per_rad,
        k_h: z_h.k_nm_per_rad,
        theta_h_rad: th_h,
        theta_a_rad: th_a,
        theta_s_rad: wheel.angle_rad,
        omega_s_rad_s: wheel.rate_rad_s,
        tau_h_nm: tau_h,
        tau_a_nm: tau_a,
        d_nm: (tau_h - tau_a).abs(),
        gamma_b: gamma.b_nms_per_rad,
        gamma_k: gamma.k_nm_per_rad,
        tau_h_int_nm: interaction_torque_nm(&z_h, th_h, sc.human_intent_rate_rad_s(t), wheel),
        tau_a_int_nm: interaction_torque_nm(&z_a, th_a, sc.automation_intent_rate_rad_s(t), wheel),
        step: None,
    }
}
