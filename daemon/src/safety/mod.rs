//! The safety stage between the impedance law and the motor (design.md §4). Pure, allocation
//! free and deterministic: time comes in with each [`SafetyInput`].
//!
//! Order, one file per stage:
//! 0. `input_check`: NaN/inf or impossible inputs, encoder timeout, angle fault → torque 0.
//! 1. `stale`: intent older than `intent_stale_s` → damping only.
//! 2. `impedance`: Z_A clamped to [0, max] and rate-limited; tau_A computed from it; the road
//!    torque tau_V (an input, from the driving world) added, so every later stage bounds the sum.
//! 3. `end_stop`: spring (and damping) beyond ±`end_stop_angle_rad`.
//! 4. `fade`: linear 0→1 over `fade_in_s` after torque is enabled.
//! 5. `speed`: above `speed_max_rad_s` braking only, plus damping on the excess.
//! 6. `slew`: |Δtau| ≤ `slew_max_nm_per_s`·dt.
//! 7. `clip`: ±`torque_max_nm`, counted, peak kept → motor.
//!
//! Torque is exactly 0 whenever the state is not Armed/Running or a fault is present; a fault
//! seen while enabled keeps torque at 0 until the state machine has disabled torque (Faulted),
//! even if the condition goes away first.
//! Supporting files: `flags` (limiter flags), `limits`, `types`. The fault kinds live in the
//! leaf [`crate::fault`] (re-exported here), so the stage and the state machine share them
//! without importing each other: the stage learns the two facts of the state it needs
//! ([`SafetyInput::torque_enabled`], [`SafetyInput::sensors_live`]) from its caller, and its
//! [`SafetyLimits`] are built from the config by the caller (`runtime::params::safety_limits`).

mod clip;
mod end_stop;
mod fade;
mod flags;
mod impedance;
mod input_check;
mod limits;
mod slew;
mod speed;
mod stale;
mod types;

pub use crate::fault::{FaultKind, FaultSet};
pub use clip::hard_clip_nm;
pub use end_stop::end_stop_torque_nm;
pub use fade::FadeIn;
pub use flags::LimiterFlags;
pub use impedance::{ImpedanceLimiter, Limited, impedance_torque_nm};
pub use input_check::check_inputs;
pub use limits::{MAX_DT_S, SafetyLimits};
pub use slew::slew_limit_nm;
pub use speed::speed_limit_nm;
pub use stale::{Request, stale_fallback};
pub use types::{SafetyCounters, SafetyInput, SafetyOutput};

/// The stateful pipeline (rate-limit memory, fade start, last torque, counters).
#[derive(Debug, Clone, PartialEq)]
pub struct SafetyStage {
    limits: SafetyLimits,
    impedance: ImpedanceLimiter,
    fade: FadeIn,
    prev_torque_nm: f64,
    prev_now_s: Option<f64>,
    fault_hold: bool,
    counters: SafetyCounters,
}

impl SafetyStage {
    /// A stage with torque disabled.
    pub fn new(limits: SafetyLimits) -> Self {
        SafetyStage {
            limits,
            impedance: ImpedanceLimiter::default(),
            fade: FadeIn::default(),
            prev_torque_nm: 0.0,
            prev_now_s: None,
            fault_hold: false,
            counters: SafetyCounters::default(),
        }
    }

    /// The limits in force.
    pub fn limits(&self) -> &SafetyLimits {
        &self.limits
    }

    /// Counters since creation or the last [`SafetyStage::reset_counters`].
    pub fn counters(&self) -> SafetyCounters {
        self.counters
    }

    /// Zeroes the counters (e.g. at the start of a trial).
    pub fn reset_counters(&mut self) {
        self.counters = SafetyCounters::default();
    }

    /// Restores counters carried over from before (an offline replay that starts mid-session,
    /// `crate::replay`).
    pub fn set_counters(&mut self, c: SafetyCounters) {
        self.counters = c;
    }

    /// Torque commanded on the last tick, N·m.
    pub fn last_torque_nm(&self) -> f64 {
        self.prev_torque_nm
    }

    /// One tick.
    pub fn step(&mut self, input: &SafetyInput) -> SafetyOutput {
        let mut faults = check_inputs(input, self.prev_now_s, &self.limits);
        if input.now_s.is_finite() {
            self.prev_now_s = Some(input.now_s);
        }
        let enabled = input.torque_enabled;
        if !enabled {
            self.fault_hold = false;
        }
        if !faults.is_empty() {
            self.counters.fault_ticks += 1;
            self.fault_hold |= enabled;
        }
        if !enabled || self.fault_hold {
            return self.disabled(faults);
        }

        let l = self.limits;
        let requested_nm = impedance_torque_nm(
            input.z_a,
            input.theta_a_rad,
            input.theta_a_rate_rad_s,
            input.wheel_angle_rad,
            input.wheel_rate_rad_s,
        ) + input.road_torque_nm;
        let mut flags = LimiterFlags::NONE;

        // 1. stale-input fallback
        let request = Request {
            z: input.z_a,
            theta_a_rate_rad_s: input.theta_a_rate_rad_s,
        };
        let (request, stale) = stale_fallback(
            request,
            input.intent_age_s,
            l.intent_stale_s,
            l.stale_damping_nms_per_rad,
        );
        flags.set_if(stale, LimiterFlags::STALE_FALLBACK);
        if stale {
            self.counters.stale_ticks += 1;
        }

        // 2. impedance range and rate limits, then the impedance law
        let z = self
            .impedance
            .limit(request.z, l.z_max, l.z_rate_max_per_s, input.dt_s);
        flags.set_if(z.clamped, LimiterFlags::IMPEDANCE_CLAMPED);
        flags.set_if(z.rate_limited, LimiterFlags::IMPEDANCE_RATE);
        let mut torque_nm = impedance_torque_nm(
            z.z,
            input.theta_a_rad,
            request.theta_a_rate_rad_s,
            input.wheel_angle_rad,
            input.wheel_rate_rad_s,
        ) + input.road_torque_nm;

        // 3. soft end-stops
        let (stop_nm, at_stop) = end_stop_torque_nm(
            input.wheel_angle_rad,
            input.wheel_rate_rad_s,
            l.end_stop_angle_rad,
            l.end_stop_stiffness_nm_per_rad,
            l.end_stop_damping_nms_per_rad,
        );
        torque_nm += stop_nm;
        flags.set_if(at_stop, LimiterFlags::END_STOP);

        // 4. fade-in
        let fade = self.fade.factor(input.now_s, l.fade_in_s);
        torque_nm *= fade;
        flags.set_if(fade < 1.0, LimiterFlags::FADE_IN);

        // 5. speed limiter
        let (limited_nm, speeding) = speed_limit_nm(
            torque_nm,
            input.wheel_rate_rad_s,
            l.speed_max_rad_s,
            l.speed_damping_nms_per_rad,
        );
        torque_nm = limited_nm;
        flags.set_if(speeding, LimiterFlags::SPEED_LIMIT);

        // Finite inputs can still overflow (1e300 * 10); the clamps below would hide a NaN.
        if !torque_nm.is_finite() {
            faults.insert(FaultKind::NanOutput);
            self.counters.fault_ticks += 1;
            self.fault_hold = true;
            return self.disabled(faults);
        }

        // 6. slew limit
        let (slewed_nm, slewing) = slew_limit_nm(
            torque_nm,
            self.prev_torque_nm,
            l.slew_max_nm_per_s,
            input.dt_s,
        );
        flags.set_if(slewing, LimiterFlags::SLEW);

        // 7. hard clip
        self.counters.peak_abs_torque_nm = self.counters.peak_abs_torque_nm.max(slewed_nm.abs());
        let (out_nm, clipped) = hard_clip_nm(slewed_nm, l.torque_max_nm);
        flags.set_if(clipped, LimiterFlags::CLIP);
        if clipped {
            self.counters.clip_count += 1;
        }

        self.prev_torque_nm = out_nm;
        SafetyOutput {
            torque_nm: out_nm,
            requested_torque_nm: if requested_nm.is_finite() {
                requested_nm
            } else {
                0.0
            },
            z_a_applied: z.z,
            fade,
            flags,
            faults,
        }
    }

    /// Torque off: 0 now (never slewed), and every memory reset so re-enabling starts clean.
    fn disabled(&mut self, faults: FaultSet) -> SafetyOutput {
        self.prev_torque_nm = 0.0;
        self.impedance.reset();
        self.fade.reset();
        SafetyOutput::zero(faults)
    }
}

#[cfg(test)]
mod tests;
