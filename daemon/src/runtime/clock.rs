//! Where the loop's time comes from. The loop only ever asks "what time is it" and "wake me at
//! this absolute deadline"; a [`MonotonicClock`] answers from CLOCK_MONOTONIC and sleeps with
//! `clock_nanosleep(TIMER_ABSTIME)`, a [`ManualClock`] jumps to the deadline at once so a
//! simulated run is deterministic and as fast as the machine allows.
//!
//! Times are nanoseconds since the clock's epoch (when the loop's tick 0 was due).

/// The loop's time source.
pub trait Clock: Send {
    /// Nanoseconds since the epoch.
    fn now_ns(&mut self) -> u64;
    /// Returns once `now_ns() >= deadline_ns` (at once if the deadline has passed).
    fn sleep_until_ns(&mut self, deadline_ns: u64);
    /// True for a clock that never sleeps (simulation): the loop may then apply back-pressure
    /// instead of dropping telemetry, because nobody waits on its deadlines.
    fn is_manual(&self) -> bool;
}

/// Steps by one period per tick without sleeping: `now` is always the last deadline asked for.
#[derive(Debug, Clone, Default)]
pub struct ManualClock {
    now_ns: u64,
}

impl ManualClock {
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

    fn is_manual(&self) -> bool {
        true
    }
}

/// CLOCK_MONOTONIC, epoch = when it was created.
#[derive(Debug, Clone)]
pub struct MonotonicClock {
    epoch: libc::timespec,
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
    /// A clock whose epoch is now.
    pub fn new() -> Self {
        Self {
            epoch: monotonic_now(),
        }
    }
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

    fn is_manual(&self) -> bool {
        false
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
        assert!(c.is_manual());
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
        assert!(!c.is_manual());
    }
}
