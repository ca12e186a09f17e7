//! The loop's device I/O: [`Devices`] owns the driver set, the simulated world's hook, the last
//! sensor samples (with the missed-sample policy), the motor's enable state and the
//! device-specific fault bits; the `LoopCore` methods at the end put it in step with the state
//! machine (faults latched, motor enabled only while torque is allowed) and feed the simulated
//! human its target.

use hsc_drivers::{DriverSet, Encoder, EncoderReading, Error as _, ErrorKind, GripForce, Motor};
use hsc_lcmtypes::hsc::wheel_state_t;

use super::core::LoopCore;
use super::intent::IntentValue;
use super::sim_hook::{SimWorld, WorldHook};
use crate::fault::{FaultKind, FaultSet};
use crate::safety::SafetyOutput;
use crate::state::DaemonState;

/// The driver set and what the loop keeps of it between ticks. Dropping it (the drop guard:
/// whatever happened, a panic unwinding through the loop included) leaves the motor disabled.
#[derive(Debug)]
pub(super) struct Devices<S: DriverSet> {
    drivers: S,
    /// The simulated world behind `drivers` (None on hardware): stepped once per tick.
    world: Option<WorldHook<S>>,
    encoder: EncoderReading,
    encoder_time_s: f64,
    grip_n: f64,
    grip_time_s: f64,
    motor_enabled: bool,
    /// Device-specific FAULT_* bits (MOTOR, ENCODER, GRIP) latched with a DRIVER fault.
    bits: i32,
}

impl<S: DriverSet> Devices<S> {
    /// `drivers`, nothing read yet, the motor taken as disabled, no simulated world.
    pub(super) fn new(drivers: S) -> Self {
        Self {
            drivers,
            world: None,
            encoder: EncoderReading {
                counts: 0,
                angle_rad: 0.0,
            },
            encoder_time_s: 0.0,
            grip_n: 0.0,
            grip_time_s: 0.0,
            motor_enabled: false,
            bits: 0,
        }
    }

    /// The simulated world's hook (None: hardware).
    pub(super) fn set_world(&mut self, world: Option<WorldHook<S>>) {
        self.world = world;
    }

    /// The simulated world, if there is one.
    pub(super) fn world(&mut self) -> Option<&mut dyn SimWorld> {
        let hook = self.world?;
        Some(hook.world(&mut self.drivers))
    }

    /// The driver set itself.
    pub(super) fn drivers_mut(&mut self) -> &mut S {
        &mut self.drivers
    }

    /// The last encoder sample.
    pub(super) fn encoder(&self) -> EncoderReading {
        self.encoder
    }

    /// Age of the last encoder sample at `now_s`, s.
    pub(super) fn encoder_age_s(&self, now_s: f64) -> f64 {
        (now_s - self.encoder_time_s).max(0.0)
    }

    /// The last grip force, N.
    pub(super) fn grip_n(&self) -> f64 {
        self.grip_n
    }

    /// No grip sample for more than `timeout_s` at `now_s`.
    fn grip_late(&self, now_s: f64, timeout_s: f64) -> bool {
        now_s - self.grip_time_s > timeout_s
    }

    /// FAULT_* bits of the devices that failed since the last acknowledgement.
    pub(super) fn bits(&self) -> i32 {
        self.bits
    }

    /// An acknowledged fault clears them.
    pub(super) fn clear_bits(&mut self) {
        self.bits = 0;
    }

    /// Encoder and grip force at `now_s`. A missed sample (an encoder timeout; a grip reading
    /// out of range, timed out or NaN) keeps the last one — the watchdogs decide when that is
    /// a fault; any other encoder error is a DRIVER fault (FAULT_ENCODER).
    pub(super) fn read(&mut self, now_s: f64, faults: &mut FaultSet) {
        match self.drivers.encoder().read() {
            Ok(r) => {
                self.encoder = r;
                self.encoder_time_s = now_s;
            }
            Err(e) if e.kind() == ErrorKind::Timeout => {}
            Err(_) => {
                faults.insert(FaultKind::Driver);
                self.bits |= wheel_state_t::FAULT_ENCODER;
            }
        }
        match self.drivers.grip().read_n() {
            Ok(f) if f.is_finite() => {
                self.grip_n = f;
                self.grip_time_s = now_s;
            }
            _ => {}
        }
    }

    /// Enables the motor unless it is; a refusal sets FAULT_MOTOR and is returned.
    fn enable_motor(&mut self) -> Result<(), ()> {
        if self.motor_enabled {
            return Ok(());
        }
        if self.drivers.motor().enable().is_ok() {
            self.motor_enabled = true;
            Ok(())
        } else {
            self.bits |= wheel_state_t::FAULT_MOTOR;
            Err(())
        }
    }

    /// Torque 0 and the motor disabled, if it is enabled.
    pub(super) fn disable_motor(&mut self) {
        if self.motor_enabled {
            let m = self.drivers.motor();
            let _ = m.set_torque_nm(0.0);
            let _ = m.disable();
            self.motor_enabled = false;
        }
    }

    /// Torque 0 and the motor disabled, whatever the loop thinks its state is (shutdown).
    pub(super) fn force_disable(&mut self) {
        self.motor_enabled = true;
        self.disable_motor();
    }

    /// Commands `torque_nm`; an error sets FAULT_MOTOR and is returned.
    fn write_torque(&mut self, torque_nm: f64) -> Result<(), ()> {
        self.drivers.motor().set_torque_nm(torque_nm).map_err(|_| {
            self.bits |= wheel_state_t::FAULT_MOTOR;
        })
    }
}

impl<S: DriverSet> Drop for Devices<S> {
    /// The drop guard: the motor ends disabled.
    fn drop(&mut self) {
        let m = self.drivers.motor();
        let _ = m.set_torque_nm(0.0);
        let _ = m.disable();
    }
}

impl<S: DriverSet> LoopCore<S> {
    /// Encoder and grip force this tick; a driver error or (once the loop is up) a grip
    /// timeout goes into `faults`.
    pub(super) fn read_sensors(&mut self, faults: &mut FaultSet) {
        self.dev.read(self.now.s, faults);
        if self.sm.state() != DaemonState::Init
            && self.dev.grip_late(self.now.s, self.p.grip_timeout_s)
        {
            faults.insert(FaultKind::GripTimeout);
        }
    }

    /// Simulated set: the human acts toward theta_H through Z_H — or, while HSC_SIM_HUMAN is
    /// fresh (`road.rs`), toward that message's target through its Z_H (the controller's
    /// theta_H preview and Z_H stay those of HSC_HUMAN_INTENT / the grip sensor).
    pub(super) fn feed_simulated_human(&mut self, human: IntentValue, faults: &mut FaultSet) {
        if let Some(t) = self.sim_target_now() {
            if let Some(rig) = self.dev.world()
                && rig
                    .set_human_target(t.angle_rad, t.rate_rad_s, t.z_h)
                    .is_err()
            {
                faults.insert(FaultKind::Driver);
            }
            return;
        }
        let have_target = self.trial.scripted() || self.intents.human().is_some();
        if !have_target {
            return;
        }
        let k = self.current_sample();
        let z_h = match (self.trial.scenario(), self.intents.z_h()) {
            (Some(sc), _) => sc.z_h_at(k as usize),
            (None, Some(z)) => z,
            (None, None) => return,
        };
        if let Some(rig) = self.dev.world()
            && rig
                .set_human_target(human.angle_rad, human.rate_rad_s, z_h)
                .is_err()
        {
            faults.insert(FaultKind::Driver);
        }
    }

    /// Writes the safety stage's torque (0 unless the state allows torque); returns what was
    /// applied. A motor error latches a DRIVER fault and disables the motor on this tick.
    pub(super) fn drive_motor(&mut self, out: &SafetyOutput) -> f64 {
        self.enable_motor_if_needed();
        if !self.sm.state().torque_enabled() {
            self.dev.disable_motor();
            return 0.0;
        }
        // The safety stage guarantees finiteness; this is the last line against NaN anyway.
        let torque = if out.torque_nm.is_finite() {
            out.torque_nm
        } else {
            0.0
        };
        match self.dev.write_torque(torque) {
            Ok(()) => torque,
            Err(()) => {
                self.apply_faults(FaultSet::only(FaultKind::Driver));
                self.active_faults.insert(FaultKind::Driver);
                self.dev.disable_motor();
                0.0
            }
        }
    }

    /// Enables the motor when the state allows torque; a refusal latches a DRIVER fault.
    pub(super) fn enable_motor_if_needed(&mut self) {
        if !self.sm.state().torque_enabled() {
            return;
        }
        if self.dev.enable_motor().is_err() {
            self.apply_faults(FaultSet::only(FaultKind::Driver));
        }
    }

    /// Advances the simulated world by one period (nothing on hardware); an error latches a
    /// DRIVER fault.
    pub(super) fn step_world(&mut self) {
        let dt = self.p.period_s();
        let failed = self.dev.world().is_some_and(|rig| rig.step(dt).is_err());
        if failed {
            self.apply_faults(FaultSet::only(FaultKind::Driver));
        }
    }
}
