//! The rig's calibration file (written by `hsc-calibrate`, loaded by the hardware set): every
//! unit and scale between the device's raw numbers and the traits' SI values. The driver holds
//! no rig constants of its own.
//!
//! ```toml
//! [encoder]
//! counts_per_rev = 10000   # quadrature counts per steering-shaft revolution
//! direction = 1            # +1: counts grow with positive (counter-clockwise) steering
//! zero_count = 0           # raw count at the straight-ahead position
//! [motor]
//! wheel_pulley_teeth = 72
//! motor_pulley_teeth = 15
//! direction = 1            # +1: positive current turns the wheel positively
//! torque_constant_nm_per_a = 0.1
//! current_limit_a = 20.0
//! [grip]
//! adc_zero = 0.0           # ADC value with no grip
//! newtons_per_count = 0.05
//! adc_max = 65535          # at or above: saturated, read as out of range
//! [grip_k_h]               # optional: the fitted K_H = k0 + k1 F line
//! k0_nm_per_rad = 0.05
//! k1_nm_per_rad_per_n = 0.02
//! ```

use std::f64::consts::TAU;
use std::path::Path;

use serde::{Deserialize, Serialize};

use crate::calibration::GripCalibration;

/// Encoder scaling.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct EncoderCal {
    /// Quadrature counts per steering-shaft revolution.
    pub counts_per_rev: u32,
    /// +1: counts grow with positive (counter-clockwise) steering; -1: they shrink.
    pub direction: i8,
    /// Raw count at the straight-ahead position.
    pub zero_count: i64,
}

/// Motor and transmission.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct MotorCal {
    /// Teeth of the belt pulley on the steering shaft.
    pub wheel_pulley_teeth: u32,
    /// Teeth of the pulley on the motor (the ratio wheel/motor multiplies motor torque).
    pub motor_pulley_teeth: u32,
    /// +1: positive current turns the wheel positively; -1: negatively.
    pub direction: i8,
    /// Motor torque per amp, N·m/A (at the motor shaft).
    pub torque_constant_nm_per_a: f64,
    /// Largest current ever commanded, A (also sent to the device as its limit).
    pub current_limit_a: f64,
}

/// Grip-force ADC line F = (adc − adc_zero) · newtons_per_count.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct GripAdcCal {
    /// ADC value with no grip.
    pub adc_zero: f64,
    /// Force per ADC count, N.
    pub newtons_per_count: f64,
    /// At or above: saturated, read as out of range.
    pub adc_max: u16,
}

/// The whole file.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct HardwareCalibration {
    /// `[encoder]`.
    pub encoder: EncoderCal,
    /// `[motor]`.
    pub motor: MotorCal,
    /// `[grip]`.
    pub grip: GripAdcCal,
    /// `[grip_k_h]`, the fitted K_H = k0 + k1 F line, if calibrated.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub grip_k_h: Option<GripCalibration>,
}

/// A calibration file that cannot be used.
#[derive(Debug, thiserror::Error)]
pub enum CalibrationError {
    /// The file could not be read or written.
    #[error("{path}: {source}")]
    Io {
        /// The file.
        path: String,
        /// The OS error.
        source: std::io::Error,
    },
    /// The file is not valid TOML of this shape.
    #[error("{path}: {message}")]
    Parse {
        /// The file.
        path: String,
        /// The parser's complaint (with line and column).
        message: String,
    },
    /// A value that parses but cannot be used (counts per revolution outside 4..=2^24, a
    /// direction other than ±1, ...).
    #[error("calibration {field}: {problem}")]
    Invalid {
        /// The key (`encoder.direction`).
        field: &'static str,
        /// What is wrong with it.
        problem: String,
    },
}

impl HardwareCalibration {
    /// The paper rig's nominal values (10,000 counts, 72:15 belt, 0.1 N·m/A, 20 A): the starting
    /// point `hsc-calibrate` refines and the emulator's default device. Not used by the driver
    /// unless a file says so.
    pub fn nominal() -> Self {
        Self {
            encoder: EncoderCal {
                counts_per_rev: 10_000,
                direction: 1,
                zero_count: 0,
            },
            motor: MotorCal {
                wheel_pulley_teeth: 72,
                motor_pulley_teeth: 15,
                direction: 1,
                torque_constant_nm_per_a: 0.1,
                current_limit_a: 20.0,
            },
            grip: GripAdcCal {
                adc_zero: 0.0,
                newtons_per_count: 0.05,
                adc_max: u16::MAX,
            },
            grip_k_h: None,
        }
    }

    /// Parses and validates TOML text; `origin` names the file in errors.
    pub fn from_toml_str(text: &str, origin: &str) -> Result<Self, CalibrationError> {
        let cal: Self = toml::from_str(text).map_err(|e| CalibrationError::Parse {
            path: origin.to_owned(),
            message: e.to_string(),
        })?;
        cal.validate()?;
        Ok(cal)
    }

    /// Loads and validates a calibration file.
    pub fn load(path: &Path) -> Result<Self, CalibrationError> {
        let text = std::fs::read_to_string(path).map_err(|source| CalibrationError::Io {
            path: path.display().to_string(),
            source,
        })?;
        Self::from_toml_str(&text, &path.display().to_string())
    }

    /// The file text (parses back to an equal value).
    pub fn to_toml_string(&self) -> String {
        toml::to_string(self).unwrap_or_default()
    }

    /// Writes the file (through a temporary file and a rename, so a reader never sees half).
    pub fn save(&self, path: &Path) -> Result<(), CalibrationError> {
        self.validate()?;
        let io = |source| CalibrationError::Io {
            path: path.display().to_string(),
            source,
        };
        let tmp = path.with_extension("toml.tmp");
        std::fs::write(&tmp, self.to_toml_string()).map_err(io)?;
        std::fs::rename(&tmp, path).map_err(io)
    }

    /// Every field in range.
    pub fn validate(&self) -> Result<(), CalibrationError> {
        let bad = |field, problem: String| Err(CalibrationError::Invalid { field, problem });
        let e = &self.encoder;
        if !(4..=(1 << 24)).contains(&e.counts_per_rev) {
            return bad(
                "encoder.counts_per_rev",
                format!("must be 4..=2^24, got {}", e.counts_per_rev),
            );
        }
        for (field, d) in [
            ("encoder.direction", e.direction),
            ("motor.direction", self.motor.direction),
        ] {
            if d != 1 && d != -1 {
                return bad(field, format!("must be 1 or -1, got {d}"));
            }
        }
        let m = &self.motor;
        if m.wheel_pulley_teeth == 0 || m.motor_pulley_teeth == 0 {
            return bad("motor.*_pulley_teeth", "must be > 0".into());
        }
        for (field, v) in [
            ("motor.torque_constant_nm_per_a", m.torque_constant_nm_per_a),
            ("motor.current_limit_a", m.current_limit_a),
            ("grip.newtons_per_count", self.grip.newtons_per_count),
        ] {
            if !(v.is_finite() && v > 0.0) {
                return bad(field, format!("must be finite and > 0, got {v}"));
            }
        }
        if m.current_limit_a * 1000.0 > f64::from(i32::MAX) {
            return bad("motor.current_limit_a", "too large for the protocol".into());
        }
        if !self.grip.adc_zero.is_finite() {
            return bad("grip.adc_zero", "must be finite".into());
        }
        if let Some(k) = &self.grip_k_h
            && !k.is_valid()
        {
            return bad(
                "grip_k_h",
                "coefficients must be finite, slope non-zero".into(),
            );
        }
        Ok(())
    }

    /// Steering angle of an (unwrapped) raw count, rad.
    pub fn angle_rad(&self, raw_count: i64) -> f64 {
        let e = &self.encoder;
        f64::from(e.direction) * (raw_count - e.zero_count) as f64 * TAU
            / f64::from(e.counts_per_rev)
    }

    /// Counts relative to zero, in the positive steering direction.
    pub fn counts(&self, raw_count: i64) -> i64 {
        i64::from(self.encoder.direction) * (raw_count - self.encoder.zero_count)
    }

    /// Wheel torque per motor torque (72/15 = 4.8 on the paper's rig).
    pub fn belt_ratio(&self) -> f64 {
        f64::from(self.motor.wheel_pulley_teeth) / f64::from(self.motor.motor_pulley_teeth)
    }

    /// Largest wheel torque the current limit allows, N·m.
    pub fn wheel_torque_limit_nm(&self) -> f64 {
        self.motor.current_limit_a * self.motor.torque_constant_nm_per_a * self.belt_ratio()
    }

    /// Current set-point for a wheel torque, mA, clamped to the current limit.
    pub fn current_ma(&self, wheel_torque_nm: f64) -> i32 {
        let m = &self.motor;
        let amps = f64::from(m.direction) * wheel_torque_nm
            / self.belt_ratio()
            / m.torque_constant_nm_per_a;
        let amps = amps.clamp(-m.current_limit_a, m.current_limit_a);
        // In range by the clamp and validate(): the cast cannot saturate.
        (amps * 1000.0).round() as i32
    }

    /// Wheel torque a measured current produces, N·m.
    pub fn wheel_torque_nm(&self, current_ma: i32) -> f64 {
        let m = &self.motor;
        f64::from(m.direction)
            * f64::from(current_ma)
            * 1e-3
            * m.torque_constant_nm_per_a
            * self.belt_ratio()
    }

    /// Grip force of an ADC value, N; None when saturated.
    pub fn grip_n(&self, adc: u16) -> Option<f64> {
        if adc >= self.grip.adc_max {
            return None;
        }
        Some((f64::from(adc) - self.grip.adc_zero) * self.grip.newtons_per_count)
    }
}
