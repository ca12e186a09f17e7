//! The strict raw form of `hscd.toml`: one struct per section, every section and key optional
//! (a missing key takes its documented default), unknown keys rejected by serde.
//!
//! These types are plain data the loop reads directly once wrapped in a validated
//! [`Config`](super::Config); nothing here checks ranges.

use hsc_control::{Condition, Impedance, Solver};
use serde::{Deserialize, Serialize};

/// The whole file.
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RawConfig {
    /// `[loop]`
    #[serde(rename = "loop")]
    pub loop_: LoopConfig,
    /// `[controller]`
    pub controller: ControllerConfig,
    /// `[limits]`
    pub limits: LimitsConfig,
    /// `[watchdog]`
    pub watchdog: WatchdogConfig,
    /// `[human]`
    pub human: HumanConfig,
    /// `[road]`
    pub road: RoadConfig,
    /// `[sim_human]`
    pub sim_human: SimHumanConfig,
    /// `[drivers]`
    pub drivers: DriversConfig,
    /// `[publish]`
    pub publish: PublishConfig,
    /// `[lcm]`
    pub lcm: LcmConfig,
}

/// Where the loop's time comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum ClockKind {
    /// CLOCK_MONOTONIC, absolute-deadline sleeps.
    Realtime,
    /// Stepped tick by tick by the caller (simulation, faster than real time).
    Manual,
}

/// `[loop]`: the inner control loop.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LoopConfig {
    /// Tick rate, Hz (250..=2000).
    pub rate_hz: u32,
    /// Time source.
    pub clock: ClockKind,
    /// Cut-off of the low-pass on the encoder's backward difference, Hz.
    pub velocity_cutoff_hz: f64,
}

impl Default for LoopConfig {
    fn default() -> Self {
        LoopConfig {
            rate_hz: 1000,
            clock: ClockKind::Realtime,
            velocity_cutoff_hz: 30.0,
        }
    }
}

/// `[controller]`: the impedance-modulation MPC (algorithm.md section 4).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct ControllerConfig {
    /// Controller sample time Ts, s; a whole number of ticks.
    pub ts_s: f64,
    /// Prediction horizon Np, samples.
    pub np: u32,
    /// Safety floor epsilon on |tau_H + tau_A|, N·m.
    pub eps_nm: f64,
    /// Tie-break weight on impedance change.
    pub lambda: f64,
    /// Least-squares solver.
    pub solver: Solver,
    /// Experiment condition.
    pub condition: Condition,
    /// Impedance dynamics alpha (scalar times identity), 1/s.
    pub alpha: f64,
    /// Impedance dynamics beta (scalar times identity).
    pub beta: f64,
    /// Upper bound on Z_A for the bounded solver.
    pub z_max: Impedance,
    /// Z_A in the fixed condition.
    pub fixed_z_a: Impedance,
    /// Z_A(0) in the adaptive condition.
    pub z_a_initial: Impedance,
}

impl Default for ControllerConfig {
    fn default() -> Self {
        ControllerConfig {
            ts_s: 0.1,
            np: 20,
            eps_nm: 0.1,
            lambda: 1e-6,
            solver: Solver::Clamp,
            condition: Condition::Adaptive,
            alpha: 1.0,
            beta: 1.0,
            z_max: Impedance::new(1.0, 10.0),
            fixed_z_a: Impedance::new(0.01, 1.0),
            z_a_initial: Impedance::new(0.01, 1.0),
        }
    }
}

/// `[limits]`: everything the safety stage enforces.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LimitsConfig {
    /// Largest K_A rendered, N·m/rad.
    pub k_a_max_nm_per_rad: f64,
    /// Largest B_A rendered, N·m·s/rad.
    pub b_a_max_nms_per_rad: f64,
    /// Largest change of K_A per second, N·m/rad/s.
    pub k_a_rate_max_nm_per_rad_per_s: f64,
    /// Largest change of B_A per second, N·m·s/rad/s.
    pub b_a_rate_max_nms_per_rad_per_s: f64,
    /// Hard clip on the motor torque (at the wheel), N·m.
    pub torque_max_nm: f64,
    /// Largest change of motor torque per second, N·m/s.
    pub slew_max_nm_per_s: f64,
    /// Wheel speed above which the speed limiter acts, rad/s.
    pub speed_max_rad_s: f64,
    /// Extra damping per rad/s of excess speed, N·m·s/rad.
    pub speed_damping_nms_per_rad: f64,
    /// Soft end-stop angle (both directions), rad.
    pub end_stop_angle_rad: f64,
    /// Spring of the soft end-stop beyond the angle, N·m/rad.
    pub end_stop_stiffness_nm_per_rad: f64,
    /// Damping inside the end-stop region, N·m·s/rad.
    pub end_stop_damping_nms_per_rad: f64,
    /// |angle| beyond this trips the ANGLE_LIMIT fault, rad.
    pub angle_fault_rad: f64,
    /// Linear torque fade-in after arming, s (0 = none).
    pub fade_in_s: f64,
}

impl Default for LimitsConfig {
    fn default() -> Self {
        LimitsConfig {
            k_a_max_nm_per_rad: 10.0,
            b_a_max_nms_per_rad: 1.0,
            k_a_rate_max_nm_per_rad_per_s: 20.0,
            b_a_rate_max_nms_per_rad_per_s: 2.0,
            torque_max_nm: 5.0,
            slew_max_nm_per_s: 200.0,
            speed_max_rad_s: 10.0,
            speed_damping_nms_per_rad: 0.5,
            end_stop_angle_rad: 2.5,
            end_stop_stiffness_nm_per_rad: 10.0,
            end_stop_damping_nms_per_rad: 0.2,
            angle_fault_rad: 4.0,
            fade_in_s: 1.0,
        }
    }
}

/// `[watchdog]`: input ages and link timeouts.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WatchdogConfig {
    /// An intent older than this makes the safety stage fall back to damping only, s.
    pub intent_stale_s: f64,
    /// Damping rendered while intents are stale, N·m·s/rad.
    pub stale_damping_nms_per_rad: f64,
    /// No encoder sample for this long trips ENCODER_TIMEOUT, s.
    pub encoder_timeout_s: f64,
    /// No grip-force sample for this long trips GRIP_TIMEOUT (human.source = grip), s.
    pub grip_timeout_s: f64,
    /// The motor side disables itself when no torque command arrives for this long, s.
    pub motor_command_timeout_s: f64,
    /// The hardware bridge is declared lost after this long without a heartbeat, s.
    pub bridge_heartbeat_timeout_s: f64,
    /// The loop overrunning every tick in a row for this long latches OVERRUN while torque is
    /// enabled, s: a loop that has not kept up for this long is not rendering an impedance.
    /// Shorter bursts are counted and published, not faulted. On a shared machine running the
    /// simulated set (CI, rehearsals) a larger value keeps host stalls from ending trials.
    pub overrun_fault_s: f64,
}

impl Default for WatchdogConfig {
    fn default() -> Self {
        WatchdogConfig {
            intent_stale_s: 0.25,
            stale_damping_nms_per_rad: 0.05,
            encoder_timeout_s: 0.01,
            grip_timeout_s: 0.05,
            motor_command_timeout_s: 0.02,
            bridge_heartbeat_timeout_s: 0.1,
            overrun_fault_s: 0.1,
        }
    }
}

/// Where Z_H comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HumanSource {
    /// From the HSC_HUMAN_INTENT message (scripted or simulated human).
    Intent,
    /// From the grip-force sensor: K_H = k0 + k1 * F_grip.
    Grip,
}

/// `[human]`: the human impedance estimate.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HumanConfig {
    /// Source of Z_H.
    pub source: HumanSource,
    /// Calibration intercept k0, N·m/rad.
    pub grip_k0_nm_per_rad: f64,
    /// Calibration slope k1, N·m/rad per N of grip.
    pub grip_k1_nm_per_rad_per_n: f64,
    /// B_H assumed when Z_H comes from the grip sensor, N·m·s/rad.
    pub grip_b_nms_per_rad: f64,
}

impl Default for HumanConfig {
    fn default() -> Self {
        HumanConfig {
            source: HumanSource::Intent,
            grip_k0_nm_per_rad: 0.05,
            grip_k1_nm_per_rad_per_n: 0.05,
            grip_b_nms_per_rad: 0.01,
        }
    }
}

/// Where the road torque tau_V comes from.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum RoadSource {
    /// No road torque (the paper's tau_V = 0); HSC_ROAD_TORQUE is counted and ignored.
    None,
    /// HSC_ROAD_TORQUE from the driving world.
    Bus,
}

/// `[road]`: the road torque tau_V from the driving world, added to the automation's torque
/// command before the safety stage (so every torque limit bounds the sum).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct RoadConfig {
    /// Source of tau_V.
    pub source: RoadSource,
    /// Factor on the received torque (the rig's road-feel scaling).
    pub gain: f64,
    /// Bound on |gain * torque| before it is added, N·m (clipped, counted).
    pub max_nm: f64,
    /// No message for this long (loop time) makes the value stale, s.
    pub stale_timeout_s: f64,
    /// A stale value fades linearly to 0 over this long, s (0: drops to 0 at once).
    pub fade_s: f64,
}

impl Default for RoadConfig {
    fn default() -> Self {
        RoadConfig {
            source: RoadSource::None,
            gain: 1.0,
            max_nm: 5.0,
            stale_timeout_s: 0.05,
            fade_s: 0.2,
        }
    }
}

/// What the simulated human's hands act toward.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum SimHumanSource {
    /// HSC_SIM_HUMAN while fresh, else the HSC_HUMAN_INTENT preview; a lockstep trial waits
    /// for HSC_SIM_HUMAN only once it has taken one in.
    Auto,
    /// As `auto`, and a lockstep trial waits for an HSC_SIM_HUMAN covering every tick from its
    /// first (bit-exact lockstep with a world that sends them). Simulated set only.
    Bus,
    /// Always the HSC_HUMAN_INTENT preview; HSC_SIM_HUMAN is counted and ignored.
    Intent,
}

/// `[sim_human]`: the simulated participant's hands (simulated driver set only).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimHumanConfig {
    /// Source of the hands' target and Z_H.
    pub source: SimHumanSource,
    /// No HSC_SIM_HUMAN for this long (loop time): back to the intent-driven human, s.
    pub stale_timeout_s: f64,
}

impl Default for SimHumanConfig {
    fn default() -> Self {
        SimHumanConfig {
            source: SimHumanSource::Auto,
            stale_timeout_s: 0.05,
        }
    }
}

/// Which driver set runs the rig.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum DriverSet {
    /// Simulated wheel, motor, encoder and grip sensor.
    #[default]
    Sim,
    /// Serial bridge to the rig's microcontroller.
    Hardware,
}

/// `[drivers]`
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct DriversConfig {
    /// Driver set.
    pub set: DriverSet,
    /// `[drivers.sim]`
    pub sim: SimDriversConfig,
    /// `[drivers.hardware]`
    pub hardware: HardwareDriversConfig,
}

/// `[drivers.sim]`: the simulated plant (paper values) and sensors.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimDriversConfig {
    /// Steering wheel inertia J_SW, kg·m².
    pub wheel_inertia_kg_m2: f64,
    /// Hand inertia J_H, kg·m².
    pub hand_inertia_kg_m2: f64,
    /// Motor inertia reflected to the wheel J_A, kg·m².
    pub motor_inertia_kg_m2: f64,
    /// Wheel damping B_SW, N·m·s/rad.
    pub wheel_damping_nms_per_rad: f64,
    /// Motor torque limit at the wheel, N·m.
    pub motor_torque_max_nm: f64,
    /// Belt ratio wheel:motor (72:15 = 4.8).
    pub belt_ratio: f64,
    /// Wheel encoder resolution, counts per revolution.
    pub encoder_counts_per_rev: u32,
    /// First-order lag of the motor current loop, s.
    pub current_lag_s: f64,
    /// Standard deviation of the simulated grip-force noise, N.
    pub grip_noise_n: f64,
    /// Seed of every simulated random source.
    pub seed: u64,
}

impl Default for SimDriversConfig {
    fn default() -> Self {
        SimDriversConfig {
            wheel_inertia_kg_m2: 0.1,
            hand_inertia_kg_m2: 0.001,
            motor_inertia_kg_m2: 0.001,
            wheel_damping_nms_per_rad: 0.01,
            motor_torque_max_nm: 66.0,
            belt_ratio: 4.8,
            encoder_counts_per_rev: 10_000,
            current_lag_s: 0.0005,
            grip_noise_n: 0.2,
            seed: 1,
        }
    }
}

/// `[drivers.hardware]`: the serial bridge.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct HardwareDriversConfig {
    /// Serial device of the microcontroller.
    pub device: String,
    /// Baud rate.
    pub baud: u32,
    /// The rig's calibration file (written by `hsc-calibrate`); relative paths are taken from
    /// hscd's working directory. Absent by default: required (here or through
    /// `HSC_CALIBRATION`, which overrides it) when `set = "hardware"`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub calibration: Option<String>,
}

impl Default for HardwareDriversConfig {
    fn default() -> Self {
        HardwareDriversConfig {
            device: "/dev/ttyACM0".to_owned(),
            baud: 921_600,
            calibration: None,
        }
    }
}

/// `[publish]`
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct PublishConfig {
    /// Publish HSC_WHEEL_STATE every this many ticks.
    pub wheel_state_decimation: u32,
    /// HSC_STATUS rate, Hz (1..=10).
    pub status_hz: u32,
}

impl Default for PublishConfig {
    fn default() -> Self {
        PublishConfig {
            wheel_state_decimation: 1,
            status_hz: 10,
        }
    }
}

/// `[lcm]`
#[derive(Debug, Clone, PartialEq, Default, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct LcmConfig {
    /// Bus URL; absent = `LCM_DEFAULT_URL`, else `udpm://239.255.76.67:7667?ttl=0`.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub url: Option<String>,
    /// A udpm URL with ttl > 0 lets datagrams leave the machine: refused unless this is true.
    pub allow_ttl_above_zero: bool,
}
