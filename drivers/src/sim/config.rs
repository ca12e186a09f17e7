//! Configuration of the simulated set. Every struct is serde with `deny_unknown_fields` and
//! field-level defaults, so the daemon can embed `SimConfig` in its own config file and a typo
//! is an error rather than a silently ignored key.

use hsc_control::Impedance;
use hsc_control::plant::WheelParams;
use serde::{Deserialize, Serialize};

use crate::calibration::GripCalibration;
use crate::sim::fault::FaultPlan;

/// The whole simulated rig.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimConfig {
    /// Wheel inertias and damping (the paper's by default).
    pub wheel: WheelParams,
    /// Largest RK4 step inside one `SimRig::step`, s. 1 ms matches the offline reproduction.
    pub substep_s: f64,
    /// Wheel angle at start, rad (the wheel starts at rest). The encoder reads 0 counts at 0 rad.
    pub initial_angle_rad: f64,
    /// Simulated human impedance Z_H = [B_H, K_H] until the first `set_human_target`.
    pub human: Impedance,
    /// The simulated encoder's resolution.
    pub encoder: EncoderConfig,
    /// The simulated motor and amplifier.
    pub motor: MotorConfig,
    /// The simulated grip sensor.
    pub grip: GripConfig,
    /// Seed of the grip-sensor noise (ChaCha8): the same seed gives the same run.
    pub seed: u64,
    /// Faults to inject.
    pub faults: FaultPlan,
}

impl Default for SimConfig {
    fn default() -> Self {
        Self {
            wheel: WheelParams::default(),
            substep_s: 1e-3,
            initial_angle_rad: 0.0,
            human: Impedance::new(0.01, 1.0),
            encoder: EncoderConfig::default(),
            motor: MotorConfig::default(),
            grip: GripConfig::default(),
            seed: 0,
            faults: FaultPlan::default(),
        }
    }
}

/// The steering-shaft encoder.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct EncoderConfig {
    /// Counts per wheel revolution (the rig's US Digital HB6M: 10000, quadrature-decoded).
    pub counts_per_rev: u32,
}

impl Default for EncoderConfig {
    fn default() -> Self {
        Self {
            counts_per_rev: 10_000,
        }
    }
}

/// The motor and its timing belt.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct MotorConfig {
    /// Teeth on the wheel pulley (72 on the rig).
    pub wheel_pulley_teeth: u32,
    /// Teeth on the motor pulley (15 on the rig): motor torque = wheel torque * 15 / 72.
    pub motor_pulley_teeth: u32,
    /// Torque limit on the motor shaft, N*m. 13.75 N*m is the paper's 66 N*m at the wheel.
    pub torque_limit_motor_nm: f64,
    /// Time constant of the first-order current (torque) lag, s; 0 means no lag.
    pub current_lag_tau_s: f64,
}

impl Default for MotorConfig {
    fn default() -> Self {
        Self {
            wheel_pulley_teeth: 72,
            motor_pulley_teeth: 15,
            torque_limit_motor_nm: 13.75,
            current_lag_tau_s: 0.0,
        }
    }
}

impl MotorConfig {
    /// Wheel torque per motor torque (72/15 = 4.8 on the rig).
    pub fn belt_ratio(&self) -> f64 {
        f64::from(self.wheel_pulley_teeth) / f64::from(self.motor_pulley_teeth)
    }
}

/// The grip-force sensor.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct GripConfig {
    /// The line the simulated force is generated from (F = (K_H - k0) / k1).
    pub calibration: GripCalibration,
    /// Standard deviation of the Gaussian sensor noise, N.
    pub noise_std_n: f64,
    /// Sensor full scale, N: readings saturate to [0, full_scale_n] like a real load cell.
    pub full_scale_n: f64,
}

impl Default for GripConfig {
    fn default() -> Self {
        Self {
            calibration: GripCalibration::default(),
            noise_std_n: 0.5,
            full_scale_n: 200.0,
        }
    }
}

/// A config value the simulation cannot run with.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("sim config: {field} {problem}")]
pub struct SimConfigError {
    /// The offending field.
    pub field: &'static str,
    /// What is wrong with it.
    pub problem: &'static str,
}

fn check(ok: bool, field: &'static str, problem: &'static str) -> Result<(), SimConfigError> {
    if ok {
        Ok(())
    } else {
        Err(SimConfigError { field, problem })
    }
}

fn positive(v: f64) -> bool {
    v.is_finite() && v > 0.0
}

fn non_negative(v: f64) -> bool {
    v.is_finite() && v >= 0.0
}

impl SimConfig {
    /// Rejects values that would make the simulation meaningless or non-finite.
    pub fn validate(&self) -> Result<(), SimConfigError> {
        let w = &self.wheel;
        check(positive(w.j_sw_kgm2), "wheel.j_sw_kgm2", "must be > 0")?;
        check(non_negative(w.j_h_kgm2), "wheel.j_h_kgm2", "must be >= 0")?;
        check(non_negative(w.j_a_kgm2), "wheel.j_a_kgm2", "must be >= 0")?;
        check(
            non_negative(w.b_sw_nms_per_rad),
            "wheel.b_sw_nms_per_rad",
            "must be >= 0",
        )?;
        check(positive(self.substep_s), "substep_s", "must be > 0")?;
        check(
            self.initial_angle_rad.is_finite(),
            "initial_angle_rad",
            "must be finite",
        )?;
        check(
            non_negative(self.human.b_nms_per_rad) && non_negative(self.human.k_nm_per_rad),
            "human",
            "impedance must be finite and >= 0",
        )?;
        check(
            self.encoder.counts_per_rev > 0,
            "encoder.counts_per_rev",
            "must be > 0",
        )?;
        let m = &self.motor;
        check(
            m.wheel_pulley_teeth > 0 && m.motor_pulley_teeth > 0,
            "motor pulley teeth",
            "must be > 0",
        )?;
        check(
            positive(m.torque_limit_motor_nm),
            "motor.torque_limit_motor_nm",
            "must be > 0",
        )?;
        check(
            non_negative(m.current_lag_tau_s),
            "motor.current_lag_tau_s",
            "must be >= 0",
        )?;
        let g = &self.grip;
        check(
            g.calibration.is_valid(),
            "grip.calibration",
            "must be finite with k1 != 0",
        )?;
        check(
            non_negative(g.noise_std_n),
            "grip.noise_std_n",
            "must be >= 0",
        )?;
        check(positive(g.full_scale_n), "grip.full_scale_n", "must be > 0")?;
        Ok(())
    }
}
