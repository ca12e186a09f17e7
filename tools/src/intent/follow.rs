//! `--lockstep` as a whole (pure): which frame to send, given what the daemon publishes.
//!
//! Outside a trial, script time follows the daemon's loop time from HSC_WHEEL_STATE
//! ([`Lockstep`]). Inside a trial it follows the trial's controller samples: HSC_EVENT
//! `KIND_TRIAL_START` puts script time `--start-at` at the trial's sample 0 (the event's `utime`
//! is the daemon-timeline time of the tick that started the trial, which is sample 0), the
//! frame for sample 0 goes out at once, and the frame for sample k + 1 as soon as HSC_AUTHORITY
//! reports step k of that trial. That is exactly what `hscd --clock manual --lockstep` waits
//! for (intents *made for* sample k: preview sample 0 at trial sample k − 1), and it is early
//! enough for any other clock, since step k is published a whole Ts before sample k + 1 runs.
//! `KIND_TRIAL_END` of that trial goes back to following wheel states.
//!
//! With `wait_trial` the script does not advance before the first trial: each new sample of
//! daemon time re-sends the script's first frame, re-stamped at that sample (fresh intents, so
//! START_TRIAL is accepted and the wheel waits at the script's start), and the run ends with
//! the trial.

use super::lockstep::Lockstep;

/// A frame to build: `Plan::frame(t_s, origin_utime, ..)`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Send {
    /// Script time, s.
    pub t_s: f64,
    /// Daemon-timeline µs of script time 0.
    pub origin_utime: i64,
    /// The trial and its sample this frame is made for, when inside a trial.
    pub trial: Option<(i32, u64)>,
}

/// What the follower asks of the I/O loop after one input.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Action {
    /// Nothing to send.
    Wait,
    /// Build and publish this frame.
    Send(Send),
    /// The run is over.
    Finished(Finish),
}

/// Why a lockstep run ended.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Finish {
    /// The run length (`--duration` or the script's) was reached.
    RunLength,
    /// The trial ended (`wait_trial`).
    TrialEnded(i32),
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Trial {
    id: i32,
    /// Daemon-timeline µs of script time 0 for this trial.
    origin_utime: i64,
    /// The last sample a frame was sent for.
    last_k: u64,
}

/// The follower's settings (validated by the caller).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FollowConfig {
    /// Script sample spacing Ts, s (> 0).
    pub ts_s: f64,
    /// Script time at the start (trial sample 0 inside a trial); a multiple of `ts_s`.
    pub start_at_s: f64,
    /// Script seconds from `start_at_s`; None: until stopped (or the trial ends).
    pub run_s: Option<f64>,
    /// Hold the script's first frame until a trial starts; end when it ends.
    pub wait_trial: bool,
}

/// Follows the daemon's ticks, trial events and controller steps.
#[derive(Debug, Clone, PartialEq)]
pub struct Follow {
    cfg: FollowConfig,
    /// Script sample of `start_at_s` (it lies on the Ts grid).
    start_sample: i64,
    clock: Lockstep,
    trial: Option<Trial>,
    trials: u64,
    skipped_in_trials: u64,
}

impl Follow {
    /// Nothing seen yet: the first wheel state fixes the daemon-time origin.
    pub fn new(cfg: FollowConfig) -> Self {
        Self {
            cfg,
            start_sample: (cfg.start_at_s / cfg.ts_s).round() as i64,
            clock: Lockstep::new(cfg.ts_s, cfg.start_at_s),
            trial: None,
            trials: 0,
            skipped_in_trials: 0,
        }
    }

    /// Inside a trial: frames follow its controller steps, not the wheel states.
    pub fn in_trial(&self) -> bool {
        self.trial.is_some()
    }

    /// Trials followed so far.
    pub fn trials(&self) -> u64 {
        self.trials
    }

    /// Samples passed over without a frame: wheel-state samples (the daemon outran us) plus
    /// trial samples the daemon ran before we sent them (never with `hscd --lockstep`).
    pub fn skipped(&self) -> u64 {
        self.clock.skipped() + self.skipped_in_trials
    }

    /// Times the daemon's timeline restarted while following wheel states.
    pub fn restarts(&self) -> u64 {
        self.clock.restarts()
    }

    fn within(&self, elapsed_s: f64) -> bool {
        self.cfg.run_s.is_none_or(|d| elapsed_s < d - 1e-9)
    }

    /// One HSC_WHEEL_STATE (`utime`, `scheduled_ns`, `actual_ns` as published).
    pub fn on_tick(&mut self, utime: i64, scheduled_ns: u64, actual_ns: u64) -> Action {
        if self.trial.is_some() {
            return Action::Wait;
        }
        let Some(due) = self.clock.on_tick(utime, scheduled_ns, actual_ns) else {
            return Action::Wait;
        };
        if self.cfg.wait_trial {
            // The script's first frame, stamped so its sample lies at the daemon's current
            // sample of the followed timeline.
            let now_sample = (due.t_s / self.cfg.ts_s + 1e-9).floor();
            let shift_s = now_sample * self.cfg.ts_s - self.cfg.start_at_s;
            return Action::Send(Send {
                t_s: self.cfg.start_at_s,
                origin_utime: due.origin_utime + (shift_s * 1e6).round() as i64,
                trial: None,
            });
        }
        if !self.within(due.t_s - self.cfg.start_at_s) {
            return Action::Finished(Finish::RunLength);
        }
        Action::Send(Send {
            t_s: due.t_s,
            origin_utime: due.origin_utime,
            trial: None,
        })
    }

    fn trial_frame(&self, t: Trial, k: u64) -> Action {
        let elapsed_s = k as f64 * self.cfg.ts_s;
        if !self.within(elapsed_s) {
            return Action::Finished(Finish::RunLength);
        }
        Action::Send(Send {
            t_s: (self.start_sample + k as i64) as f64 * self.cfg.ts_s,
            origin_utime: t.origin_utime,
            trial: Some((t.id, k)),
        })
    }

    /// A trial started (HSC_EVENT `KIND_TRIAL_START`): `utime` is its sample 0 on the daemon's
    /// timeline. Sends sample 0's frame.
    pub fn on_trial_start(&mut self, trial_id: i32, utime: i64) -> Action {
        let start_us = (self.start_sample as f64 * self.cfg.ts_s * 1e6).round() as i64;
        let t = Trial {
            id: trial_id,
            origin_utime: utime.saturating_sub(start_us),
            last_k: 0,
        };
        self.trial = Some(t);
        self.trials += 1;
        self.trial_frame(t, 0)
    }

    /// A trial ended (HSC_EVENT `KIND_TRIAL_END`). Ends the run with `wait_trial`; otherwise
    /// script time follows wheel states again, from the next one.
    pub fn on_trial_end(&mut self, trial_id: i32) -> Action {
        if self.trial.is_none_or(|t| t.id != trial_id) {
            return Action::Wait;
        }
        self.trial = None;
        self.clock = Lockstep::new(self.cfg.ts_s, self.cfg.start_at_s);
        if self.cfg.wait_trial {
            Action::Finished(Finish::TrialEnded(trial_id))
        } else {
            Action::Wait
        }
    }

    /// The daemon's controller ran step `step` of trial `trial_id` (HSC_AUTHORITY): the frame
    /// for the next sample is wanted.
    pub fn on_step(&mut self, trial_id: i32, step: i64) -> Action {
        let Some(t) = self.trial.filter(|t| t.id == trial_id) else {
            return Action::Wait;
        };
        let Ok(step) = u64::try_from(step) else {
            return Action::Wait;
        };
        if step < t.last_k {
            // An older step arriving late: its successor was sent already.
            return Action::Wait;
        }
        let next = step + 1;
        self.skipped_in_trials += next - t.last_k - 1;
        let t = Trial { last_k: next, ..t };
        self.trial = Some(t);
        self.trial_frame(t, next)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const EPOCH: i64 = 1_700_000_000_000_000;

    fn cfg(start_at_s: f64, run_s: Option<f64>, wait_trial: bool) -> FollowConfig {
        FollowConfig {
            ts_s: 0.1,
            start_at_s,
            run_s,
            wait_trial,
        }
    }

    fn tick(f: &mut Follow, loop_ms: u64) -> Action {
        let ns = loop_ms * 1_000_000;
        f.on_tick(EPOCH + (ns / 1000) as i64, ns, ns)
    }

    fn sent(a: Action) -> Send {
        match a {
            Action::Send(s) => s,
            other => panic!("expected a frame, got {other:?}"),
        }
    }

    #[test]
    fn a_trial_puts_script_time_on_its_samples_driven_by_the_steps() {
        let mut f = Follow::new(cfg(1.0, Some(0.3), false));
        // Before the trial: wheel states, as plain lockstep.
        assert_eq!(sent(tick(&mut f, 200)).t_s, 1.0);
        let start = EPOCH + 5_000_000;
        let s0 = sent(f.on_trial_start(4, start));
        assert_eq!(s0.trial, Some((4, 0)));
        assert_eq!(s0.t_s, 1.0);
        // Script time 1 s (sample 10) at the trial's sample 0.
        assert_eq!(s0.origin_utime, start - 1_000_000);
        assert!(f.in_trial());
        // Wheel states no longer drive frames; steps of other trials are ignored.
        assert_eq!(tick(&mut f, 9000), Action::Wait);
        assert_eq!(f.on_step(3, 0), Action::Wait);
        let s1 = sent(f.on_step(4, 0));
        assert_eq!((s1.trial, s1.t_s), (Some((4, 1)), 1.1));
        assert_eq!(s1.origin_utime, s0.origin_utime);
        // A late duplicate of step 0 sends nothing.
        assert_eq!(f.on_step(4, 0), Action::Wait);
        assert_eq!(sent(f.on_step(4, 1)).trial, Some((4, 2)));
        // Sample 3 is 0.3 s into the run: the run length is reached.
        assert_eq!(f.on_step(4, 2), Action::Finished(Finish::RunLength));
        assert_eq!(f.skipped(), 0);
    }

    #[test]
    fn a_daemon_running_ahead_skips_samples_and_the_end_returns_to_wheel_states() {
        let mut f = Follow::new(cfg(0.0, None, false));
        sent(f.on_trial_start(1, EPOCH));
        let s = sent(f.on_step(1, 3));
        assert_eq!(s.trial, Some((1, 4)));
        assert_eq!(f.skipped(), 3);
        assert_eq!(f.on_trial_end(2), Action::Wait, "another trial's end");
        assert!(f.in_trial());
        assert_eq!(f.on_trial_end(1), Action::Wait);
        assert!(!f.in_trial());
        // Script time restarts at the first wheel state after the trial.
        let s = sent(tick(&mut f, 7000));
        assert_eq!((s.t_s, s.trial), (0.0, None));
        assert_eq!(s.origin_utime, EPOCH + 7_000_000);
        assert_eq!(f.trials(), 1);
    }

    #[test]
    fn wait_trial_holds_the_first_frame_until_the_trial_and_ends_with_it() {
        let mut f = Follow::new(cfg(0.5, Some(0.2), true));
        let a = sent(tick(&mut f, 1000));
        assert_eq!(a.t_s, 0.5);
        // Script sample 5 stamped at the followed timeline's current sample (the first tick).
        assert_eq!(a.origin_utime + 500_000, EPOCH + 1_000_000);
        assert_eq!(tick(&mut f, 1050), Action::Wait, "same sample");
        // Long past the run length of daemon time: still held, never finished before a trial.
        let b = sent(tick(&mut f, 4000));
        assert_eq!(b.t_s, 0.5);
        assert_eq!(b.origin_utime + 500_000, EPOCH + 4_000_000);
        sent(f.on_trial_start(9, EPOCH + 5_000_000));
        assert_eq!(f.on_trial_end(9), Action::Finished(Finish::TrialEnded(9)));
    }

    #[test]
    fn a_trial_longer_than_the_run_finishes_at_the_run_length() {
        let mut f = Follow::new(cfg(0.0, Some(0.15), true));
        assert_eq!(sent(f.on_trial_start(2, EPOCH)).trial, Some((2, 0)));
        assert_eq!(sent(f.on_step(2, 0)).trial, Some((2, 1)));
        assert_eq!(f.on_step(2, 1), Action::Finished(Finish::RunLength));
    }
}
