//! The motor behind the rig's timing belt.
//!
//! The command is a wheel torque. The motor is asked for `wheel / ratio` (ratio = 72/15), which
//! is clamped to the motor-side torque limit; the motor torque then follows the command through
//! an optional first-order current lag, `m(t) = c + (m0 - c) exp(-t / tau)`, evaluated exactly
//! at every RK4 stage so the lag is not an integration error. The wheel feels `m * ratio`.

use crate::error::ErrorType;
use crate::sim::config::MotorConfig;
use crate::sim::error::SimError;
use crate::sim::fault::{Fault, FaultPlan};
use crate::traits::Motor;

/// The motor handle of a [`SimRig`](crate::SimRig). Starts disabled.
#[derive(Debug, Clone)]
pub struct SimMotor {
    ratio: f64,
    limit_motor_nm: f64,
    lag_tau_s: f64,
    faults: FaultPlan,
    enabled: bool,
    faulted: bool,
    /// Last requested wheel torque, before the transmission and the limit (telemetry).
    requested_wheel_nm: f64,
    /// Motor torque command after the limit, the lag's input.
    command_motor_nm: f64,
    /// Motor torque now, the lag's state.
    motor_nm: f64,
}

impl SimMotor {
    pub(crate) fn new(cfg: &MotorConfig, faults: FaultPlan) -> Self {
        let mut m = Self {
            ratio: cfg.belt_ratio(),
            limit_motor_nm: cfg.torque_limit_motor_nm,
            lag_tau_s: cfg.current_lag_tau_s,
            faults,
            enabled: false,
            faulted: false,
            requested_wheel_nm: 0.0,
            command_motor_nm: 0.0,
            motor_nm: 0.0,
        };
        m.latch(0);
        m
    }

    /// Applies the fault plan at `tick` (called by the rig after every step). A trip cuts the
    /// output and disables the amplifier, as a real drive latches its fault.
    pub(crate) fn latch(&mut self, tick: u64) {
        let faulted = self.faults.is_active(Fault::MotorFault, tick);
        if faulted && !self.faulted {
            self.cut();
        }
        self.faulted = faulted;
    }

    /// The current lag back at 0 (no torque in flight); enabled or not stays as it was.
    pub(crate) fn reset_lag(&mut self) {
        self.requested_wheel_nm = 0.0;
        self.command_motor_nm = 0.0;
        self.motor_nm = 0.0;
    }

    fn cut(&mut self) {
        self.enabled = false;
        self.command_motor_nm = 0.0;
        self.motor_nm = 0.0;
    }

    /// Wheel torque `t_s` seconds into the coming substep, N*m.
    pub(crate) fn wheel_torque_at(&self, t_s: f64) -> f64 {
        self.motor_torque_at(t_s) * self.ratio
    }

    fn motor_torque_at(&self, t_s: f64) -> f64 {
        if self.lag_tau_s > 0.0 {
            let c = self.command_motor_nm;
            c + (self.motor_nm - c) * (-t_s / self.lag_tau_s).exp()
        } else {
            self.command_motor_nm
        }
    }

    /// Advances the current lag over a substep of `h_s`.
    pub(crate) fn advance(&mut self, h_s: f64) {
        self.motor_nm = self.motor_torque_at(h_s);
    }

    /// Whether the simulated amplifier is enabled (a disabled motor produces no torque).
    pub fn is_enabled(&self) -> bool {
        self.enabled
    }

    /// Whether the injected amplifier fault is active now.
    pub fn is_faulted(&self) -> bool {
        self.faulted
    }

    /// Wheel torque last asked for, N*m (before belt and limit).
    pub fn requested_wheel_torque_nm(&self) -> f64 {
        self.requested_wheel_nm
    }

    /// Motor-shaft torque command after the limit, N*m.
    pub fn commanded_motor_torque_nm(&self) -> f64 {
        self.command_motor_nm
    }

    /// Motor-shaft torque now (after the lag), N*m.
    pub fn motor_torque_nm(&self) -> f64 {
        self.motor_nm
    }

    /// Torque the motor puts on the wheel now, N*m.
    pub fn applied_wheel_torque_nm(&self) -> f64 {
        self.motor_nm * self.ratio
    }

    /// Whether the last command hit the motor-side torque limit.
    pub fn is_limited(&self) -> bool {
        self.enabled && (self.requested_wheel_nm / self.ratio).abs() > self.limit_motor_nm
    }

    /// Wheel torque per motor torque.
    pub fn belt_ratio(&self) -> f64 {
        self.ratio
    }
}

impl ErrorType for SimMotor {
    type Error = SimError;
}

impl Motor for SimMotor {
    fn set_torque_nm(&mut self, wheel_torque_nm: f64) -> Result<(), SimError> {
        if !wheel_torque_nm.is_finite() {
            return Err(SimError::NonFiniteTorque(wheel_torque_nm));
        }
        if self.faulted {
            return Err(SimError::MotorFault);
        }
        self.requested_wheel_nm = wheel_torque_nm;
        // A disabled amplifier drives no current: the command is dropped, not stored, so that
        // enabling never jumps to a stale torque.
        if self.enabled {
            self.command_motor_nm =
                (wheel_torque_nm / self.ratio).clamp(-self.limit_motor_nm, self.limit_motor_nm);
            if self.lag_tau_s == 0.0 {
                // No lag: the current follows the command at once.
                self.motor_nm = self.command_motor_nm;
            }
        }
        Ok(())
    }

    fn enable(&mut self) -> Result<(), SimError> {
        if self.faulted {
            return Err(SimError::MotorFault);
        }
        if !self.enabled {
            self.enabled = true;
            self.command_motor_nm = 0.0;
            self.motor_nm = 0.0;
        }
        Ok(())
    }

    fn disable(&mut self) -> Result<(), SimError> {
        self.cut();
        Ok(())
    }
}
