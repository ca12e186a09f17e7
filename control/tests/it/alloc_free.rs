//! Proves `Controller::step` never touches the allocator after `new`, for both solvers and with
//! the solver comparison on. The counting `#[global_allocator]` here is the allocator of the
//! whole integration-test binary, but it counts only on the thread that armed it (thread-local
//! flag and count), so the other modules' tests, running on their own threads meanwhile, cannot
//! disturb the count.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers may panic

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;

use hsc_control::{Controller, ControllerConfig, Impedance, Solver};

struct Counting;

thread_local! {
    static ARMED: Cell<bool> = const { Cell::new(false) };
    static COUNT: Cell<usize> = const { Cell::new(0) };
}

fn note() {
    // try_with: the allocator may run during thread teardown, after the TLS is gone.
    let _ = ARMED.try_with(|a| {
        if a.get() {
            let _ = COUNT.try_with(|c| c.set(c.get() + 1));
        }
    });
}

// SAFETY: every call is forwarded unchanged to the system allocator; we only count.
unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: same contract as ours.
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        note();
        // SAFETY: same contract as ours.
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn alloc_zeroed(&self, layout: Layout) -> *mut u8 {
        note();
        // SAFETY: same contract as ours.
        unsafe { System.alloc_zeroed(layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        note();
        // SAFETY: same contract as ours.
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static GLOBAL: Counting = Counting;

fn allocations_during(f: impl FnOnce()) -> usize {
    COUNT.with(|c| c.set(0));
    ARMED.with(|a| a.set(true));
    f();
    ARMED.with(|a| a.set(false));
    COUNT.with(|c| c.get())
}

fn run_steps(cfg: ControllerConfig) {
    let mut ctl = Controller::new(cfg).unwrap();
    let np = cfg.np;
    // Previews and results are prepared outside the armed region.
    let mut th_h = vec![0.0; np + 1];
    let mut th_a = vec![0.0; np + 1];
    let mut z_a = Impedance::new(0.01, 1.0);
    let mut outputs = 0usize;
    let mut z_h = Impedance::new(0.01, 1.0);
    for k in 0..300usize {
        for j in 0..=np {
            let t = (k + j) as f64 * 0.1;
            th_h[j] = 0.3 * (2.0 * std::f64::consts::PI * t / 14.0).sin();
            th_a[j] = if k % 2 == 0 { th_h[j] } else { -th_h[j] };
        }
        z_h.k_nm_per_rad = if k < 80 { 1.0 } else { 0.05 };
        let n = allocations_during(|| {
            let out = ctl.step(z_a, z_h, &th_h, &th_a).unwrap();
            z_a = out.z_a_next;
            outputs += out.iterations;
        });
        assert_eq!(n, 0, "step {k} allocated {n} times ({cfg:?})");
    }
    // Errors are allocation-free too (the daemon may hit them every tick).
    let short = [0.0; 3];
    let n = allocations_during(|| {
        assert!(ctl.step(z_a, z_h, &short, &short).is_err());
    });
    assert_eq!(n, 0);
    assert!(outputs > 0);
}

#[test]
fn counter_detects_allocation() {
    let n = allocations_during(|| drop(std::hint::black_box(vec![1u8; 16])));
    assert!(n >= 1, "the counting allocator must see a Vec allocation");
}

#[test]
fn clamp_step_is_allocation_free() {
    run_steps(ControllerConfig::default());
}

#[test]
fn bounded_step_with_comparison_is_allocation_free() {
    run_steps(ControllerConfig {
        solver: Solver::Bounded,
        z_max: Some(Impedance::new(2.0, 5.0)),
        compare_solvers: true,
        ..ControllerConfig::default()
    });
    run_steps(ControllerConfig {
        z_max: Some(Impedance::new(2.0, 5.0)),
        compare_solvers: true,
        ..ControllerConfig::default()
    });
}
