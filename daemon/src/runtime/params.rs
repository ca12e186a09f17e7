//! The numbers the loop runs with, taken once from the validated [`Config`]: the controller's
//! config (shared with the equivalence test, which must build `simulate`'s controller the same
//! way), the safety stage's limits, the simulated rig's config, and the loop's own parameters.

use hsc_control::{Condition, ControllerConfig, Impedance, Solver};
use hsc_drivers::{FaultPlan, GripCalibration, SimConfig};

use super::clock::ClockMode;
use crate::config::{ClockKind, Config, HumanSource, RoadSource, SimHumanSource};
use crate::safety::SafetyLimits;

/// The live controller's config: `[controller]` with the spec's iteration caps.
pub fn controller_config(cfg: &Config) -> ControllerConfig {
    let c = cfg.controller();
    ControllerConfig {
        ts_s: c.ts_s,
        np: c.np as usize,
        eps_nm: c.eps_nm,
        lambda: c.lambda,
        alpha: c.alpha,
        beta: c.beta,
        solver: c.solver,
        z_max: Some(c.z_max),
        ..ControllerConfig::default()
    }
}

/// The safety stage's limits: `[limits]` and `[watchdog]` of a validated config.
pub fn safety_limits(config: &Config) -> SafetyLimits {
    let l = config.limits();
    let w = config.watchdog();
    SafetyLimits {
        z_max: Impedance::new(l.b_a_max_nms_per_rad, l.k_a_max_nm_per_rad),
        z_rate_max_per_s: Impedance::new(
            l.b_a_rate_max_nms_per_rad_per_s,
            l.k_a_rate_max_nm_per_rad_per_s,
        ),
        torque_max_nm: l.torque_max_nm,
        slew_max_nm_per_s: l.slew_max_nm_per_s,
        speed_max_rad_s: l.speed_max_rad_s,
        speed_damping_nms_per_rad: l.speed_damping_nms_per_rad,
        end_stop_angle_rad: l.end_stop_angle_rad,
        end_stop_stiffness_nm_per_rad: l.end_stop_stiffness_nm_per_rad,
        end_stop_damping_nms_per_rad: l.end_stop_damping_nms_per_rad,
        angle_fault_rad: l.angle_fault_rad,
        fade_in_s: l.fade_in_s,
        intent_stale_s: w.intent_stale_s,
        stale_damping_nms_per_rad: w.stale_damping_nms_per_rad,
        encoder_timeout_s: w.encoder_timeout_s,
    }
}

/// `[drivers.sim]` (and `[human]`'s grip line) as the simulated rig's config.
pub fn sim_config(cfg: &Config, faults: FaultPlan) -> SimConfig {
    let s = &cfg.drivers().sim;
    let mut sim = SimConfig::default();
    sim.wheel.j_sw_kgm2 = s.wheel_inertia_kg_m2;
    sim.wheel.j_h_kgm2 = s.hand_inertia_kg_m2;
    sim.wheel.j_a_kgm2 = s.motor_inertia_kg_m2;
    sim.wheel.b_sw_nms_per_rad = s.wheel_damping_nms_per_rad;
    sim.encoder.counts_per_rev = s.encoder_counts_per_rev;
    // The rig's 72:15 belt is 4.8; a ratio given to three decimals is exact with 1000 teeth.
    sim.motor.motor_pulley_teeth = 1000;
    sim.motor.wheel_pulley_teeth = (s.belt_ratio * 1000.0).round().max(1.0) as u32;
    sim.motor.torque_limit_motor_nm = s.motor_torque_max_nm / s.belt_ratio;
    sim.motor.current_lag_tau_s = s.current_lag_s;
    sim.grip.noise_std_n = s.grip_noise_n;
    sim.grip.calibration = grip_calibration(cfg);
    sim.seed = s.seed;
    sim.substep_s = cfg.tick_period_s();
    sim.faults = faults;
    sim
}

/// K_H = k0 + k1 F.
pub fn grip_calibration(cfg: &Config) -> GripCalibration {
    let h = cfg.human();
    GripCalibration {
        k0_nm_per_rad: h.grip_k0_nm_per_rad,
        k1_nm_per_rad_per_n: h.grip_k1_nm_per_rad_per_n,
    }
}

/// The loop's own parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct LoopParams {
    /// Tick period, ns (`loop.rate_hz`).
    pub period_ns: u64,
    /// Ticks per controller sample Ts.
    pub ticks_per_ts: u64,
    /// Controller sample time Ts, s.
    pub ts_s: f64,
    /// Horizon Np.
    pub np: usize,
    /// A wheel state every this many ticks.
    pub wheel_decimation: u64,
    /// A status every this many ticks (`publish.status_hz`).
    pub status_every_ticks: u64,
    /// The configured condition (until a command sets another).
    pub condition: Condition,
    /// The configured solver.
    pub solver: Solver,
    /// The configured safety floor ε, N·m.
    pub eps_nm: f64,
    /// The fixed condition's Z_A (and the impedance rendered outside a trial).
    pub fixed_z_a: Impedance,
    /// Z_A(0) of an adaptive trial.
    pub z_a_initial: Impedance,
    /// Where Z_H comes from (`[human] source`).
    pub human_source: HumanSource,
    /// Grip force → K_H.
    pub grip: GripCalibration,
    /// B_H used with the grip sensor, N·m·s/rad.
    pub grip_b_nms_per_rad: f64,
    /// No grip sample for this long latches GRIP_TIMEOUT, s.
    pub grip_timeout_s: f64,
    /// Velocity estimate's low-pass cut-off, Hz.
    pub velocity_cutoff_hz: f64,
    /// Overruns in a row that latch an OVERRUN fault.
    pub overrun_fault_ticks: u64,
    /// Wake-up lateness counted as a late tick, ns.
    pub late_limit_ns: u64,
    /// Stop after this many ticks (`--duration`).
    pub max_ticks: Option<u64>,
    /// `[road] source = "bus"`.
    pub road_from_bus: bool,
    /// A road torque older than this fades, s.
    pub road_stale_timeout_s: f64,
    /// ... to 0 over this long, s.
    pub road_fade_s: f64,
    /// `[sim_human] source`.
    pub sim_human_source: SimHumanSource,
    /// An HSC_SIM_HUMAN older than this is stale, s.
    pub sim_human_stale_timeout_s: f64,
    /// The mode of the clock `loop.clock` names: what a core driven tick by tick without a
    /// clock (a replay, tests) runs in. `run_loop` replaces it by its clock's own mode.
    pub clock: ClockMode,
}

impl LoopParams {
    /// From a validated config; `duration_s`: stop after this long (`--duration`).
    pub fn from_config(cfg: &Config, duration_s: Option<f64>) -> Self {
        let rate = u64::from(cfg.loop_().rate_hz);
        let c = cfg.controller();
        let h = cfg.human();
        let period_ns = 1_000_000_000 / rate;
        Self {
            period_ns,
            ticks_per_ts: u64::from(cfg.ticks_per_controller_step()),
            ts_s: c.ts_s,
            np: c.np as usize,
            wheel_decimation: u64::from(cfg.publish().wheel_state_decimation).max(1),
            status_every_ticks: (rate / u64::from(cfg.publish().status_hz).max(1)).max(1),
            condition: c.condition,
            solver: c.solver,
            eps_nm: c.eps_nm,
            fixed_z_a: c.fixed_z_a,
            z_a_initial: c.z_a_initial,
            human_source: h.source,
            grip: grip_calibration(cfg),
            grip_b_nms_per_rad: h.grip_b_nms_per_rad,
            grip_timeout_s: cfg.watchdog().grip_timeout_s,
            velocity_cutoff_hz: cfg.loop_().velocity_cutoff_hz,
            overrun_fault_ticks: ((cfg.watchdog().overrun_fault_s * rate as f64).round() as u64)
                .max(2),
            late_limit_ns: period_ns / 4,
            max_ticks: duration_s.map(|d| (d * rate as f64).round().max(0.0) as u64),
            road_from_bus: cfg.road().source == RoadSource::Bus,
            road_stale_timeout_s: cfg.road().stale_timeout_s,
            road_fade_s: cfg.road().fade_s,
            sim_human_source: cfg.sim_human().source,
            sim_human_stale_timeout_s: cfg.sim_human().stale_timeout_s,
            clock: match cfg.loop_().clock {
                ClockKind::Manual => ClockMode::Manual,
                ClockKind::Realtime => ClockMode::RealTime,
            },
        }
    }

    /// The tick period, s.
    pub fn period_s(&self) -> f64 {
        self.period_ns as f64 * 1e-9
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_give_the_paper_controller_and_rig() {
        let cfg = Config::default();
        let c = controller_config(&cfg);
        let paper = ControllerConfig::default();
        assert_eq!(
            (c.ts_s, c.np, c.eps_nm, c.lambda, c.alpha, c.beta, c.solver),
            (
                paper.ts_s,
                paper.np,
                paper.eps_nm,
                paper.lambda,
                paper.alpha,
                paper.beta,
                paper.solver
            )
        );
        let sim = sim_config(&cfg, FaultPlan::new());
        sim.validate().unwrap_or_else(|e| panic!("{e}"));
        assert!((sim.motor.belt_ratio() - 4.8).abs() < 1e-12);
        assert!((sim.motor.torque_limit_motor_nm * 4.8 - 66.0).abs() < 1e-9);
        let p = LoopParams::from_config(&cfg, Some(2.5));
        assert_eq!(
            (p.period_ns, p.ticks_per_ts, p.max_ticks),
            (1_000_000, 100, Some(2500))
        );
        assert_eq!(p.status_every_ticks, 100);
        assert_eq!(p.overrun_fault_ticks, 100);
    }

    #[test]
    fn overrun_latch_follows_the_config_in_ticks() {
        let text = "[loop]\nrate_hz = 500\n[watchdog]\noverrun_fault_s = 2.0\n";
        let cfg = Config::from_toml_str(text, "t.toml").unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(
            LoopParams::from_config(&cfg, None).overrun_fault_ticks,
            1000
        );
        let bad = "[watchdog]\noverrun_fault_s = 0.0005\n";
        let err = Config::from_toml_str(bad, "t.toml")
            .err()
            .map(|e| e.to_string());
        assert!(
            err.as_deref()
                .is_some_and(|e| e.contains("watchdog.overrun_fault_s")),
            "{err:?}"
        );
    }
}
