//! The simulated world behind a driver set, as the loop drives it: the simulated human's
//! target, one plant step per tick, and back to rest when a lockstep trial resets the world.
//! A hardware world advances itself, so a core on hardware has no hook.
//!
//! The driver traits know nothing of it: whoever builds a [`super::LoopCore`] on a simulated
//! set passes a [`WorldHook`] (`LoopCore::set_world`), the function that finds the world inside
//! the set ([`WorldHook::sim_rig`] for `hsc_drivers::SimRig`, which is both).

use std::fmt;

use hsc_control::Impedance;
use hsc_drivers::{SimError, SimRig};

/// What the loop asks of a simulated world.
pub trait SimWorld {
    /// The simulated human acts toward `angle_rad` (moving on at `rate_rad_s`) through `z_h`
    /// until the next call.
    fn set_human_target(
        &mut self,
        angle_rad: f64,
        rate_rad_s: f64,
        z_h: Impedance,
    ) -> Result<(), SimError>;
    /// Advances the world by `dt_s` (after the motor command of the tick).
    fn step(&mut self, dt_s: f64) -> Result<(), SimError>;
    /// Puts the world back to rest (a lockstep ARM or START_TRIAL).
    fn reset_to_rest(&mut self);
}

impl SimWorld for SimRig {
    fn set_human_target(
        &mut self,
        angle_rad: f64,
        rate_rad_s: f64,
        z_h: Impedance,
    ) -> Result<(), SimError> {
        SimRig::set_human_target(self, angle_rad, rate_rad_s, z_h)
    }
    fn step(&mut self, dt_s: f64) -> Result<(), SimError> {
        SimRig::step(self, dt_s)
    }
    fn reset_to_rest(&mut self) {
        SimRig::reset_to_rest(self);
    }
}

/// How a loop on driver set `S` reaches the simulated world inside it.
pub struct WorldHook<S>(fn(&mut S) -> &mut dyn SimWorld);

impl<S> WorldHook<S> {
    /// A hook from the function that borrows the world out of the set.
    pub fn new(world: fn(&mut S) -> &mut dyn SimWorld) -> Self {
        WorldHook(world)
    }

    /// The world inside `set`.
    pub fn world<'a>(&self, set: &'a mut S) -> &'a mut dyn SimWorld {
        (self.0)(set)
    }
}

impl WorldHook<SimRig> {
    /// The simulated set: the rig is its own world.
    pub fn sim_rig() -> Self {
        WorldHook(|rig| rig)
    }
}

impl<S> Clone for WorldHook<S> {
    fn clone(&self) -> Self {
        *self
    }
}

impl<S> Copy for WorldHook<S> {}

impl<S> fmt::Debug for WorldHook<S> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str("WorldHook")
    }
}
