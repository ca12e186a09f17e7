//! Where the loop's time comes from. The loop only ever asks "what time is it" and "wake me at
//! this absolute deadline"; a [`MonotonicClock`] answers from CLOCK_MONOTONIC and sleeps with
//! `clock_nanosleep(TIMER_ABSTIME)`, a [`ManualClock`] jumps to the deadline at once so a
//! simulated run is deterministic and as fast as the machine allows.
//!
//! Times are nanoseconds since the clock's epoch (when the loop's tick 0 was due).
//!
//! `hscd --rt-spin-us S` makes the monotonic clock sleep only to S µs before a deadline and
//! spin the rest: the wake-up from sleep (tens to hundreds of µs, most of it a halted vCPU or a
//! deep C-state coming back) then happens before the deadline instead of after it, and the
//! tick starts within a clock read of its deadline. It costs S µs of CPU per tick, which is
//! why `--rt-spin-us` needs `--rt-cpu` (the loop alone on its CPU) and at most half a period.

/// What kind of time a clock gives, and so how the loop treats its outputs and input ages.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum ClockMode {
    /// Wall-clock deadlines: a full output queue drops (the loop never waits for the bus) and
    /// an input's age is counted from its bus receive time.
    RealTime,
    /// A clock that never sleeps (simulation): outputs apply back-pressure instead of
    /// dropping, because nobody waits on its deadlines, and an input's age is loop time since
    /// the loop took it in (daemon time).
    Manual,
}

impl ClockMode {
    /// Whether this is [`ClockMode::Manual`].
    pub const fn is_manual(self) -> bool {
        matches!(self, ClockMode::Manual)
    }
}

/// The loop's time source.
pub trait Clock: Send {
    /// Nanoseconds since the epoch.
    fn now_ns(&mut self) -> u64;
    /// Returns once `now_ns() >= deadline_ns` (at once if the deadline has passed).
    fn sleep_until_ns(&mut self, deadline_ns: u64);
    /// The kind of time this clock gives ([`ClockMode`]); the loop run on it takes its mode
    /// from here (`run_loop`).
    fn mode(&self) -> ClockMode;
    /// How long before each deadline the clock spins instead of sleeping (`--rt-spin-us`).
    fn spin_ns(&self) -> u64 {
        0
    }
}

/// Steps by one period per tick without sleeping: `now` is always the last deadline asked for.
#[derive(Debug, Clone, Default)]
pub struct ManualClock {
    now_ns: u64,
}

impl ManualClock {
    /// A clock at 0.
    pub fn new() -> Self {
        Self::default()
    }
}

impl Clock for ManualClock {
    fn now_ns(&mut self) -> u64 {
        self.now_ns
    }

    fn sleep_until_ns(&mut self, deadline_ns: u64) {
        self.now_ns = self.now_ns.max(deadline_ns);
    }

    fn mode(&self) -> ClockMode {
        ClockMode::Manual
    }
}

/// CLOCK_MONOTONIC, epoch = when it was created.
#[derive(Debug, Clone)]
pub struct MonotonicClock {
    epoch: libc::timespec,
    /// Spin this long before each deadline instead of sleeping (0: sleep all the way).
    spin_ns: u64,
}

fn monotonic_now() -> libc::timespec {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists on Linux.
    unsafe {
        libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts);
    }
    ts
}

fn ts_to_ns(ts: &libc::timespec) -> i128 {
    i128::from(ts.tv_sec) * 1_000_000_000 + i128::from(ts.tv_nsec)
}

impl MonotonicClock {
    /// A clock whose epoch is now, sleeping all the way to each deadline.
    pub fn new() -> Self {
        Self::with_spin_ns(0)
    }

    /// A clock whose epoch is now, sleeping to `spin_ns` before each deadline and spinning
    /// from there (`--rt-spin-us`).
    pub fn with_spin_ns(spin_ns: u64) -> Self {
        Self {
            epoch: monotonic_now(),
            spin_ns,
        }
    }

    fn nanosleep_until(&self, deadline_ns: u64) {
        let abs = ts_to_ns(&self.epoch) + i128::from(deadline_ns);
        let target = libc::timespec {
            tv_sec: (abs / 1_000_000_000) as libc::time_t,
            tv_nsec: (abs % 1_000_000_000) as libc::c_long,
        };
        loop {
            // SAFETY: `target` is a valid timespec; a null remainder is allowed with
            // TIMER_ABSTIME (the deadline does not move when a signal interrupts us).
            let rc = unsafe {
                libc::clock_nanosleep(
                    libc::CLOCK_MONOTONIC,
                    libc::TIMER_ABSTIME,
                    &target,
                    std::ptr::null_mut(),
                )
            };
            // EINTR (a signal such as SIGINT arrived): sleep again to the same deadline; the
            // loop sees the stop flag on its next tick.
            if rc != libc::EINTR {
                break;
            }
        }
    }
}

/// Where a wait for `deadline_ns` sleeps to before it spins: None when it is already inside
/// the spin window (or past the deadline) and must not sleep at all.
pub fn sleep_target_ns(now_ns: u64, deadline_ns: u64, spin_ns: u64) -> Option<u64> {
    let wake = deadline_ns.saturating_sub(spin_ns);
    (now_ns < wake).then_some(wake)
}

impl Default for MonotonicClock {
    fn default() -> Self {
        Self::new()
    }
}

impl Clock for MonotonicClock {
    fn now_ns(&mut self) -> u64 {
        let d = ts_to_ns(&monotonic_now()) - ts_to_ns(&self.epoch);
        u64::try_from(d.max(0)).unwrap_or(u64::MAX)
    }

    fn sleep_until_ns(&mut self, deadline_ns: u64) {
        if self.spin_ns == 0 {
            self.nanosleep_until(deadline_ns);
            return;
        }
        if let Some(wake) = sleep_target_ns(self.now_ns(), deadline_ns, self.spin_ns) {
            self.nanosleep_until(wake);
        }
        while self.now_ns() < deadline_ns {
            std::hint::spin_loop();
        }
    }

    fn mode(&self) -> ClockMode {
        ClockMode::RealTime
    }

    fn spin_ns(&self) -> u64 {
        self.spin_ns
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn manual_clock_jumps_to_deadlines_and_never_goes_back() {
        let mut c = ManualClock::new();
        assert_eq!(c.now_ns(), 0);
        c.sleep_until_ns(1_000_000);
        assert_eq!(c.now_ns(), 1_000_000);
        c.sleep_until_ns(500);
        assert_eq!(c.now_ns(), 1_000_000);
        assert_eq!(c.mode(), ClockMode::Manual);
    }

    #[test]
    fn monotonic_clock_sleeps_to_an_absolute_deadline() {
        let mut c = MonotonicClock::new();
        let start = c.now_ns();
        let deadline = start + 3_000_000;
        c.sleep_until_ns(deadline);
        let woke = c.now_ns();
        assert!(woke >= deadline, "woke {woke} before {deadline}");
        assert!(woke < deadline + 200_000_000, "woke far too late: {woke}");
        // A past deadline returns at once.
        let before = c.now_ns();
        c.sleep_until_ns(0);
        assert!(c.now_ns() - before < 50_000_000);
        assert_eq!(c.mode(), ClockMode::RealTime);
    }

    #[test]
    fn spin_window_decides_whether_to_sleep() {
        // Far from the deadline: sleep to the start of the spin window.
        assert_eq!(sleep_target_ns(0, 1_000_000, 200_000), Some(800_000));
        // Inside the window, at its start, or past the deadline: no sleep at all.
        assert_eq!(sleep_target_ns(850_000, 1_000_000, 200_000), None);
        assert_eq!(sleep_target_ns(800_000, 1_000_000, 200_000), None);
        assert_eq!(sleep_target_ns(2_000_000, 1_000_000, 200_000), None);
        // A spin longer than the time since the epoch saturates at 0.
        assert_eq!(sleep_target_ns(0, 100_000, 200_000), None);
        // No spin: sleep to the deadline itself.
        assert_eq!(sleep_target_ns(0, 1_000_000, 0), Some(1_000_000));
    }

    /// This thread's voluntary context switches so far: each sleep is one, a spin none.
    fn voluntary_switches() -> u64 {
        let status = std::fs::read_to_string("/proc/thread-self/status").unwrap_or_default();
        status
            .lines()
            .find_map(|l| l.strip_prefix("voluntary_ctxt_switches:"))
            .and_then(|v| v.trim().parse().ok())
            .unwrap_or_else(|| panic!("no voluntary_ctxt_switches in /proc/thread-self/status"))
    }

    #[test]
    fn spinning_clock_reaches_the_deadline_without_sleeping_inside_the_window() {
        // Spin window longer than the wait: the whole wait is a spin, no context switch asked.
        let mut c = MonotonicClock::with_spin_ns(50_000_000);
        let deadline = c.now_ns() + 5_000_000;
        let before = voluntary_switches();
        c.sleep_until_ns(deadline);
        let woke = c.now_ns();
        let switches = voluntary_switches() - before;
        assert!(woke >= deadline, "woke {woke} before {deadline}");
        assert_eq!(switches, 0, "slept {switches} times inside the spin window");
        // Without a spin window the same wait sleeps (the check above can see a sleep).
        let mut plain = MonotonicClock::new();
        let deadline = plain.now_ns() + 5_000_000;
        let before = voluntary_switches();
        plain.sleep_until_ns(deadline);
        assert!(plain.now_ns() >= deadline);
        assert!(voluntary_switches() > before, "a plain wait must sleep");
        // A wait longer than the window sleeps first, then still never returns early.
        let mut c = MonotonicClock::with_spin_ns(1_000_000);
        let deadline = c.now_ns() + 10_000_000;
        let before = voluntary_switches();
        c.sleep_until_ns(deadline);
        assert!(c.now_ns() >= deadline);
        assert!(voluntary_switches() > before, "slept to the window's start");
    }
}
