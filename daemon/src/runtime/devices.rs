//! The loop's side of the drivers: sensors (with the missed-sample policy), the simulated
//! human's target, the motor (enable/disable in step with the state machine) and the
//! simulated world's step.

use hsc_drivers::{DriverSet, Encoder, Error as _, ErrorKind, GripForce, Motor};
use hsc_lcmtypes::hsc::wheel_state_t;

use super::core::LoopCore;
use super::intent::IntentValue;
use crate::safety::{FaultKind, FaultSet, SafetyOutput};
use crate::state::DaemonState;

impl<S: DriverSet> LoopCore<S> {
    pub(super) fn read_sensors(&mut self, faults: &mut FaultSet) {
        match self.drivers.encoder().read() {
            Ok(r) => {
                self.encoder = r;
                self.encoder_time_s = self.now_s;
            }
            // A missed sample: the encoder watchdog (safety stage) decides when it is a fault.
            Err(e) if e.kind() == ErrorKind::Timeout => {}
            Err(_) => {
                faults.insert(FaultKind::Driver);
                self.device_bits |= wheel_state_t::FAULT_ENCODER;
            }
        }
        match self.drivers.grip().read_n() {
            Ok(f) if f.is_finite() => {
                self.grip_n = f;
                self.grip_time_s = self.now_s;
            }
            // Out of range, timeout or NaN: a missed sample; the grip watchdog below decides.
            _ => {}
        }
        if self.sm.state() != DaemonState::Init
            && self.now_s - self.grip_time_s > self.p.grip_timeout_s
        {
            faults.insert(FaultKind::GripTimeout);
        }
    }

    /// Simulated set: the human acts toward theta_H through Z_H — or, while HSC_SIM_HUMAN is
    /// fresh (`road.rs`), toward that message's target through its Z_H (the controller's
    /// theta_H preview and Z_H stay those of HSC_HUMAN_INTENT / the grip sensor).
    pub(super) fn feed_simulated_human(&mut self, human: IntentValue, faults: &mut FaultSet) {
        if let Some(t) = self.sim_target_now() {
            if let Some(rig) = self.sim_world()
                && rig
                    .set_human_target(t.angle_rad, t.rate_rad_s, t.z_h)
                    .is_err()
            {
                faults.insert(FaultKind::Driver);
            }
            return;
        }
        let have_target = self.scenario.is_some() || self.intents.human().is_some();
        if !have_target {
            return;
        }
        let k = self.current_sample();
        let z_h = match (&self.scenario, self.intents.z_h()) {
            (Some(sc), _) => sc.z_h_at(k as usize),
            (None, Some(z)) => z,
            (None, None) => return,
        };
        if let Some(rig) = self.sim_world()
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
            self.disable_motor();
            return 0.0;
        }
        // The safety stage guarantees finiteness; this is the last line against NaN anyway.
        let torque = if out.torque_nm.is_finite() {
            out.torque_nm
        } else {
            0.0
        };
        match self.drivers.motor().set_torque_nm(torque) {
            Ok(()) => torque,
            Err(_) => {
                self.device_bits |= wheel_state_t::FAULT_MOTOR;
                let mut f = FaultSet::EMPTY;
                f.insert(FaultKind::Driver);
                self.apply_faults(f);
                self.active_faults.insert(FaultKind::Driver);
                self.disable_motor();
                0.0
            }
        }
    }

    pub(super) fn enable_motor_if_needed(&mut self) {
        if self.motor_enabled || !self.sm.state().torque_enabled() {
            return;
        }
        if self.drivers.motor().enable().is_ok() {
            self.motor_enabled = true;
        } else {
            self.device_bits |= wheel_state_t::FAULT_MOTOR;
            self.apply_faults(FaultSet::only(FaultKind::Driver));
        }
    }

    pub(super) fn disable_motor(&mut self) {
        if self.motor_enabled {
            let m = self.drivers.motor();
            let _ = m.set_torque_nm(0.0);
            let _ = m.disable();
            self.motor_enabled = false;
        }
    }

    pub(super) fn step_world(&mut self) {
        let dt = self.p.period_s();
        let failed = self.sim_world().is_some_and(|rig| rig.step(dt).is_err());
        if failed {
            self.apply_faults(FaultSet::only(FaultKind::Driver));
        }
    }
}
