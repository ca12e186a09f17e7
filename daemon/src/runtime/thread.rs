//! The loop thread: absolute deadlines (tick n is due at n·period after the epoch, whatever
//! happened before, so lateness never accumulates), one [`LoopCore::tick`] per period, and a
//! clean stop on the shared stop flag or after `max_ticks`.

use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::thread::JoinHandle;
use std::time::Instant;

use hsc_drivers::DriverSet;

use super::clock::Clock;
use super::core::{LoopCore, LoopSummary};
use super::io::Shared;
use super::realtime;

/// Runs ticks until the stop flag is set or `max_ticks` ticks have run; then shuts the core
/// down (torque 0, motor disabled) and returns the summary.
pub fn run_loop<S: DriverSet, C: Clock>(core: &mut LoopCore<S>, clock: &mut C) -> LoopSummary {
    let period = core.params().period_ns;
    let max_ticks = core.params().max_ticks;
    // The clock says how outputs and input ages behave, whatever the config named.
    core.set_clock_mode(clock.mode());
    let shared: Arc<Shared> = core.shared.clone();
    if core.ls.on() {
        // Lockstep (manual clock only): the bus tasks wake this thread from its lockstep waits.
        // On the real-time clock nothing is registered and the bus tasks wake nobody.
        shared.inputs.wake_loop.register_current();
    }
    let mut tick: u64 = 0;
    loop {
        if shared.stop.load(Ordering::Acquire) || max_ticks.is_some_and(|m| tick >= m) {
            break;
        }
        let scheduled = tick * period;
        if tick > 0 {
            // `--lockstep-hold`: between trials, wait here (not ticking) for a reason to tick.
            core.hold_wait(scheduled);
            if shared.stop.load(Ordering::Acquire) {
                break;
            }
        }
        clock.sleep_until_ns(scheduled);
        let actual = clock.now_ns();
        // Compute time from the OS clock even under the manual clock (the benchmark's "worst
        // tick"); overruns from the loop's own clock (never under the manual one).
        let work = Instant::now();
        core.tick(tick, scheduled, actual);
        let compute_ns = u64::try_from(work.elapsed().as_nanos()).unwrap_or(u64::MAX);
        let done = clock.now_ns();
        core.record_work(compute_ns, done > scheduled + period);
        tick += 1;
    }
    if tick > 0 {
        core.now.tick = tick - 1;
    }
    core.shutdown()
}

/// Spawns the loop thread ("hscd-rt"): pins it to `cpu` (`--rt-cpu`, see [`super::affinity`]),
/// applies `--realtime` on it, runs the loop, marks `loop_done`. The core (and with it the
/// motor's drop guard) lives and dies on that thread.
pub fn spawn<S, C>(
    core: LoopCore<S>,
    mut clock: C,
    realtime_requested: bool,
    cpu: Option<usize>,
) -> std::io::Result<JoinHandle<LoopSummary>>
where
    S: DriverSet + 'static,
    C: Clock + 'static,
{
    std::thread::Builder::new()
        .name("hscd-rt".into())
        // Room for the prefaulted region plus the tick's own frames.
        .stack_size(realtime::PREFAULT_STACK_BYTES * 4)
        .spawn(move || {
            // Marks the loop done even when a tick panics, so the bus side never waits forever.
            // Declared before the core so that it drops after it (motor disabled first).
            struct Done(Arc<Shared>);
            impl Drop for Done {
                fn drop(&mut self) {
                    self.0.loop_done.store(true, Ordering::Release);
                }
            }
            let _done = Done(core.shared.clone());
            let mut core = core;
            let mut report = realtime::setup_current_thread(realtime_requested);
            if let Some(c) = cpu {
                match super::affinity::pin_current_thread(&[c]) {
                    Ok(()) => report.pinned_cpu = Some(c),
                    Err(e) => tracing::warn!(cpu = c, "--rt-cpu: pinning the loop thread: {e}"),
                }
            }
            report.spin_us = u32::try_from(clock.spin_ns() / 1000).unwrap_or(u32::MAX);
            tracing::info!("{}", report.describe());
            core.set_realtime(report);
            run_loop(&mut core, &mut clock)
        })
}
