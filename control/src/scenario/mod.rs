//! Scenarios: everything one run needs (controller config, intents, human impedance profile,
//! condition, Z_A(0), duration, metric windows), the paper's 12 runs, and TOML scenarios.
//!
//! A `Scenario` is also what the daemon uses to drive a simulated human live: intents are
//! functions of time evaluable anywhere ([`Scenario::human_intent_rad`]) and the human impedance
//! is a function of the step ([`Scenario::z_h_at`]).

mod intent;
mod paper;
mod profile;
mod toml_file;

pub use intent::{AutomationIntent, Intent, IntentError};
pub use paper::{
    PAPER_RUN_NAMES, PAPER_SCENARIO_ALIASES, paper_run, paper_run_or_alias, paper_runs,
    resolve_paper_alias,
};
pub use profile::{Profile, ProfileEntry, ProfileError, Switch};
pub use toml_file::line_col;

use serde::Serialize;
use thiserror::Error;

use crate::located::Located;
use crate::metrics::Window;
use crate::plant::WheelParams;
use crate::{Condition, Controller, ControllerConfig, Impedance};

/// Why a scenario could not be read, changed or run.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ScenarioError {
    /// A TOML problem, located: `file:line:col: key: message`.
    #[error(transparent)]
    At(#[from] Located),
    /// [`Scenario::set_param`] got a name not in [`PARAM_NAMES`] (the name given).
    #[error("unknown parameter `{0}` (known: {known})", known = PARAM_NAMES.join(", "))]
    UnknownParam(String),
    /// [`Scenario::set_param`] got a value the parameter cannot take.
    #[error("parameter `{name}` = {value}: {message}")]
    BadParam {
        /// The parameter.
        name: String,
        /// The value given.
        value: f64,
        /// Why it was refused.
        message: String,
    },
    /// [`Scenario::validate`] failed: the run would not be well defined.
    #[error("invalid scenario `{name}`: {message}")]
    Invalid {
        /// The scenario's name.
        name: String,
        /// What is wrong.
        message: String,
    },
}

/// Longest run accepted (the simulator keeps every sample in memory).
pub const MAX_STEPS: usize = 10_000_000;

/// Names accepted by [`Scenario::set_param`].
pub const PARAM_NAMES: &[&str] = &[
    "eps", "ts", "np", "lambda", "alpha", "beta", "c", "steps", "b_a0", "k_a0", "z_max_b",
    "z_max_k",
];

/// One run of the offline simulator, or the simulated human of a live daemon run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Scenario {
    /// The run's name (results and figures are keyed by it).
    pub name: String,
    /// Ts, Np, eps, lambda, alpha, beta, solver, z_max, iteration caps.
    pub controller: ControllerConfig,
    /// Controller steps N; samples k = 0..=N are reported.
    pub steps: usize,
    /// The simulated wheel's inertias and damping.
    pub wheel: WheelParams,
    /// th_H(t).
    pub human_intent: Intent,
    /// th_A(t).
    pub automation_intent: AutomationIntent,
    /// K_H(k), N·m/rad.
    pub k_h: Profile,
    /// B_H(k), N·m·s/rad.
    pub b_h: Profile,
    /// Adaptive or fixed Z_A.
    pub condition: Condition,
    /// Z_A(0), and the fixed impedance under `Condition::Fixed`.
    pub z_a0: Impedance,
    /// Named metric windows on t_k (an all-samples window is always added by `metrics`).
    pub windows: Vec<Window>,
}

impl Scenario {
    /// The controller period Ts, s.
    pub fn ts_s(&self) -> f64 {
        self.controller.ts_s
    }

    /// t_k = k Ts.
    pub fn t_at(&self, k: usize) -> f64 {
        k as f64 * self.controller.ts_s
    }

    /// th_H(t), rad.
    pub fn human_intent_rad(&self, t_s: f64) -> f64 {
        self.human_intent.angle_rad(t_s)
    }

    /// The analytic rate dth_H/dt at t, rad/s.
    pub fn human_intent_rate_rad_s(&self, t_s: f64) -> f64 {
        self.human_intent.rate_rad_s(t_s)
    }

    /// th_A(t), rad.
    pub fn automation_intent_rad(&self, t_s: f64) -> f64 {
        match &self.automation_intent {
            AutomationIntent::ScaledHuman { c } => c * self.human_intent.angle_rad(t_s),
            AutomationIntent::Own { intent } => intent.angle_rad(t_s),
        }
    }

    /// The analytic rate dth_A/dt at t, rad/s.
    pub fn automation_intent_rate_rad_s(&self, t_s: f64) -> f64 {
        match &self.automation_intent {
            AutomationIntent::ScaledHuman { c } => c * self.human_intent.rate_rad_s(t_s),
            AutomationIntent::Own { intent } => intent.rate_rad_s(t_s),
        }
    }

    /// Z_H(k) = [B_H(k), K_H(k)].
    pub fn z_h_at(&self, k: usize) -> Impedance {
        let ts = self.controller.ts_s;
        Impedance::new(self.b_h.value_at(k, ts), self.k_h.value_at(k, ts))
    }

    /// Fill `out` with the intent angles at samples k, k+1, … (the controller's preview
    /// convention when `out.len() == Np + 1`). Allocation-free.
    pub fn fill_previews(&self, k: usize, human: &mut [f64], automation: &mut [f64]) {
        for (i, v) in human.iter_mut().enumerate() {
            *v = self.human_intent_rad(self.t_at(k + i));
        }
        for (i, v) in automation.iter_mut().enumerate() {
            *v = self.automation_intent_rad(self.t_at(k + i));
        }
    }

    /// Everything a simulation needs to be well defined; `Controller::new` checks the config.
    pub fn validate(&self) -> Result<(), ScenarioError> {
        let bad = |message: String| ScenarioError::Invalid {
            name: self.name.clone(),
            message,
        };
        Controller::new(self.controller).map_err(|e| bad(e.to_string()))?;
        if self.steps == 0 || self.steps > MAX_STEPS {
            return Err(bad(format!("steps must be in 1..={MAX_STEPS}")));
        }
        let w = &self.wheel;
        let all_pos = [w.j_sw_kgm2, w.j_h_kgm2, w.j_a_kgm2]
            .iter()
            .all(|v| v.is_finite() && *v >= 0.0);
        if !(all_pos
            && w.j_eq() > 0.0
            && w.b_sw_nms_per_rad.is_finite()
            && w.b_sw_nms_per_rad >= 0.0)
        {
            return Err(bad(format!(
                "wheel parameters must be finite, >= 0, J_eq > 0: {w:?}"
            )));
        }
        self.human_intent
            .check()
            .map_err(|m| bad(format!("human_intent: {m}")))?;
        match &self.automation_intent {
            AutomationIntent::ScaledHuman { c } if !c.is_finite() => {
                return Err(bad(format!("automation_intent: c must be finite, got {c}")));
            }
            AutomationIntent::Own { intent } => {
                intent
                    .check()
                    .map_err(|m| bad(format!("automation_intent: {m}")))?;
            }
            AutomationIntent::ScaledHuman { .. } => {}
        }
        self.k_h.check().map_err(|m| bad(format!("k_h: {m}")))?;
        self.b_h.check().map_err(|m| bad(format!("b_h: {m}")))?;
        let z = self.z_a0;
        if !(z.is_finite() && z.b_nms_per_rad >= 0.0 && z.k_nm_per_rad >= 0.0) {
            return Err(bad(format!("z_a0 must be finite and >= 0, got {z:?}")));
        }
        for win in &self.windows {
            win.check()
                .map_err(|m| bad(format!("window `{}`: {m}", win.name)))?;
        }
        Ok(())
    }

    /// Set one named parameter (for sweeps); see [`PARAM_NAMES`]. The scenario is re-validated
    /// and left unchanged if the new value is rejected.
    pub fn set_param(&mut self, name: &str, value: f64) -> Result<(), ScenarioError> {
        let bad = |message: &str| ScenarioError::BadParam {
            name: name.to_string(),
            value,
            message: message.to_string(),
        };
        let as_count = || {
            if value.is_finite() && value >= 1.0 && value.fract() == 0.0 && value < 1e9 {
                Ok(value as usize)
            } else {
                Err(bad("must be a positive integer"))
            }
        };
        let mut next = self.clone();
        let c = &mut next.controller;
        match name {
            "eps" | "eps_nm" => c.eps_nm = value,
            "ts" | "ts_s" => c.ts_s = value,
            "np" => c.np = as_count()?,
            "lambda" => c.lambda = value,
            "alpha" => c.alpha = value,
            "beta" => c.beta = value,
            "steps" => next.steps = as_count()?,
            "b_a0" => next.z_a0.b_nms_per_rad = value,
            "k_a0" => next.z_a0.k_nm_per_rad = value,
            "z_max_b" | "z_max_k" => {
                let z = c.z_max.get_or_insert(Impedance::new(value, value));
                if name == "z_max_b" {
                    z.b_nms_per_rad = value;
                } else {
                    z.k_nm_per_rad = value;
                }
            }
            "c" => match &mut next.automation_intent {
                AutomationIntent::ScaledHuman { c } => *c = value,
                AutomationIntent::Own { .. } => {
                    return Err(bad("the automation intent is not c × human intent"));
                }
            },
            _ => return Err(ScenarioError::UnknownParam(name.to_string())),
        }
        next.validate().map_err(|e| bad(&e.to_string()))?;
        *self = next;
        Ok(())
    }

    /// Parse and validate a TOML scenario; errors read `source_name:line:col: key: message`.
    pub fn from_toml_str(text: &str, source_name: &str) -> Result<Scenario, ScenarioError> {
        toml_file::parse(text, source_name)
    }
}
