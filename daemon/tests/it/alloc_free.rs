//! The loop never touches the allocator: a counting global allocator watches every `tick` of a
//! simulated paper run (controller steps, trial commands with controller handover, telemetry,
//! status, events) after the first tick.

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::sync::Arc;

use hsc_control::{Controller, ControllerConfig};
use hsc_daemon::config::Config;
use hsc_daemon::runtime::io::{CommandKind, LoopCommand, Shared, TrialParams};
use hsc_daemon::runtime::{LoopCore, LoopParams, controller_config, sim_config};
use hsc_drivers::{FaultPlan, SimRig};

struct Counting;

thread_local! {
    static WATCH: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<u64> = const { Cell::new(0) };
}

fn note() {
    // try_with: the thread-locals may be gone during thread teardown.
    let _ = WATCH.try_with(|w| {
        if w.get() {
            let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        }
    });
}

// SAFETY: forwards to the system allocator; only counts.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, l: Layout) -> *mut u8 {
        note();
        // SAFETY: same contract as ours.
        unsafe { System.alloc(l) }
    }
    unsafe fn dealloc(&self, p: *mut u8, l: Layout) {
        note();
        // SAFETY: same contract as ours.
        unsafe { System.dealloc(p, l) }
    }
    unsafe fn realloc(&self, p: *mut u8, l: Layout, n: usize) -> *mut u8 {
        note();
        // SAFETY: same contract as ours.
        unsafe { System.realloc(p, l, n) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn command(seq: i64, kind: CommandKind, controller: Option<Box<Controller>>) -> LoopCommand {
    LoopCommand {
        seq,
        command: 0,
        verdict: Ok(kind),
        params: controller.as_ref().map(|_| TrialParams {
            condition: hsc_control::Condition::Adaptive,
            eps_nm: 0.2,
            solver: hsc_control::Solver::Clamp,
            fixed_z_a: hsc_control::Impedance::new(0.01, 1.0),
            trial_id: 2,
        }),
        controller,
        recv_utime: 0,
        utime: 0,
    }
}

#[test]
fn ticks_do_not_allocate() {
    let cfg = Config::default();
    let sc = hsc_daemon::app::sim_scenario("paper-noncoop", &cfg).unwrap_or_else(|| panic!());
    let rig = SimRig::new(&sim_config(&cfg, FaultPlan::new())).unwrap_or_else(|e| panic!("{e}"));
    let ctl = Controller::new(controller_config(&cfg)).unwrap_or_else(|e| panic!("{e}"));
    let shared = Arc::new(Shared::new(100_000));
    let params = LoopParams::from_config(&cfg, None);
    let mut core = LoopCore::new(&cfg, params, rig, ctl, Some(sc), shared.clone(), 0);
    core.set_world(Some(hsc_daemon::runtime::WorldHook::sim_rig()));
    core.tick(0, 0, 0);
    let new_ctl = || {
        let c = ControllerConfig {
            eps_nm: 0.2,
            ..controller_config(&cfg)
        };
        Some(Box::new(
            Controller::new(c).unwrap_or_else(|e| panic!("{e}")),
        ))
    };
    // The counter does see allocations.
    WATCH.with(|w| w.set(true));
    drop(std::hint::black_box(vec![1u8; 16]));
    WATCH.with(|w| w.set(false));
    assert_eq!(COUNT.with(|c| c.replace(0)), 2, "alloc + dealloc");
    let mut allocations = 0;
    for t in 1..5000u64 {
        match t {
            // Stop, start with a new controller (handover), a refused start that still
            // carries one (retired unused), a refused ARM.
            1000 => assert!(
                shared
                    .inputs
                    .commands
                    .push(command(1, CommandKind::StopTrial, None))
                    .is_ok()
            ),
            1001 => assert!(
                shared
                    .inputs
                    .commands
                    .push(command(2, CommandKind::StartTrial, new_ctl()))
                    .is_ok()
            ),
            1002 => {
                let c = [
                    command(3, CommandKind::StartTrial, new_ctl()),
                    command(4, CommandKind::Arm, None),
                ];
                for c in c {
                    assert!(shared.inputs.commands.push(c).is_ok());
                }
            }
            1500 => assert!(
                shared
                    .inputs
                    .commands
                    .push(command(5, CommandKind::Ping, None))
                    .is_ok()
            ),
            _ => {}
        }
        WATCH.with(|w| w.set(true));
        core.tick(t, t * 1_000_000, t * 1_000_000);
        WATCH.with(|w| w.set(false));
        allocations += COUNT.with(|c| c.replace(0));
        // The publisher's side, outside the watched region.
        let o = &shared.outputs;
        while o.wheel.pop().is_some() {}
        while o.authority.pop().is_some() {}
        while o.events.pop().is_some() {}
        while o.status.pop().is_some() {}
        while o.applied.pop().is_some() {}
        while shared.inputs.retired.pop().is_some() {}
    }
    assert_eq!(allocations, 0, "allocator calls inside ticks");
    assert_eq!(core.state(), hsc_daemon::state::DaemonState::Running);
}
