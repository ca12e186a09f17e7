//! The steering-shaft encoder: an ideal incremental encoder quantising the shaft angle.
//!
//! Counts are `round(angle / (2 pi) * counts_per_rev)`: rounding (rather than flooring at the
//! edges) gives zero-mean quantisation error, reads exactly 0 at the zero angle, is symmetric in
//! sign, and does not flip to the count below when an exact multiple of the count width carries
//! floating-point noise.

use std::f64::consts::TAU;

use crate::error::ErrorType;
use crate::sim::config::EncoderConfig;
use crate::sim::error::SimError;
use crate::sim::fault::{Fault, FaultPlan};
use crate::traits::{Encoder, EncoderReading};

/// The encoder handle of a [`SimRig`](crate::SimRig).
#[derive(Debug, Clone)]
pub struct SimEncoder {
    counts_per_rev: u32,
    faults: FaultPlan,
    /// Shaft angle the rig latched at the current tick.
    shaft_angle_rad: f64,
    tick: u64,
    /// Counts frozen at the first tick of an active stuck window.
    stuck_counts: Option<i64>,
}

impl SimEncoder {
    pub(crate) fn new(cfg: &EncoderConfig, faults: FaultPlan, shaft_angle_rad: f64) -> Self {
        let mut enc = Self {
            counts_per_rev: cfg.counts_per_rev,
            faults,
            shaft_angle_rad,
            tick: 0,
            stuck_counts: None,
        };
        enc.latch(0, shaft_angle_rad);
        enc
    }

    /// Samples the shaft at `tick` (called by the rig after every step).
    pub(crate) fn latch(&mut self, tick: u64, shaft_angle_rad: f64) {
        self.tick = tick;
        self.shaft_angle_rad = shaft_angle_rad;
        if self.faults.is_active(Fault::EncoderStuck, tick) {
            if self.stuck_counts.is_none() {
                self.stuck_counts = Some(self.counts_at(shaft_angle_rad));
            }
        } else {
            self.stuck_counts = None;
        }
    }

    /// Counts an ideal encoder shows at `angle_rad` (saturating for absurd angles).
    pub fn counts_at(&self, angle_rad: f64) -> i64 {
        (angle_rad / TAU * f64::from(self.counts_per_rev)).round() as i64
    }

    /// The angle `counts` stand for, rad.
    pub fn angle_of(&self, counts: i64) -> f64 {
        counts as f64 * TAU / f64::from(self.counts_per_rev)
    }

    /// Angle of one count, rad.
    pub fn resolution_rad(&self) -> f64 {
        TAU / f64::from(self.counts_per_rev)
    }
}

impl ErrorType for SimEncoder {
    type Error = SimError;
}

impl Encoder for SimEncoder {
    fn read(&mut self) -> Result<EncoderReading, SimError> {
        if self.faults.is_active(Fault::EncoderDropout, self.tick) {
            return Err(SimError::EncoderDropout);
        }
        if !self.shaft_angle_rad.is_finite() {
            return Err(SimError::NonFinitePlant);
        }
        let counts = self
            .stuck_counts
            .unwrap_or_else(|| self.counts_at(self.shaft_angle_rad));
        Ok(EncoderReading {
            counts,
            angle_rad: self.angle_of(counts),
        })
    }
}
