//! Lockstep with the daemon's clock (pure): script time follows the daemon's loop time as its
//! HSC_WHEEL_STATE reports it, not the wall clock, so a daemon on `loop.clock = manual`
//! (running faster or slower than real time) still gets one intent per Ts of its own time.
//!
//! The daemon stamps `wheel_state_t.utime = epoch + actual_ns / 1000` (publish.rs), so its
//! timeline's epoch is `utime − actual_ns / 1000`, exactly. Script time 0 is the first tick
//! seen, minus `--start-at`; a frame is due whenever the tick enters a new Ts sample of script
//! time, and its preview is stamped on the daemon's timeline (epoch + loop time), which is how
//! the daemon aligns a preview sent with `preview_start_sample = -1`.

/// What one new sample asks to send.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Due {
    /// Script time of the tick, s.
    pub t_s: f64,
    /// Daemon-timeline µs of script time 0 (pass to `Plan::frame` as `origin_utime`).
    pub origin_utime: i64,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Origin {
    epoch_utime: i64,
    /// Loop time of script time 0, ns (may be negative with --start-at).
    zero_loop_ns: i128,
    last_loop_ns: u64,
}

/// Follows wheel states and says when a new sample of script time has begun.
#[derive(Debug, Clone, PartialEq)]
pub struct Lockstep {
    ts_s: f64,
    start_at_s: f64,
    origin: Option<Origin>,
    last_sample: Option<i64>,
    skipped: u64,
    restarts: u64,
}

impl Lockstep {
    /// A clock of Ts = `ts_s` whose first sample is script time `start_at_s`; the first wheel
    /// state seen becomes its origin.
    pub fn new(ts_s: f64, start_at_s: f64) -> Self {
        Self {
            ts_s,
            start_at_s,
            origin: None,
            last_sample: None,
            skipped: 0,
            restarts: 0,
        }
    }

    /// Samples of script time passed over without a frame (the daemon outran us, or its
    /// wheel-state decimation is coarser than Ts).
    pub fn skipped(&self) -> u64 {
        self.skipped
    }

    /// Times the daemon's timeline restarted (new epoch or loop time going back).
    pub fn restarts(&self) -> u64 {
        self.restarts
    }

    /// Script time of a tick already seen by [`Self::on_tick`], s.
    pub fn script_time_s(&self, scheduled_ns: u64) -> Option<f64> {
        self.origin
            .map(|o| (i128::from(scheduled_ns) - o.zero_loop_ns) as f64 * 1e-9)
    }

    /// One wheel state: `utime` and `actual_ns`/`scheduled_ns` as published. Returns the
    /// frame to send if this tick entered a new sample.
    pub fn on_tick(&mut self, utime: i64, scheduled_ns: u64, actual_ns: u64) -> Option<Due> {
        let epoch_utime = utime - (actual_ns / 1000) as i64;
        let restarted = self.origin.is_some_and(|o| {
            scheduled_ns < o.last_loop_ns || (epoch_utime - o.epoch_utime).abs() > 1000
        });
        if restarted {
            self.restarts += 1;
            self.origin = None;
            self.last_sample = None;
        }
        let o = self.origin.get_or_insert_with(|| Origin {
            epoch_utime,
            zero_loop_ns: i128::from(scheduled_ns) - (self.start_at_s * 1e9).round() as i128,
            last_loop_ns: scheduled_ns,
        });
        o.last_loop_ns = scheduled_ns;
        let o = *o;
        let t_s = (i128::from(scheduled_ns) - o.zero_loop_ns) as f64 * 1e-9;
        let k = (t_s / self.ts_s + 1e-9).floor() as i64;
        if self.last_sample.is_some_and(|last| k <= last) {
            return None;
        }
        if let Some(last) = self.last_sample {
            self.skipped += u64::try_from(k - last - 1).unwrap_or(0);
        }
        self.last_sample = Some(k);
        let zero_us = (o.zero_loop_ns as f64 / 1000.0).round() as i64;
        Some(Due {
            t_s,
            origin_utime: o.epoch_utime + zero_us,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const EPOCH: i64 = 1_700_000_000_000_000;

    fn tick(l: &mut Lockstep, loop_ms: u64) -> Option<Due> {
        let ns = loop_ms * 1_000_000;
        l.on_tick(EPOCH + (ns / 1000) as i64, ns, ns)
    }

    #[test]
    fn one_frame_per_new_sample_on_the_daemon_timeline() {
        let mut l = Lockstep::new(0.1, 0.0);
        let first = tick(&mut l, 500).unwrap_or_else(|| panic!("first tick is due"));
        assert_eq!(first.t_s, 0.0);
        assert_eq!(first.origin_utime, EPOCH + 500_000);
        assert_eq!(tick(&mut l, 501), None);
        assert_eq!(tick(&mut l, 599), None);
        let d = tick(&mut l, 600).unwrap_or_else(|| panic!("sample 1"));
        assert!((d.t_s - 0.1).abs() < 1e-12);
        assert_eq!(d.origin_utime, EPOCH + 500_000);
        // Jumping three samples: one frame, two skipped.
        assert!(tick(&mut l, 900).is_some());
        assert_eq!(l.skipped(), 2);
        assert_eq!(l.script_time_s(1_000_000_000), Some(0.5));
    }

    #[test]
    fn start_at_shifts_script_time_and_restarts_are_followed() {
        let mut l = Lockstep::new(0.1, 2.0);
        let d = tick(&mut l, 0).unwrap_or_else(|| panic!("due"));
        assert_eq!(d.t_s, 2.0);
        assert_eq!(d.origin_utime, EPOCH - 2_000_000);
        assert!(tick(&mut l, 50).is_none());
        // The daemon restarted: loop time back at 0 with a new epoch.
        let ns = 0;
        let again = l.on_tick(EPOCH + 9_000_000, ns, ns);
        assert_eq!(
            again.map(|d| d.origin_utime),
            Some(EPOCH + 9_000_000 - 2_000_000)
        );
        assert_eq!(l.restarts(), 1);
    }
}
