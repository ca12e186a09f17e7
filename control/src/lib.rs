//! The paper's impedance-modulation controller, wheel plant and metrics (pure).
//!
//! Everything here is deterministic and free of I/O and clock reads: time is passed in.
//!
//! Module map:
//! - [`plant`]: the steering-wheel model and its RK4 integrator (spec §1).
//! - [`impedance`]: `Impedance` Z = [B, K] and the discretised impedance dynamics (spec §2).
//! - [`regressor`]: Theta(j) from sampled intents (spec §3).
//! - [`prediction`]: the prediction matrices F, G, Theta_bar and the paper's Phi/Psi/Omega form.
//! - [`controller`]: the controller step of spec §4 (`Controller`, solvers, diagnostics).
//! - `horizon`, `clamp`, `bounded`, `linalg` (private): the step's data, the two solvers and the
//!   allocation-free banded Cholesky they share.
//! - [`scenario`]: intent functions, impedance profiles, the paper's 12 runs, TOML scenarios.
//! - [`sim`]: the offline simulator (spec §5 order, RK4 with 1 ms substeps).
//! - [`metrics`](mod@metrics): torques, authority share, means and RMS over named windows.
//! - [`located`]: [`located::Located`], the one `file:line:col: key: message` error of the
//!   workspace's TOML readers.

#![warn(missing_docs)]

mod bounded;
mod clamp;
pub mod controller;
mod horizon;
pub mod impedance;
mod linalg;
pub mod located;
pub mod metrics;
pub mod plant;
pub mod prediction;
pub mod regressor;
pub mod scenario;
pub mod sim;

pub use clamp::stacked_system;
pub use controller::{
    Condition, ConfigError, Controller, ControllerConfig, Solver, StepError, StepOutput,
    UnknownName,
};
pub use horizon::{CostTerms, SignRule};
pub use impedance::{Impedance, ImpedanceDynamics};
pub use metrics::{Metrics, Stats, Window, WindowMetrics, metrics};
pub use scenario::{Scenario, ScenarioError, paper_run, paper_run_or_alias, paper_runs};
pub use sim::{Sample, SimError, SimOptions, SimResult, simulate};
