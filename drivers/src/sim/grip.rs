//! The grip-force sensor: produces the force that the calibration line maps to the simulated
//! human's K_H, plus seeded Gaussian noise, saturated to the sensor's range.

use rand::{RngExt, SeedableRng};
use rand_chacha::ChaCha8Rng;

use crate::calibration::GripCalibration;
use crate::error::ErrorType;
use crate::sim::config::GripConfig;
use crate::sim::error::SimError;
use crate::sim::fault::{Fault, FaultPlan};
use crate::traits::GripForce;

/// The grip-sensor handle of a [`SimRig`](crate::SimRig).
#[derive(Debug, Clone)]
pub struct SimGrip {
    calibration: GripCalibration,
    noise_std_n: f64,
    full_scale_n: f64,
    rng: ChaCha8Rng,
    faults: FaultPlan,
    tick: u64,
    /// The simulated human's stiffness the rig latched, N*m/rad.
    k_h_nm_per_rad: f64,
}

impl SimGrip {
    pub(crate) fn new(cfg: &GripConfig, seed: u64, faults: FaultPlan, k_h_nm_per_rad: f64) -> Self {
        Self {
            calibration: cfg.calibration,
            noise_std_n: cfg.noise_std_n,
            full_scale_n: cfg.full_scale_n,
            rng: ChaCha8Rng::seed_from_u64(seed),
            faults,
            tick: 0,
            k_h_nm_per_rad,
        }
    }

    /// Restarts the noise stream from `seed` (as a fresh sensor).
    pub(crate) fn reseed(&mut self, seed: u64) {
        self.rng = ChaCha8Rng::seed_from_u64(seed);
    }

    pub(crate) fn latch(&mut self, tick: u64, k_h_nm_per_rad: f64) {
        self.tick = tick;
        self.k_h_nm_per_rad = k_h_nm_per_rad;
    }

    /// The noise-free force for the current K_H, N (before saturation).
    pub fn true_force_n(&self) -> f64 {
        self.calibration.force_from_k_h(self.k_h_nm_per_rad)
    }

    /// The K_H ↔ force line the sensor reads through.
    pub fn calibration(&self) -> &GripCalibration {
        &self.calibration
    }

    /// One standard normal sample (Box-Muller; one draw pair per sample keeps the stream simple
    /// to reason about: reading i always uses draws 2i and 2i+1).
    fn standard_normal(&mut self) -> f64 {
        // 1 - U maps [0, 1) to (0, 1], so the log is finite.
        let u1 = 1.0 - self.rng.random::<f64>();
        let u2 = self.rng.random::<f64>();
        (-2.0 * u1.ln()).sqrt() * (std::f64::consts::TAU * u2).cos()
    }
}

impl ErrorType for SimGrip {
    type Error = SimError;
}

impl GripForce for SimGrip {
    fn read_n(&mut self) -> Result<f64, SimError> {
        if self.faults.is_active(Fault::GripOutOfRange, self.tick) {
            return Err(SimError::GripOutOfRange);
        }
        let noise = if self.noise_std_n > 0.0 {
            self.noise_std_n * self.standard_normal()
        } else {
            0.0
        };
        Ok((self.true_force_n() + noise).clamp(0.0, self.full_scale_n))
    }
}
