//! `--realtime`: what the loop thread asks the OS for, and what it got. Each request is tried on
//! its own; a refusal (no CAP_SYS_NICE, RLIMIT_MEMLOCK too small) is reported, never fatal, so
//! the rig still runs plain on a developer machine and says so in HSC_STATUS.

/// Bits of `status_t.realtime_flags` (`RT_*` in status_t.lcm).
pub const RT_REQUESTED: i32 = 1;
/// The loop thread runs under SCHED_FIFO at [`FIFO_PRIORITY`].
pub const RT_SCHED_FIFO: i32 = 2;
/// `mlockall(MCL_CURRENT | MCL_FUTURE)` succeeded: no page of the process is paged out.
pub const RT_MLOCKALL: i32 = 4;
/// The loop thread's timer slack is 1 ns (`PR_SET_TIMERSLACK`).
pub const RT_TIMER_SLACK: i32 = 8;
/// [`PREFAULT_STACK_BYTES`] of the loop's stack were touched before the first tick.
pub const RT_PREFAULT: i32 = 16;
/// The loop thread is pinned to one CPU (`--rt-cpu`).
pub const RT_CPU_PINNED: i32 = 32;
/// The loop spins before each deadline (`--rt-spin-us` > 0).
pub const RT_SPIN: i32 = 64;

/// SCHED_FIFO priority of the loop thread: above ordinary FIFO work and PREEMPT_RT's threaded
/// IRQs (50), below the kernel's own per-CPU watchdog/migration threads (99).
pub const FIFO_PRIORITY: i32 = 80;

/// Stack the loop prefaults so its first deep call never page-faults mid-tick.
pub const PREFAULT_STACK_BYTES: usize = 256 * 1024;

/// What `--realtime` asked for and what the OS granted.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct RealtimeReport {
    /// `--realtime` was given; every other flag is false without it.
    pub requested: bool,
    /// SCHED_FIFO was granted ([`RT_SCHED_FIFO`]).
    pub sched_fifo: bool,
    /// `mlockall` was granted ([`RT_MLOCKALL`]).
    pub mlockall: bool,
    /// The timer slack was set ([`RT_TIMER_SLACK`]).
    pub timer_slack: bool,
    /// The stack was prefaulted ([`RT_PREFAULT`]).
    pub prefault: bool,
    /// `--rt-cpu`: the CPU the loop thread is pinned to (alone), if pinning succeeded.
    pub pinned_cpu: Option<usize>,
    /// `--rt-spin-us`: the loop spins this long before each deadline (0: it sleeps to it).
    pub spin_us: u32,
}

impl RealtimeReport {
    /// `status_t.realtime_flags`.
    pub fn flags(&self) -> i32 {
        let mut f = 0;
        for (on, bit) in [
            (self.requested, RT_REQUESTED),
            (self.sched_fifo, RT_SCHED_FIFO),
            (self.mlockall, RT_MLOCKALL),
            (self.timer_slack, RT_TIMER_SLACK),
            (self.prefault, RT_PREFAULT),
            (self.pinned_cpu.is_some(), RT_CPU_PINNED),
            (self.spin_us > 0, RT_SPIN),
        ] {
            if on {
                f |= bit;
            }
        }
        f
    }

    /// One line for the log: what was granted and what was not.
    pub fn describe(&self) -> String {
        let mut pinned = self
            .pinned_cpu
            .map_or(String::new(), |c| format!("; loop thread alone on CPU {c}"));
        if self.spin_us > 0 {
            pinned += &format!(
                ", spinning the last {} µs before each deadline",
                self.spin_us
            );
        }
        if !self.requested {
            return format!("realtime not requested (plain scheduling){pinned}");
        }
        let yn = |b: bool| if b { "yes" } else { "NO" };
        format!(
            "realtime: SCHED_FIFO {} (prio {FIFO_PRIORITY}), mlockall {}, timer slack 1 ns {}, stack prefault {}",
            yn(self.sched_fifo),
            yn(self.mlockall),
            yn(self.timer_slack),
            yn(self.prefault)
        ) + &pinned
    }
}

/// Applies the realtime requests to the calling thread (call it on the loop thread, before the
/// first tick). Without `requested` it does nothing.
pub fn setup_current_thread(requested: bool) -> RealtimeReport {
    let mut r = RealtimeReport {
        requested,
        ..RealtimeReport::default()
    };
    if !requested {
        return r;
    }
    // Lock first so the prefaulted stack stays resident.
    // SAFETY: plain syscall wrappers with valid constant arguments.
    r.mlockall = unsafe { libc::mlockall(libc::MCL_CURRENT | libc::MCL_FUTURE) } == 0;
    // The default 50 µs slack dominates wake-up lateness (design.md §3).
    // SAFETY: PR_SET_TIMERSLACK takes one unsigned long argument.
    r.timer_slack =
        unsafe { libc::prctl(libc::PR_SET_TIMERSLACK, 1 as libc::c_ulong, 0, 0, 0) } == 0;
    let param = libc::sched_param {
        sched_priority: FIFO_PRIORITY,
    };
    // SAFETY: `param` is valid for the call; pthread_self is always a valid thread.
    r.sched_fifo =
        unsafe { libc::pthread_setschedparam(libc::pthread_self(), libc::SCHED_FIFO, &param) } == 0;
    r.prefault = prefault_stack();
    r
}

/// Touches `PREFAULT_STACK_BYTES` of stack so the pages exist (and, with mlockall, stay).
#[inline(never)]
fn prefault_stack() -> bool {
    let mut buf = [0u8; PREFAULT_STACK_BYTES];
    // One write per page is enough; black_box keeps the optimiser from removing the buffer.
    for i in (0..PREFAULT_STACK_BYTES).step_by(4096) {
        buf[i] = 1;
    }
    std::hint::black_box(&mut buf);
    true
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn not_requested_asks_for_nothing() {
        let r = setup_current_thread(false);
        assert_eq!(r, RealtimeReport::default());
        assert_eq!(r.flags(), 0);
    }

    #[test]
    fn requested_reports_each_grant_in_its_bit() {
        // Run on a scratch thread: whatever is granted must not leak into the test harness.
        let r = std::thread::spawn(|| setup_current_thread(true))
            .join()
            .unwrap_or_default();
        assert!(r.requested && r.prefault);
        assert_eq!(r.flags() & RT_REQUESTED, RT_REQUESTED);
        assert_eq!(r.flags() & RT_SCHED_FIFO != 0, r.sched_fifo);
        assert_eq!(r.flags() & RT_MLOCKALL != 0, r.mlockall);
        assert!(r.describe().starts_with("realtime:"));
        // mlockall is process-wide: undo it so the rest of the test binary is unaffected.
        // SAFETY: plain syscall.
        unsafe {
            libc::munlockall();
        }
    }
}
