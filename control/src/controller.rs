//! The controller step of spec §4 as a reusable, allocation-free type.
//!
//! Configure once with [`ControllerConfig`]; [`Controller::new`] preallocates every matrix and
//! workspace; [`Controller::step`] then never touches the allocator (proved by
//! `tests/it/alloc_free.rs`). Solver time is the caller's business: nothing here reads a clock.

use nalgebra::DVector;
use serde::{Deserialize, Serialize};
use thiserror::Error;

use crate::bounded::BoundedSolver;
use crate::clamp::ClampSolver;
use crate::horizon::{CostTerms, Horizon, SignRule};
use crate::{Impedance, ImpedanceDynamics};

/// Largest horizon accepted (the workspaces are dense 3Np × 3Np matrices).
pub const MAX_NP: usize = 1000;

/// Which solver computes Z_A(k+1).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Solver {
    /// The paper's modified least squares: hinge active set, then clamp z = max(z, 0).
    #[default]
    Clamp,
    /// The exact optimum of the same objective with 0 ≤ Z_A ≤ Z_max (needs `z_max`).
    Bounded,
}

/// Adaptive (the paper's controller) or fixed automation impedance (the baseline of Fig 6).
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Condition {
    /// Z_A(k+1) from [`Controller::step`].
    #[default]
    Adaptive,
    /// Z_A(k+1) = Z_A(k) for every k: the impedance stays at its initial value Z_A(0).
    Fixed,
}

/// A name that is not one of a vocabulary's spellings (`"clamp"`, `"fixed"`, ...).
#[derive(Debug, Clone, PartialEq, Eq, Error)]
#[error("unknown {what} `{given}` (expected {expected})")]
pub struct UnknownName {
    /// What was being named ("solver", "condition").
    pub what: &'static str,
    /// The text given.
    pub given: String,
    /// The spellings accepted, for the message.
    pub expected: &'static str,
}

impl Solver {
    /// Every solver, in documentation order.
    pub const ALL: [Solver; 2] = [Solver::Clamp, Solver::Bounded];

    /// The spelling used in TOML files, on the command line and in results (`clamp`, `bounded`).
    pub const fn name(self) -> &'static str {
        match self {
            Solver::Clamp => "clamp",
            Solver::Bounded => "bounded",
        }
    }
}

impl std::fmt::Display for Solver {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Solver {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Solver::ALL
            .into_iter()
            .find(|v| v.name() == s)
            .ok_or_else(|| UnknownName {
                what: "solver",
                given: s.to_owned(),
                expected: "clamp or bounded",
            })
    }
}

impl Condition {
    /// Both conditions, in documentation order.
    pub const ALL: [Condition; 2] = [Condition::Adaptive, Condition::Fixed];

    /// The spelling used in TOML files, on the command line and in results (`adaptive`, `fixed`).
    pub const fn name(self) -> &'static str {
        match self {
            Condition::Adaptive => "adaptive",
            Condition::Fixed => "fixed",
        }
    }
}

impl std::fmt::Display for Condition {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for Condition {
    type Err = UnknownName;
    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Condition::ALL
            .into_iter()
            .find(|v| v.name() == s)
            .ok_or_else(|| UnknownName {
                what: "condition",
                given: s.to_owned(),
                expected: "adaptive or fixed",
            })
    }
}

impl Condition {
    /// Z_A(k+1) under this condition, given Z_A(k) and (adaptive only) the controller's answer.
    pub fn next(self, z_a: Impedance, adaptive_answer: impl FnOnce() -> Impedance) -> Impedance {
        match self {
            Condition::Adaptive => adaptive_answer(),
            Condition::Fixed => z_a,
        }
    }
}

/// Everything a [`Controller`] is built from (spec §5 for the paper's values, the
/// [`Default`]); checked by [`Controller::new`].
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ControllerConfig {
    /// Controller period Ts.
    pub ts_s: f64,
    /// Prediction horizon Np (samples).
    pub np: usize,
    /// Safety floor eps: the minimum total torque along the human's direction.
    pub eps_nm: f64,
    /// Tie-break weight on ||z_n - z_{n-1}||²; must be > 0 (it gives M full column rank).
    pub lambda: f64,
    /// Impedance dynamics Zdot = alpha Z + beta Gamma (only the Gamma diagnostic uses them).
    pub alpha: f64,
    /// Gain on Gamma in the impedance dynamics (see `alpha`).
    pub beta: f64,
    /// Which solver computes Z_A(k+1).
    pub solver: Solver,
    /// Upper bounds for `Bounded` (required there, and for the bounded side of `compare_solvers`).
    pub z_max: Option<Impedance>,
    /// Cap on the hinge active-set loop of `clamp` (spec: 20).
    pub max_active_set_iterations: usize,
    /// Cap on the primal active-set iterations of `bounded`.
    pub max_bounded_iterations: usize,
    /// Also run the other solver every step and report its cost and first block.
    pub compare_solvers: bool,
    /// Direction of the safety floor when the human's torque is exactly 0 (spec: +1).
    pub sign_rule: SignRule,
}

impl Default for ControllerConfig {
    /// The paper's values (spec §5).
    fn default() -> Self {
        Self {
            ts_s: 0.1,
            np: 20,
            eps_nm: 0.1,
            lambda: 1e-6,
            alpha: 1.0,
            beta: 1.0,
            solver: Solver::Clamp,
            z_max: None,
            max_active_set_iterations: 20,
            max_bounded_iterations: 500,
            compare_solvers: false,
            sign_rule: SignRule::HumanTorque,
        }
    }
}

/// Why [`Controller::new`] refused a [`ControllerConfig`]; each variant names the field.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum ConfigError {
    /// `ts_s` is not finite and positive (the value given).
    #[error("ts_s must be finite and > 0, got {0}")]
    Ts(f64),
    /// `np` is 0 or above [`MAX_NP`].
    #[error("np must be in 1..={MAX_NP}")]
    Np,
    /// `eps_nm` is not finite and non-negative (the value given).
    #[error("eps_nm must be finite and >= 0, got {0}")]
    Eps(f64),
    /// `lambda` is not finite and positive (the value given): without it M loses full rank.
    #[error("lambda must be finite and > 0, got {0}")]
    Lambda(f64),
    /// The backward-Euler discretisation of `alpha`, `beta` at `ts_s` is unusable: 1 - Ts·alpha
    /// is 0, or b~ is 0 or not finite (b~ = 0 would make Gamma undefined).
    #[error("alpha = {alpha}, beta = {beta} with ts = {ts_s} give no usable discretisation")]
    Dynamics {
        /// The config's `alpha`.
        alpha: f64,
        /// The config's `beta`.
        beta: f64,
        /// The config's `ts_s`.
        ts_s: f64,
    },
    /// `solver = bounded` without `z_max`.
    #[error("the bounded solver needs z_max (without it the optimum is unbounded)")]
    BoundedNeedsZMax,
    /// `z_max` has an entry that is not finite and positive (the value given).
    #[error("z_max must be finite and > 0 in both entries, got {0:?}")]
    ZMax(Impedance),
    /// An iteration cap is 0.
    #[error("max_active_set_iterations and max_bounded_iterations must be >= 1")]
    Iterations,
}

/// Why one [`Controller::step`] produced no Z_A(k+1); the controller stays usable.
#[derive(Debug, Clone, PartialEq, Error)]
pub enum StepError {
    /// A preview does not hold exactly Np + 1 samples.
    #[error(
        "previews must hold Np + 1 = {expected} samples (k ..= k+Np); got human {human}, automation {automation}"
    )]
    PreviewLength {
        /// Np + 1.
        expected: usize,
        /// Samples in the human's preview.
        human: usize,
        /// Samples in the automation's preview.
        automation: usize,
    },
    /// An input is NaN or infinite (names which one).
    #[error("non-finite input: {0}")]
    NonFinite(&'static str),
    /// The Cholesky factorisation failed: the inputs are so ill-scaled that the normal
    /// equations lost positive definiteness numerically.
    #[error("normal equations not positive definite at pivot {pivot} (ill-scaled inputs)")]
    Numerical {
        /// The pivot where the factorisation failed.
        pivot: usize,
    },
}

impl From<crate::linalg::NotPositiveDefinite> for StepError {
    fn from(e: crate::linalg::NotPositiveDefinite) -> Self {
        StepError::Numerical { pivot: e.pivot }
    }
}

/// Everything one step produced.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct StepOutput {
    /// Z_A(k+1): the first horizon block of the selected solver.
    pub z_a_next: Impedance,
    /// Diagnostic Gamma_A(k+1) = (Z_A(k+1) - a~ Z_A(k)) / b~.
    pub gamma: Impedance,
    /// J at the selected solver's horizon vector (after the clamp for `clamp`).
    pub cost: CostTerms,
    /// `clamp`: horizon steps in the hinge active set of the final solve.
    /// `bounded`: variables (impedances and slacks) held at a bound.
    pub active_set_size: usize,
    /// Least-squares solves (`clamp`) or active-set iterations (`bounded`).
    pub iterations: usize,
    /// `clamp`: first block before the clamp; `bounded`: equal to `z_a_next`.
    pub unconstrained_first_block: Impedance,
    /// False when the iteration cap stopped the solver before it settled.
    pub converged: bool,
    /// Total J of the other solver: always for `Bounded` (clamp is its warm start), with
    /// `compare_solvers` for `Clamp` (None there without `z_max`).
    pub alt_solver_cost: Option<f64>,
    /// The other solver's Z_A(k+1), under the same conditions.
    pub alt_z_a_next: Option<Impedance>,
}

/// The adaptive impedance-modulation controller.
///
/// # Preview convention
/// `th_h_preview` and `th_a_preview` each hold exactly **Np + 1** intent angles, at samples
/// **k, k+1, …, k+Np** (index 0 is sample k, the current one). The regressor
/// Theta(k+n) = [(th(k+n) - th(k+n-1))/Ts, th(k+n)] for n = 1..Np needs exactly these. Z_H is
/// held at `z_h` over the whole horizon; the wheel state is not an input. The returned
/// Z_A(k+1) is meant to act from t_{k+1} (one sample of computation delay).
#[derive(Debug, Clone)]
pub struct Controller {
    cfg: ControllerConfig,
    dynamics: ImpedanceDynamics,
    horizon: Horizon,
    clamp: ClampSolver,
    bounded: Option<BoundedSolver>,
}

impl Controller {
    /// Checks `cfg` and preallocates every matrix and workspace for its horizon, so that
    /// [`Controller::step`] never allocates.
    pub fn new(cfg: ControllerConfig) -> Result<Self, ConfigError> {
        if !(cfg.ts_s.is_finite() && cfg.ts_s > 0.0) {
            return Err(ConfigError::Ts(cfg.ts_s));
        }
        if cfg.np == 0 || cfg.np > MAX_NP {
            return Err(ConfigError::Np);
        }
        if !(cfg.eps_nm.is_finite() && cfg.eps_nm >= 0.0) {
            return Err(ConfigError::Eps(cfg.eps_nm));
        }
        if !(cfg.lambda.is_finite() && cfg.lambda > 0.0) {
            return Err(ConfigError::Lambda(cfg.lambda));
        }
        if cfg.max_active_set_iterations == 0 || cfg.max_bounded_iterations == 0 {
            return Err(ConfigError::Iterations);
        }
        let dynamics =
            ImpedanceDynamics::new(cfg.ts_s, cfg.alpha, cfg.beta).ok_or(ConfigError::Dynamics {
                alpha: cfg.alpha,
                beta: cfg.beta,
                ts_s: cfg.ts_s,
            })?;
        if let Some(z) = cfg.z_max {
            let ok = |v: f64| v.is_finite() && v > 0.0;
            if !(ok(z.b_nms_per_rad) && ok(z.k_nm_per_rad)) {
                return Err(ConfigError::ZMax(z));
            }
        }
        if cfg.solver == Solver::Bounded && cfg.z_max.is_none() {
            return Err(ConfigError::BoundedNeedsZMax);
        }
        let needs_bounded = cfg.solver == Solver::Bounded || cfg.compare_solvers;
        let bounded = match (needs_bounded, cfg.z_max) {
            (true, Some(z_max)) => Some(BoundedSolver::new(
                cfg.np,
                z_max,
                cfg.max_bounded_iterations,
            )),
            _ => None,
        };
        Ok(Self {
            cfg,
            dynamics,
            horizon: Horizon {
                sign_rule: cfg.sign_rule,
                ..Horizon::new(cfg.np, cfg.eps_nm, cfg.lambda)
            },
            clamp: ClampSolver::new(cfg.np, cfg.max_active_set_iterations),
            bounded,
        })
    }

    /// The config it was built from.
    pub fn config(&self) -> &ControllerConfig {
        &self.cfg
    }

    /// The discretised impedance dynamics of the config's `alpha`, `beta`, `ts_s`.
    pub fn dynamics(&self) -> ImpedanceDynamics {
        self.dynamics
    }

    /// Samples each preview must hold: Np + 1 (k ..= k+Np).
    pub fn preview_len(&self) -> usize {
        self.cfg.np + 1
    }

    /// One controller step at sample k: Z_A(k), Z_H(k) and previews at samples k..=k+Np
    /// (see the type's docs) give Z_A(k+1) and diagnostics. Allocation-free.
    pub fn step(
        &mut self,
        z_a: Impedance,
        z_h: Impedance,
        th_h_preview: &[f64],
        th_a_preview: &[f64],
    ) -> Result<StepOutput, StepError> {
        let expected = self.preview_len();
        if th_h_preview.len() != expected || th_a_preview.len() != expected {
            return Err(StepError::PreviewLength {
                expected,
                human: th_h_preview.len(),
                automation: th_a_preview.len(),
            });
        }
        if !z_a.is_finite() {
            return Err(StepError::NonFinite("z_a"));
        }
        if !z_h.is_finite() {
            return Err(StepError::NonFinite("z_h"));
        }
        if !th_h_preview.iter().all(|v| v.is_finite()) {
            return Err(StepError::NonFinite("th_h_preview"));
        }
        if !th_a_preview.iter().all(|v| v.is_finite()) {
            return Err(StepError::NonFinite("th_a_preview"));
        }
        self.horizon
            .fill(self.cfg.ts_s, z_a, z_h, th_h_preview, th_a_preview);

        // The clamp solution is always computed: it is the default answer and the bounded
        // solver's warm start.
        let clamp = self.clamp.solve(&self.horizon)?;
        let clamp_cost = self.horizon.cost(&self.clamp.z);
        let clamp_first = first_block(&self.clamp.z);

        let bounded = match self.bounded.as_mut() {
            Some(b) => {
                let report = b.solve(&self.horizon, &self.clamp.z)?;
                Some((report, self.horizon.cost(&b.z), first_block(&b.z)))
            }
            None => None,
        };

        let out = match (self.cfg.solver, bounded) {
            (Solver::Bounded, Some((report, cost, first))) => StepOutput {
                z_a_next: first,
                gamma: self.dynamics.gamma(z_a, first),
                cost,
                active_set_size: report.active_bounds,
                iterations: report.iterations,
                unconstrained_first_block: first,
                converged: report.converged,
                // The clamp answer is the warm start, so `bounded` always reports it beside its
                // own (spec: bounded is reported side by side with clamp).
                alt_solver_cost: Some(clamp_cost.total),
                alt_z_a_next: Some(clamp_first),
            },
            _ => StepOutput {
                z_a_next: clamp_first,
                gamma: self.dynamics.gamma(z_a, clamp_first),
                cost: clamp_cost,
                active_set_size: clamp.active_set_size,
                iterations: clamp.iterations,
                unconstrained_first_block: Impedance::new(
                    clamp.unconstrained_first[0],
                    clamp.unconstrained_first[1],
                ),
                converged: clamp.converged,
                alt_solver_cost: bounded.map(|(_, c, _)| c.total),
                alt_z_a_next: bounded.map(|(_, _, f)| f),
            },
        };
        Ok(out)
    }
}

fn first_block(z: &DVector<f64>) -> Impedance {
    Impedance::new(z[0], z[1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_through_text_and_serde() {
        for s in Solver::ALL {
            assert_eq!(s.name().parse::<Solver>(), Ok(s));
            assert_eq!(s.to_string(), s.name());
            let toml = toml::to_string(&std::collections::BTreeMap::from([("v", s)]));
            assert_eq!(
                toml.ok().as_deref(),
                Some(format!("v = \"{}\"\n", s.name()).as_str())
            );
        }
        for c in Condition::ALL {
            assert_eq!(c.name().parse::<Condition>(), Ok(c));
            assert_eq!(c.to_string(), c.name());
        }
        let e = "Clamp".parse::<Solver>().unwrap_err().to_string();
        assert_eq!(e, "unknown solver `Clamp` (expected clamp or bounded)");
        let e = "adapt".parse::<Condition>().unwrap_err().to_string();
        assert_eq!(e, "unknown condition `adapt` (expected adaptive or fixed)");
    }

    #[test]
    fn bad_configs_are_rejected() {
        let d = ControllerConfig::default();
        let bad = |c: ControllerConfig| Controller::new(c).unwrap_err();
        assert_eq!(
            bad(ControllerConfig { ts_s: 0.0, ..d }),
            ConfigError::Ts(0.0)
        );
        assert_eq!(bad(ControllerConfig { np: 0, ..d }), ConfigError::Np);
        assert_eq!(
            bad(ControllerConfig {
                np: MAX_NP + 1,
                ..d
            }),
            ConfigError::Np
        );
        assert_eq!(
            bad(ControllerConfig { eps_nm: -1.0, ..d }),
            ConfigError::Eps(-1.0)
        );
        assert!(matches!(
            bad(ControllerConfig {
                eps_nm: f64::NAN,
                ..d
            }),
            ConfigError::Eps(_)
        ));
        assert_eq!(
            bad(ControllerConfig { lambda: 0.0, ..d }),
            ConfigError::Lambda(0.0)
        );
        assert!(matches!(
            bad(ControllerConfig { alpha: 10.0, ..d }),
            ConfigError::Dynamics { .. }
        ));
        assert_eq!(
            bad(ControllerConfig {
                solver: Solver::Bounded,
                ..d
            }),
            ConfigError::BoundedNeedsZMax
        );
        let z = Impedance::new(0.0, 1.0);
        assert_eq!(
            bad(ControllerConfig {
                z_max: Some(z),
                ..d
            }),
            ConfigError::ZMax(z)
        );
        assert_eq!(
            bad(ControllerConfig {
                max_active_set_iterations: 0,
                ..d
            }),
            ConfigError::Iterations
        );
    }

    #[test]
    fn step_rejects_bad_inputs() {
        let mut c = Controller::new(ControllerConfig {
            np: 3,
            ..ControllerConfig::default()
        })
        .unwrap();
        assert_eq!(c.preview_len(), 4);
        let ok = [0.0, 0.1, 0.2, 0.3];
        let z = Impedance::new(0.01, 1.0);
        assert_eq!(
            c.step(z, z, &ok[..3], &ok),
            Err(StepError::PreviewLength {
                expected: 4,
                human: 3,
                automation: 4
            })
        );
        let nan = [0.0, f64::NAN, 0.2, 0.3];
        assert_eq!(
            c.step(z, z, &ok, &nan),
            Err(StepError::NonFinite("th_a_preview"))
        );
        assert_eq!(
            c.step(Impedance::new(f64::INFINITY, 0.0), z, &ok, &ok),
            Err(StepError::NonFinite("z_a"))
        );
        assert!(c.step(z, z, &ok, &ok).is_ok());
    }

    #[test]
    fn conditions() {
        let z = Impedance::new(0.01, 1.0);
        assert_eq!(Condition::Fixed.next(z, Impedance::default), z);
        assert_eq!(
            Condition::Adaptive.next(z, || Impedance::new(2.0, 3.0)),
            Impedance::new(2.0, 3.0)
        );
    }

    #[test]
    fn gamma_diagnostic_matches_dynamics() {
        let mut c = Controller::new(ControllerConfig::default()).unwrap();
        let th: Vec<f64> = (0..=20).map(|j| 0.3 * (j as f64 * 0.05).sin()).collect();
        let z = Impedance::new(0.01, 1.0);
        let out = c.step(z, z, &th, &th).unwrap();
        let back = c.dynamics().advance(z, out.gamma);
        assert!((back.b_nms_per_rad - out.z_a_next.b_nms_per_rad).abs() < 1e-12);
        assert!((back.k_nm_per_rad - out.z_a_next.k_nm_per_rad).abs() < 1e-12);
    }
}
