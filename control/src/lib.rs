//! The paper's impedance-modulation controller, wheel plant and metrics (pure).
//!
//! Module map:
//! - [`plant`]: the steering-wheel model and its RK4 integrator (spec §1).
//! - [`impedance`]: `Impedance` Z = [B, K] and the discretised impedance dynamics (spec §2).

pub mod impedance;
pub mod plant;

pub use impedance::{Impedance, ImpedanceDynamics};
