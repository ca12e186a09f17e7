//! The in-crate tests' loop: a `LoopCore` on the default config and the simulated set, with
//! `Shared` queues sized for the test (wheel-state queue of `wheel_capacity`).

use std::sync::Arc;

use hsc_control::Controller;
use hsc_drivers::{FaultPlan, SimRig};

use super::core::LoopCore;
use super::io::Shared;
use super::params::{LoopParams, controller_config, sim_config};
use crate::config::Config;

pub(super) fn sim_core(wheel_capacity: usize) -> (LoopCore<SimRig>, Arc<Shared>) {
    let cfg = Config::default();
    let rig = SimRig::new(&sim_config(&cfg, FaultPlan::default()))
        .unwrap_or_else(|e| panic!("sim rig: {e}"));
    let controller =
        Controller::new(controller_config(&cfg)).unwrap_or_else(|e| panic!("controller: {e:?}"));
    let shared = Arc::new(Shared::new(wheel_capacity));
    let params = LoopParams::from_config(&cfg, None);
    let mut core = LoopCore::new(&cfg, params, rig, controller, None, shared.clone(), 0);
    core.set_world(Some(super::WorldHook::sim_rig()));
    (core, shared)
}
