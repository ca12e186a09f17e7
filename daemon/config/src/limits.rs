//! The daemon's limits that tools check before they send (hsc-intent's scripts, hsc-trial's
//! parameters), defined once here so a tool cannot accept what hscd refuses. The config's own
//! ranges are checked in `validate`; the intake limits in hscd's `bus::validate`, which
//! re-exports these.

/// Largest `controller.np` (MPC horizon, samples).
pub const MAX_NP: usize = 500;
/// Largest `controller.ts_s`, s (the MPC sample time).
pub const MAX_TS_S: f64 = 10.0;
/// Largest preview spacing of an intent message (`ts_s`), s.
pub const MAX_PREVIEW_TS_S: f64 = 10.0;
/// Largest K_H an intent or trial may carry, N·m/rad.
pub const MAX_K_H_NM_PER_RAD: f64 = 1000.0;
/// Largest B_H an intent or trial may carry, N·m·s/rad.
pub const MAX_B_H_NMS_PER_RAD: f64 = 100.0;
