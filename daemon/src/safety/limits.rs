//! The numbers the safety stage enforces, as plain fields the per-tick code reads. The stage
//! does not know the daemon's config: its caller builds them from it
//! (`crate::runtime::params::safety_limits`).

use hsc_control::Impedance;

/// Largest tick interval accepted, s. A longer gap means the loop stalled with a human on the
/// wheel; the stage treats it as an invalid input (fault) rather than slewing across it.
pub const MAX_DT_S: f64 = 0.5;

/// Safety-stage parameters (see `[limits]` and `[watchdog]` in the config).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct SafetyLimits {
    /// Upper bound of the rendered Z_A.
    pub z_max: Impedance,
    /// Largest change of Z_A per second (per component).
    pub z_rate_max_per_s: Impedance,
    /// Hard clip, N·m.
    pub torque_max_nm: f64,
    /// Slew limit, N·m/s.
    pub slew_max_nm_per_s: f64,
    /// Speed limiter threshold, rad/s.
    pub speed_max_rad_s: f64,
    /// Speed limiter damping per rad/s of excess, N·m·s/rad.
    pub speed_damping_nms_per_rad: f64,
    /// Soft end-stop angle, rad.
    pub end_stop_angle_rad: f64,
    /// Soft end-stop spring, N·m/rad.
    pub end_stop_stiffness_nm_per_rad: f64,
    /// Soft end-stop damping, N·m·s/rad.
    pub end_stop_damping_nms_per_rad: f64,
    /// Angle fault threshold, rad.
    pub angle_fault_rad: f64,
    /// Fade-in duration, s.
    pub fade_in_s: f64,
    /// Intent age beyond which only damping is rendered, s.
    pub intent_stale_s: f64,
    /// Damping rendered while stale, N·m·s/rad.
    pub stale_damping_nms_per_rad: f64,
    /// Encoder age beyond which ENCODER_TIMEOUT trips, s.
    pub encoder_timeout_s: f64,
}
