//! [`SimRig`]: one wheel plant stepped by the loop, the simulated human acting on it through
//! Z_H, and the three device handles. It is the simulated [`DriverSet`].
//!
//! Tick protocol (what the RT loop does every period): read the encoder and the grip (they show
//! the world at the current tick), compute, `set_torque_nm`, then `step(dt_s)`, which integrates
//! the wheel over the period under the motor torque and the human torque, advances the tick and
//! latches the new shaft angle into the sensors. Faults are scheduled on this tick counter.

use hsc_control::Impedance;
use hsc_control::plant::{WheelParams, WheelState, interaction_torque_nm, rk4_step};

use crate::set::DriverSet;
use crate::sim::config::{SimConfig, SimConfigError};
use crate::sim::encoder::SimEncoder;
use crate::sim::error::SimError;
use crate::sim::grip::SimGrip;
use crate::sim::motor::SimMotor;

/// Where the simulated human pulls the wheel, and how stiffly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct HumanTarget {
    /// theta_H when it was set, rad.
    pub angle_rad: f64,
    /// d theta_H / dt, rad/s; theta_H moves on at this rate until the next target.
    pub rate_rad_s: f64,
    /// Z_H = [B_H, K_H].
    pub z: Impedance,
}

/// The simulated rig (plant, human, motor, encoder, grip sensor), single owner, `Send`. A
/// [`DriverSet`] and the world behind it: `set_human_target`, `step` and `reset_to_rest` are
/// its own methods, not the driver traits' (the daemon's loop reaches them through a hook).
#[derive(Debug, Clone)]
pub struct SimRig {
    params: WheelParams,
    substep_s: f64,
    plant: WheelState,
    human: HumanTarget,
    /// Time since `human` was set, s: theta_H(t) = angle + rate * (elapsed + t).
    human_elapsed_s: f64,
    motor: SimMotor,
    encoder: SimEncoder,
    grip: SimGrip,
    tick: u64,
    time_s: f64,
    /// Where [`SimRig::reset_to_rest`] puts the wheel and the human (from the config).
    initial_angle_rad: f64,
    initial_human: Impedance,
    seed: u64,
}

impl SimRig {
    /// A rig at rest at `initial_angle_rad`, motor disabled, tick 0. The human starts holding
    /// the wheel where it is with `cfg.human`.
    pub fn new(cfg: &SimConfig) -> Result<Self, SimConfigError> {
        cfg.validate()?;
        let plant = WheelState {
            angle_rad: cfg.initial_angle_rad,
            rate_rad_s: 0.0,
        };
        let human = HumanTarget {
            angle_rad: cfg.initial_angle_rad,
            rate_rad_s: 0.0,
            z: cfg.human,
        };
        Ok(Self {
            params: cfg.wheel,
            substep_s: cfg.substep_s,
            plant,
            human,
            human_elapsed_s: 0.0,
            motor: SimMotor::new(&cfg.motor, cfg.faults.clone()),
            encoder: SimEncoder::new(&cfg.encoder, cfg.faults.clone(), plant.angle_rad),
            grip: SimGrip::new(
                &cfg.grip,
                cfg.seed,
                cfg.faults.clone(),
                cfg.human.k_nm_per_rad,
            ),
            tick: 0,
            time_s: 0.0,
            initial_angle_rad: cfg.initial_angle_rad,
            initial_human: cfg.human,
            seed: cfg.seed,
        })
    }

    /// Puts the world back into the state [`SimRig::new`] made: the wheel at rest at the
    /// initial angle, the human holding it there with the configured Z_H, the motor's current
    /// lag at 0 (enabled or not as it was), the sensors showing that state and the grip noise
    /// restarted from the seed. The tick counter, the simulated time and the fault plan go on
    /// (faults stay scheduled on the rig's ticks). A lockstep trial starts from here, so the
    /// same trial gives the same samples whatever ran before it.
    pub fn reset_to_rest(&mut self) {
        self.plant = WheelState {
            angle_rad: self.initial_angle_rad,
            rate_rad_s: 0.0,
        };
        self.human = HumanTarget {
            angle_rad: self.initial_angle_rad,
            rate_rad_s: 0.0,
            z: self.initial_human,
        };
        self.human_elapsed_s = 0.0;
        self.motor.reset_lag();
        self.encoder.latch(self.tick, self.plant.angle_rad);
        self.grip.reseed(self.seed);
        self.grip.latch(self.tick, self.human.z.k_nm_per_rad);
    }

    /// Sets the simulated human's intent and impedance (the daemon feeds them from
    /// `human_intent_t`). theta_H then moves on at `theta_h_rate_rad_s` until the next call.
    pub fn set_human_target(
        &mut self,
        theta_h_rad: f64,
        theta_h_rate_rad_s: f64,
        z_h: Impedance,
    ) -> Result<(), SimError> {
        let ok = theta_h_rad.is_finite()
            && theta_h_rate_rad_s.is_finite()
            && z_h.is_finite()
            && z_h.b_nms_per_rad >= 0.0
            && z_h.k_nm_per_rad >= 0.0;
        if !ok {
            return Err(SimError::InvalidHumanTarget);
        }
        self.human = HumanTarget {
            angle_rad: theta_h_rad,
            rate_rad_s: theta_h_rate_rad_s,
            z: z_h,
        };
        self.human_elapsed_s = 0.0;
        self.grip.latch(self.tick, z_h.k_nm_per_rad);
        Ok(())
    }

    /// Integrates the wheel over `dt_s` (RK4, substeps of at most `substep_s`), then advances
    /// the tick and latches the new state into the sensors and the fault plan.
    pub fn step(&mut self, dt_s: f64) -> Result<(), SimError> {
        if !(dt_s.is_finite() && dt_s > 0.0) {
            return Err(SimError::InvalidStep(dt_s));
        }
        let n = (dt_s / self.substep_s).ceil().max(1.0) as u64;
        let h_s = dt_s / n as f64;
        for _ in 0..n {
            let human = self.human;
            let t0 = self.human_elapsed_s;
            let motor = &self.motor;
            self.plant = rk4_step(&self.params, &self.plant, h_s, |t_off, s| {
                let theta_h = human.angle_rad + human.rate_rad_s * (t0 + t_off);
                motor.wheel_torque_at(t_off)
                    + interaction_torque_nm(&human.z, theta_h, human.rate_rad_s, s)
            });
            self.motor.advance(h_s);
            self.human_elapsed_s += h_s;
        }
        self.tick += 1;
        self.time_s += dt_s;
        self.motor.latch(self.tick);
        self.encoder.latch(self.tick, self.plant.angle_rad);
        self.grip.latch(self.tick, self.human.z.k_nm_per_rad);
        if self.plant.angle_rad.is_finite() && self.plant.rate_rad_s.is_finite() {
            Ok(())
        } else {
            Err(SimError::NonFinitePlant)
        }
    }

    /// Ticks stepped so far.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// Simulated time, s (the sum of the steps).
    pub fn time_s(&self) -> f64 {
        self.time_s
    }

    /// True wheel state (what the encoder quantises).
    pub fn wheel_state(&self) -> WheelState {
        self.plant
    }

    /// Puts the wheel somewhere (tests, re-initialisation); sensors see it at once.
    pub fn set_wheel_state(&mut self, state: WheelState) {
        self.plant = state;
        self.encoder.latch(self.tick, state.angle_rad);
    }

    /// The simulated human's target as last set.
    pub fn human_target(&self) -> HumanTarget {
        self.human
    }

    /// theta_H now, rad.
    pub fn human_angle_rad(&self) -> f64 {
        self.human.angle_rad + self.human.rate_rad_s * self.human_elapsed_s
    }

    /// Torque the simulated human puts on the wheel now, tau_H = K_H (th_H - th) +
    /// B_H (thd_H - thd), N*m.
    pub fn human_torque_nm(&self) -> f64 {
        interaction_torque_nm(
            &self.human.z,
            self.human_angle_rad(),
            self.human.rate_rad_s,
            &self.plant,
        )
    }

    /// The motor, read-only.
    pub fn motor_ref(&self) -> &SimMotor {
        &self.motor
    }
    /// The encoder, read-only.
    pub fn encoder_ref(&self) -> &SimEncoder {
        &self.encoder
    }
    /// The grip sensor, read-only.
    pub fn grip_ref(&self) -> &SimGrip {
        &self.grip
    }

    /// All three handles at once (disjoint borrows).
    pub fn parts(&mut self) -> (&mut SimMotor, &mut SimEncoder, &mut SimGrip) {
        (&mut self.motor, &mut self.encoder, &mut self.grip)
    }
}

impl DriverSet for SimRig {
    type Motor = SimMotor;
    type Encoder = SimEncoder;
    type Grip = SimGrip;

    fn motor(&mut self) -> &mut SimMotor {
        &mut self.motor
    }
    fn encoder(&mut self) -> &mut SimEncoder {
        &mut self.encoder
    }
    fn grip(&mut self) -> &mut SimGrip {
        &mut self.grip
    }
    fn name(&self) -> &'static str {
        "sim"
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::traits::{Encoder, GripForce, Motor};

    #[test]
    fn reset_to_rest_gives_the_fresh_rig_again() {
        let cfg = SimConfig {
            initial_angle_rad: 0.2,
            ..SimConfig::default()
        };
        let mut fresh = SimRig::new(&cfg).unwrap_or_else(|e| panic!("{e}"));
        let mut used = fresh.clone();
        // Disturb everything: torque, a moving human, noise draws, many ticks.
        used.motor().enable().unwrap_or_else(|e| panic!("{e}"));
        used.motor()
            .set_torque_nm(2.0)
            .unwrap_or_else(|e| panic!("{e}"));
        used.set_human_target(1.0, 0.5, Impedance::new(0.1, 3.0))
            .unwrap_or_else(|e| panic!("{e}"));
        for _ in 0..500 {
            let _ = used.grip().read_n();
            used.step(0.001).unwrap_or_else(|e| panic!("{e}"));
        }
        assert!(
            (used.wheel_state().angle_rad - 0.2).abs() > 1e-3,
            "it moved"
        );
        used.reset_to_rest();
        assert_eq!(used.wheel_state(), fresh.wheel_state());
        assert_eq!(used.human_target(), fresh.human_target());
        assert_eq!(used.motor_ref().motor_torque_nm(), 0.0);
        assert!(used.motor_ref().is_enabled(), "enabled stays as it was");
        assert_eq!(used.tick(), 500, "the tick counter goes on");
        // From here both give the same samples, bit for bit (with the motor at the same
        // command; the fresh one enabled too).
        fresh.motor().enable().unwrap_or_else(|e| panic!("{e}"));
        for _ in 0..200 {
            for r in [&mut used, &mut fresh] {
                r.motor()
                    .set_torque_nm(0.5)
                    .unwrap_or_else(|e| panic!("{e}"));
                r.step(0.001).unwrap_or_else(|e| panic!("{e}"));
            }
            let (a, b) = (used.encoder().read(), fresh.encoder().read());
            assert_eq!(a.ok().map(|r| r.counts), b.ok().map(|r| r.counts));
            let (ga, gb) = (used.grip().read_n(), fresh.grip().read_n());
            assert_eq!(
                ga.ok().map(f64::to_bits),
                gb.ok().map(f64::to_bits),
                "grip noise restarted from the seed"
            );
            assert_eq!(
                used.wheel_state().angle_rad.to_bits(),
                fresh.wheel_state().angle_rad.to_bits()
            );
        }
    }
}
