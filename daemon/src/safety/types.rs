//! What goes into and comes out of one safety-stage tick.

use super::flags::LimiterFlags;
use crate::fault::{FaultKind, FaultSet};
use hsc_control::Impedance;

/// One tick's inputs. Every float must be finite, except that ages may be `+inf` (never
/// received). The loop passes finite placeholders (e.g. zeros) for values it does not have yet.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyInput {
    /// Tick time, s (monotonic, never decreasing).
    pub now_s: f64,
    /// Time since the previous tick, s, in (0, MAX_DT_S].
    pub dt_s: f64,
    /// The state-machine state this tick (after this tick's events) lets the motor produce
    /// torque (Armed, Running): `DaemonState::torque_enabled`.
    pub torque_enabled: bool,
    /// The loop is up (any state but Init): from then on the sensors must be live, so the
    /// encoder timeout and the angle fault apply (`DaemonState::sensors_live`).
    pub sensors_live: bool,
    /// Z_A requested by the controller (MPC output or the fixed impedance).
    pub z_a: Impedance,
    /// Automation intent angle theta_A at this tick, rad.
    pub theta_a_rad: f64,
    /// Automation intent rate thetadot_A at this tick, rad/s.
    pub theta_a_rate_rad_s: f64,
    /// Measured wheel angle theta_S, rad.
    pub wheel_angle_rad: f64,
    /// Estimated wheel rate thetadot_S, rad/s.
    pub wheel_rate_rad_s: f64,
    /// Age of the oldest intent the torque depends on, s (`+inf` = none yet).
    pub intent_age_s: f64,
    /// Age of the latest encoder sample, s.
    pub encoder_age_s: f64,
    /// Road torque tau_V from the driving world (already scaled and bounded by `[road]`), N·m:
    /// added to tau_A after the impedance law (stage 2), so stages 3–7 bound the sum.
    pub road_torque_nm: f64,
}

/// One tick's result.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyOutput {
    /// Torque to command at the wheel, N·m. Always finite and within ±torque_max; exactly 0
    /// unless the state enables torque and no fault is present.
    pub torque_nm: f64,
    /// tau_A from the requested Z_A before any limiting, plus the road torque (telemetry:
    /// wheel_state_t.torque_requested_nm), N·m; 0 if not computable or torque is disabled.
    pub requested_torque_nm: f64,
    /// Z_A actually rendered (after stale fallback and range/rate limits).
    pub z_a_applied: Impedance,
    /// Fade-in factor applied, 0..=1.
    pub fade: f64,
    /// Limiters that acted.
    pub flags: LimiterFlags,
    /// Fault conditions detected this tick (also when torque is disabled).
    pub faults: FaultSet,
}

impl SafetyOutput {
    /// The first fault detected this tick, if any.
    pub fn fault(&self) -> Option<FaultKind> {
        self.faults.first()
    }

    pub(crate) fn zero(faults: FaultSet) -> Self {
        SafetyOutput {
            torque_nm: 0.0,
            requested_torque_nm: 0.0,
            z_a_applied: Impedance::ZERO,
            fade: 0.0,
            flags: LimiterFlags::NONE,
            faults,
        }
    }
}

/// Running counters (published on HSC_STATUS).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SafetyCounters {
    /// Ticks on which the hard clip acted.
    pub clip_count: u64,
    /// Largest |torque| that reached the hard clip, N·m.
    pub peak_abs_torque_nm: f64,
    /// Ticks rendered in stale-input fallback.
    pub stale_ticks: u64,
    /// Ticks on which a fault condition was detected.
    pub fault_ticks: u64,
}

#[cfg(test)]
pub(crate) mod tests_support {
    use super::*;
    use crate::state::DaemonState;

    /// `input` as the loop builds it in `state`.
    pub(crate) fn in_state(input: SafetyInput, state: DaemonState) -> SafetyInput {
        SafetyInput {
            torque_enabled: state.torque_enabled(),
            sensors_live: state.sensors_live(),
            ..input
        }
    }

    /// The limits of the default config.
    pub(crate) fn default_limits() -> super::super::SafetyLimits {
        crate::runtime::params::safety_limits(&crate::config::Config::default())
    }

    /// A clean Running input with the wheel at rest and a fresh intent.
    pub(crate) fn running_input() -> SafetyInput {
        SafetyInput {
            now_s: 10.0,
            dt_s: 0.001,
            torque_enabled: true,
            sensors_live: true,
            z_a: Impedance::new(0.01, 1.0),
            theta_a_rad: 0.0,
            theta_a_rate_rad_s: 0.0,
            wheel_angle_rad: 0.0,
            wheel_rate_rad_s: 0.0,
            intent_age_s: 0.01,
            encoder_age_s: 0.0,
            road_torque_nm: 0.0,
        }
    }
}
