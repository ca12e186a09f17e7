//! Reading an intent preview as a function of loop time: where preview sample 0 sits on the
//! loop's timeline, and the linearly interpolated angle and rate at any time (held at the ends).
//! Pure.

use super::io::IntentSample;

/// The loop's timeline, as the intents need it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Timeline {
    /// Wall-clock µs (Unix epoch) at loop time 0 (when tick 0 was due).
    pub epoch_utime: i64,
    /// Loop time of the running trial's sample 0, s; None outside a trial.
    pub trial_start_s: Option<f64>,
    /// Controller period Ts, s.
    pub ts_s: f64,
}

impl Timeline {
    /// Loop time of a wall-clock instant, s. `utime` may come off the bus unchecked
    /// (preview_start_utime), so the difference is taken in i128: an i64 subtraction overflowed
    /// (a panic on the loop thread in debug builds) for times far from the epoch (fuzzing).
    pub fn loop_time_s(&self, utime: i64) -> f64 {
        (i128::from(utime) - i128::from(self.epoch_utime)) as f64 * 1e-6
    }

    /// Loop time of preview sample 0: by sample number inside a trial when the sender gave one,
    /// else by the sender's preview_start_utime.
    pub fn preview_origin_s(&self, msg: &IntentSample) -> f64 {
        match self.trial_start_s {
            Some(t0) if msg.preview_start_sample >= 0 => {
                t0 + msg.preview_start_sample as f64 * self.ts_s
            }
            _ => self.loop_time_s(msg.preview_start_utime),
        }
    }
}

/// Angle and rate of an intent at one time.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct IntentValue {
    /// Intent angle, rad.
    pub angle_rad: f64,
    /// Its rate, rad/s (the preview segment's slope).
    pub rate_rad_s: f64,
    /// `t` lies beyond the last preview sample: its value is held.
    pub held: bool,
}

/// The preview at loop time `t_s`, given its origin: linear between samples, the first sample
/// before the preview starts, the last one (held) after it ends; the rate is the segment slope
/// (0 outside).
pub fn value_at(msg: &IntentSample, origin_s: f64, t_s: f64) -> IntentValue {
    let a = msg.preview();
    let Some(&last) = a.last() else {
        return IntentValue {
            angle_rad: 0.0,
            rate_rad_s: 0.0,
            held: true,
        };
    };
    let x = (t_s - origin_s) / msg.ts_s;
    if x.is_nan() || x <= 0.0 {
        return IntentValue {
            angle_rad: a[0],
            rate_rad_s: 0.0,
            held: false,
        };
    }
    let n = a.len();
    let i = x.floor();
    // Within a rounding error of the last sample counts as on it, not beyond it.
    if i as usize >= n - 1 {
        return IntentValue {
            angle_rad: last,
            rate_rad_s: 0.0,
            held: x > (n - 1) as f64 + 1e-9,
        };
    }
    let i = i as usize;
    let frac = x - i as f64;
    let (a0, a1) = (a[i], a[i + 1]);
    IntentValue {
        angle_rad: a0 + frac * (a1 - a0),
        rate_rad_s: (a1 - a0) / msg.ts_s,
        held: false,
    }
}

/// The newest intent of each agent the loop took in, and the loop time it took each in (its
/// age on the manual clock). A part of `LoopCore`.
#[derive(Debug, Clone, Copy, Default)]
pub(super) struct Intents {
    human: Option<IntentSample>,
    automation: Option<IntentSample>,
    human_taken_s: f64,
    automation_taken_s: f64,
    /// A human intent was taken in during this run (lockstep then waits for one at every
    /// sample, also after a reset cleared the last one).
    human_seen: bool,
}

impl Intents {
    /// The human intent in use.
    pub(super) fn human(&self) -> &Option<IntentSample> {
        &self.human
    }

    /// The automation intent in use.
    pub(super) fn automation(&self) -> &Option<IntentSample> {
        &self.automation
    }

    /// A human intent was ever taken in.
    pub(super) fn human_seen(&self) -> bool {
        self.human_seen
    }

    /// Z_H the human intent carries (the simulated human's), if any.
    pub(super) fn z_h(&self) -> Option<hsc_control::Impedance> {
        self.human.and_then(|m| m.z_h)
    }

    /// `m` is the human intent from loop time `now_s` on.
    pub(super) fn take_human(&mut self, m: IntentSample, now_s: f64) {
        self.human = Some(m);
        self.human_taken_s = now_s;
        self.human_seen = true;
    }

    /// `m` is the automation intent from loop time `now_s` on.
    pub(super) fn take_automation(&mut self, m: IntentSample, now_s: f64) {
        self.automation = Some(m);
        self.automation_taken_s = now_s;
    }

    /// Forgets both intents (a lockstep world reset); `human_seen` stays.
    pub(super) fn forget(&mut self) {
        self.human = None;
        self.automation = None;
    }

    /// Age at loop time `now_s` of the oldest intent the torque depends on: theta_A always,
    /// and the human intent too when `with_human` (Z_A is computed from it). Never negative (a
    /// message can arrive after the tick it is stamped against was due); +inf when never
    /// received. On the manual clock (`manual`) loop time is not wall time, so the age is the
    /// loop time since the intent was taken in (daemon time), not since the bus received it.
    pub(super) fn age_s(
        &self,
        now_s: f64,
        manual: bool,
        timeline: &Timeline,
        with_human: bool,
    ) -> f64 {
        let age = |m: &Option<IntentSample>, taken_s: f64| match m {
            Some(_) if manual => (now_s - taken_s).max(0.0),
            Some(m) => (now_s - timeline.loop_time_s(m.recv_utime)).max(0.0),
            None => f64::INFINITY,
        };
        let a = age(&self.automation, self.automation_taken_s);
        if with_human {
            a.max(age(&self.human, self.human_taken_s))
        } else {
            a
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runtime::io::MAX_PREVIEW;

    fn msg(angles: &[f64], ts_s: f64, start_sample: i64, start_utime: i64) -> IntentSample {
        let mut a = [0.0; MAX_PREVIEW];
        a[..angles.len()].copy_from_slice(angles);
        IntentSample {
            seq: 1,
            utime: 0,
            recv_utime: 0,
            preview_start_utime: start_utime,
            preview_start_sample: start_sample,
            ts_s,
            n: angles.len(),
            angles_rad: a,
            z_h: None,
        }
    }

    #[test]
    fn interpolates_between_samples_and_holds_the_ends() {
        let m = msg(&[0.0, 1.0, 3.0], 0.1, -1, 0);
        let v = value_at(&m, 0.0, 0.05);
        assert!((v.angle_rad - 0.5).abs() < 1e-12 && (v.rate_rad_s - 10.0).abs() < 1e-9);
        let v = value_at(&m, 0.0, 0.15);
        assert!((v.angle_rad - 2.0).abs() < 1e-12 && (v.rate_rad_s - 20.0).abs() < 1e-9);
        assert_eq!(value_at(&m, 0.0, -1.0).angle_rad, 0.0);
        let end = value_at(&m, 0.0, 0.2);
        assert_eq!((end.angle_rad, end.held), (3.0, false));
        let past = value_at(&m, 0.0, 0.5);
        assert_eq!(
            (past.angle_rad, past.rate_rad_s, past.held),
            (3.0, 0.0, true)
        );
    }

    #[test]
    fn origin_by_sample_inside_a_trial_else_by_time() {
        let tl = Timeline {
            epoch_utime: 1_000_000,
            trial_start_s: Some(2.0),
            ts_s: 0.1,
        };
        let by_sample = msg(&[0.0], 0.1, 5, 9_000_000);
        assert!((tl.preview_origin_s(&by_sample) - 2.5).abs() < 1e-12);
        let by_time = msg(&[0.0], 0.1, -1, 4_000_000);
        assert!((tl.preview_origin_s(&by_time) - 3.0).abs() < 1e-12);
        let outside = Timeline {
            trial_start_s: None,
            ..tl
        };
        assert!((outside.preview_origin_s(&by_sample) - 8.0).abs() < 1e-12);
    }
}
