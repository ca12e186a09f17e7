//! Range and consistency checks on a [`RawConfig`]. Every problem is collected (not just the
//! first) and named by its full dotted key.

use super::lcm_url::check_lcm_url;
use crate::limits::{MAX_NP, MAX_TS_S};
use hsc_control::Impedance;

use super::raw::{DriverSet, RawConfig, SimHumanSource};

/// Largest `road.max_nm` and `road.gain`: the bus side rejects |torque| above
/// `bus::validate::MAX_ROAD_TORQUE_NM` (100 N·m) anyway.
pub const MAX_ROAD_NM: f64 = 100.0;
pub const MAX_ROAD_GAIN: f64 = 10.0;

/// A problem before it is tied to a file position.
#[derive(Debug, Clone, PartialEq)]
pub(crate) struct Problem {
    pub key: String,
    pub message: String,
}

/// Collects problems; each check returns whether the value passed so that dependent
/// consistency checks can be skipped when a base value is already wrong.
#[derive(Default)]
struct Checker {
    problems: Vec<Problem>,
}

impl Checker {
    fn fail(&mut self, key: &str, message: String) -> bool {
        self.problems.push(Problem {
            key: key.to_owned(),
            message,
        });
        false
    }

    fn finite(&mut self, key: &str, v: f64) -> bool {
        v.is_finite() || self.fail(key, format!("must be finite, got {v}"))
    }

    fn positive(&mut self, key: &str, v: f64) -> bool {
        self.finite(key, v) && (v > 0.0 || self.fail(key, format!("must be > 0, got {v}")))
    }

    fn non_negative(&mut self, key: &str, v: f64) -> bool {
        self.finite(key, v) && (v >= 0.0 || self.fail(key, format!("must be >= 0, got {v}")))
    }

    fn at_most(&mut self, key: &str, v: f64, max: f64) -> bool {
        v <= max || self.fail(key, format!("must be <= {max}, got {v}"))
    }

    fn int_range(&mut self, key: &str, v: u64, lo: u64, hi: u64) -> bool {
        (lo..=hi).contains(&v) || self.fail(key, format!("must be in {lo}..={hi}, got {v}"))
    }

    fn impedance(&mut self, key: &str, z: Impedance) -> bool {
        let b = self.non_negative(&format!("{key}.b_nms_per_rad"), z.b_nms_per_rad);
        let k = self.non_negative(&format!("{key}.k_nm_per_rad"), z.k_nm_per_rad);
        b && k
    }

    fn impedance_within(&mut self, key: &str, z: Impedance, max_key: &str, max: Impedance) {
        if z.b_nms_per_rad > max.b_nms_per_rad {
            self.fail(
                &format!("{key}.b_nms_per_rad"),
                format!(
                    "must be <= {max_key}.b_nms_per_rad ({}), got {}",
                    max.b_nms_per_rad, z.b_nms_per_rad
                ),
            );
        }
        if z.k_nm_per_rad > max.k_nm_per_rad {
            self.fail(
                &format!("{key}.k_nm_per_rad"),
                format!(
                    "must be <= {max_key}.k_nm_per_rad ({}), got {}",
                    max.k_nm_per_rad, z.k_nm_per_rad
                ),
            );
        }
    }
}

/// Checks every range and cross-key rule; returns all problems found.
pub(crate) fn validate(raw: &RawConfig) -> Vec<Problem> {
    let mut c = Checker::default();

    // [loop]
    let lp = &raw.loop_;
    let rate_ok = c.int_range("loop.rate_hz", lp.rate_hz.into(), 250, 2000);
    let rate_hz = f64::from(lp.rate_hz);
    let tick_s = 1.0 / rate_hz;
    if c.positive("loop.velocity_cutoff_hz", lp.velocity_cutoff_hz) && rate_ok {
        let nyquist = rate_hz / 2.0;
        if lp.velocity_cutoff_hz >= nyquist {
            c.fail(
                "loop.velocity_cutoff_hz",
                format!(
                    "must be below half of loop.rate_hz ({nyquist}), got {}",
                    lp.velocity_cutoff_hz
                ),
            );
        }
    }

    // [controller]
    let ct = &raw.controller;
    if c.positive("controller.ts_s", ct.ts_s)
        && c.at_most("controller.ts_s", ct.ts_s, MAX_TS_S)
        && rate_ok
    {
        // The MPC runs on a tick boundary, so Ts must be a whole number of ticks.
        let ticks = ct.ts_s * rate_hz;
        if ticks < 1.0 - 1e-9 || (ticks - ticks.round()).abs() > 1e-6 * ticks.max(1.0) {
            c.fail(
                "controller.ts_s",
                format!(
                    "must be a whole number of ticks of loop.rate_hz = {} (1/{} s), got {}",
                    lp.rate_hz, lp.rate_hz, ct.ts_s
                ),
            );
        }
    }
    c.int_range("controller.np", ct.np.into(), 1, MAX_NP as u64);
    let eps_ok = c.non_negative("controller.eps_nm", ct.eps_nm);
    if c.positive("controller.lambda", ct.lambda) {
        c.at_most("controller.lambda", ct.lambda, 1.0);
    }
    if c.finite("controller.alpha", ct.alpha) && ct.ts_s.is_finite() && ct.ts_s > 0.0 {
        // a~ = 1/(1 - Ts*alpha) must exist and be positive.
        if ct.ts_s * ct.alpha >= 1.0 {
            c.fail(
                "controller.alpha",
                format!("controller.ts_s * alpha must be < 1 (the discretisation divides by 1 - Ts*alpha), got {}", ct.ts_s * ct.alpha),
            );
        }
    }
    if c.finite("controller.beta", ct.beta) && ct.beta == 0.0 {
        c.fail(
            "controller.beta",
            "must be non-zero (Gamma is recovered by dividing by Ts*beta)".to_owned(),
        );
    }
    let zmax_ok = c.impedance("controller.z_max", ct.z_max);
    let fixed_ok = c.impedance("controller.fixed_z_a", ct.fixed_z_a);
    let init_ok = c.impedance("controller.z_a_initial", ct.z_a_initial);
    if zmax_ok {
        if fixed_ok {
            c.impedance_within(
                "controller.fixed_z_a",
                ct.fixed_z_a,
                "controller.z_max",
                ct.z_max,
            );
        }
        if init_ok {
            c.impedance_within(
                "controller.z_a_initial",
                ct.z_a_initial,
                "controller.z_max",
                ct.z_max,
            );
        }
    }

    // [limits]
    let lm = &raw.limits;
    let kmax_ok = c.positive("limits.k_a_max_nm_per_rad", lm.k_a_max_nm_per_rad);
    let bmax_ok = c.positive("limits.b_a_max_nms_per_rad", lm.b_a_max_nms_per_rad);
    c.positive(
        "limits.k_a_rate_max_nm_per_rad_per_s",
        lm.k_a_rate_max_nm_per_rad_per_s,
    );
    c.positive(
        "limits.b_a_rate_max_nms_per_rad_per_s",
        lm.b_a_rate_max_nms_per_rad_per_s,
    );
    let tmax_ok = c.positive("limits.torque_max_nm", lm.torque_max_nm);
    c.positive("limits.slew_max_nm_per_s", lm.slew_max_nm_per_s);
    c.positive("limits.speed_max_rad_s", lm.speed_max_rad_s);
    c.non_negative(
        "limits.speed_damping_nms_per_rad",
        lm.speed_damping_nms_per_rad,
    );
    let es_ok = c.positive("limits.end_stop_angle_rad", lm.end_stop_angle_rad);
    c.non_negative(
        "limits.end_stop_stiffness_nm_per_rad",
        lm.end_stop_stiffness_nm_per_rad,
    );
    c.non_negative(
        "limits.end_stop_damping_nms_per_rad",
        lm.end_stop_damping_nms_per_rad,
    );
    let af_ok = c.positive("limits.angle_fault_rad", lm.angle_fault_rad);
    if c.non_negative("limits.fade_in_s", lm.fade_in_s) {
        c.at_most("limits.fade_in_s", lm.fade_in_s, 60.0);
    }
    if es_ok && af_ok && lm.end_stop_angle_rad >= lm.angle_fault_rad {
        c.fail(
            "limits.end_stop_angle_rad",
            format!(
                "must be below limits.angle_fault_rad ({}), got {}",
                lm.angle_fault_rad, lm.end_stop_angle_rad
            ),
        );
    }
    if zmax_ok && kmax_ok && bmax_ok {
        let limit = Impedance::new(lm.b_a_max_nms_per_rad, lm.k_a_max_nm_per_rad);
        c.impedance_within(
            "controller.z_max",
            ct.z_max,
            "limits (b_a_max/k_a_max)",
            limit,
        );
    }
    if eps_ok && tmax_ok && ct.eps_nm > lm.torque_max_nm {
        c.fail(
            "controller.eps_nm",
            format!(
                "must be <= limits.torque_max_nm ({}) or the floor can never be met, got {}",
                lm.torque_max_nm, ct.eps_nm
            ),
        );
    }

    // [watchdog]
    let wd = &raw.watchdog;
    c.positive("watchdog.intent_stale_s", wd.intent_stale_s);
    c.non_negative(
        "watchdog.stale_damping_nms_per_rad",
        wd.stale_damping_nms_per_rad,
    );
    if bmax_ok && wd.stale_damping_nms_per_rad > lm.b_a_max_nms_per_rad {
        c.fail(
            "watchdog.stale_damping_nms_per_rad",
            format!(
                "must be <= limits.b_a_max_nms_per_rad ({}), got {}",
                lm.b_a_max_nms_per_rad, wd.stale_damping_nms_per_rad
            ),
        );
    }
    for (key, v) in [
        ("watchdog.encoder_timeout_s", wd.encoder_timeout_s),
        ("watchdog.grip_timeout_s", wd.grip_timeout_s),
        (
            "watchdog.motor_command_timeout_s",
            wd.motor_command_timeout_s,
        ),
        (
            "watchdog.bridge_heartbeat_timeout_s",
            wd.bridge_heartbeat_timeout_s,
        ),
        ("watchdog.overrun_fault_s", wd.overrun_fault_s),
    ] {
        // One late tick must not trip a timeout, so allow at least two tick periods.
        if c.positive(key, v) && rate_ok && v < 2.0 * tick_s {
            c.fail(
                key,
                format!(
                    "must be at least two ticks ({} s at loop.rate_hz = {}), got {v}",
                    2.0 * tick_s,
                    lp.rate_hz
                ),
            );
        }
    }

    // [human]
    let hu = &raw.human;
    c.non_negative("human.grip_k0_nm_per_rad", hu.grip_k0_nm_per_rad);
    c.non_negative(
        "human.grip_k1_nm_per_rad_per_n",
        hu.grip_k1_nm_per_rad_per_n,
    );
    c.non_negative("human.grip_b_nms_per_rad", hu.grip_b_nms_per_rad);

    // [road]
    let rd = &raw.road;
    if c.non_negative("road.gain", rd.gain) {
        c.at_most("road.gain", rd.gain, MAX_ROAD_GAIN);
    }
    if c.positive("road.max_nm", rd.max_nm) {
        c.at_most("road.max_nm", rd.max_nm, MAX_ROAD_NM);
    }
    if c.non_negative("road.fade_s", rd.fade_s) {
        c.at_most("road.fade_s", rd.fade_s, 10.0);
    }
    // [sim_human]
    let sh = &raw.sim_human;
    for (key, v) in [
        ("road.stale_timeout_s", rd.stale_timeout_s),
        ("sim_human.stale_timeout_s", sh.stale_timeout_s),
    ] {
        if c.positive(key, v) && c.at_most(key, v, 10.0) && rate_ok && v < 2.0 * tick_s {
            c.fail(
                key,
                format!(
                    "must be at least two ticks ({} s at loop.rate_hz = {}), got {v}",
                    2.0 * tick_s,
                    lp.rate_hz
                ),
            );
        }
    }
    if sh.source == SimHumanSource::Bus && raw.drivers.set == DriverSet::Hardware {
        c.fail(
            "sim_human.source",
            "\"bus\" drives the simulated human, which only the simulated set has \
             (drivers.set = hardware)"
                .to_owned(),
        );
    }

    // [drivers]
    let sim = &raw.drivers.sim;
    c.positive("drivers.sim.wheel_inertia_kg_m2", sim.wheel_inertia_kg_m2);
    c.non_negative("drivers.sim.hand_inertia_kg_m2", sim.hand_inertia_kg_m2);
    c.non_negative("drivers.sim.motor_inertia_kg_m2", sim.motor_inertia_kg_m2);
    c.non_negative(
        "drivers.sim.wheel_damping_nms_per_rad",
        sim.wheel_damping_nms_per_rad,
    );
    let motor_ok = c.positive("drivers.sim.motor_torque_max_nm", sim.motor_torque_max_nm);
    c.positive("drivers.sim.belt_ratio", sim.belt_ratio);
    c.int_range(
        "drivers.sim.encoder_counts_per_rev",
        sim.encoder_counts_per_rev.into(),
        4,
        1 << 24,
    );
    c.non_negative("drivers.sim.current_lag_s", sim.current_lag_s);
    c.non_negative("drivers.sim.grip_noise_n", sim.grip_noise_n);
    if raw.drivers.set == DriverSet::Sim
        && motor_ok
        && tmax_ok
        && lm.torque_max_nm > sim.motor_torque_max_nm
    {
        c.fail(
            "limits.torque_max_nm",
            format!(
                "must be <= drivers.sim.motor_torque_max_nm ({}), got {}",
                sim.motor_torque_max_nm, lm.torque_max_nm
            ),
        );
    }
    let hw = &raw.drivers.hardware;
    if raw.drivers.set == DriverSet::Hardware && hw.device.is_empty() {
        c.fail(
            "drivers.hardware.device",
            "must name a serial device when drivers.set = hardware".to_owned(),
        );
    }
    c.int_range("drivers.hardware.baud", hw.baud.into(), 1200, 20_000_000);
    if hw.calibration.as_deref().is_some_and(str::is_empty) {
        c.fail(
            "drivers.hardware.calibration",
            "must name the calibration file (or be left out)".to_owned(),
        );
    }

    // [publish]
    let pb = &raw.publish;
    c.int_range(
        "publish.wheel_state_decimation",
        pb.wheel_state_decimation.into(),
        1,
        lp.rate_hz.max(1).into(),
    );
    c.int_range("publish.status_hz", pb.status_hz.into(), 1, 10);

    // [lcm]
    if let Some(url) = &raw.lcm.url {
        if let Err(e) = check_lcm_url(url, raw.lcm.allow_ttl_above_zero) {
            c.fail("lcm.url", e.to_string());
        }
    }

    c.problems
}
