//! The driving world's inputs (HSC_ROAD_TORQUE, HSC_SIM_HUMAN) as the loop holds them. Pure:
//! time and ticks come in as arguments, the queue as a `pop` closure; nothing allocates.
//!
//! Two ways a message becomes the value in use ([`Track`]):
//! - **On arrival** (real-time clock, the manual clock outside a lockstep trial): each tick the
//!   loop drains its queue and keeps the newest message ([`Track::take_newest`]). Its value
//!   holds until a newer one arrives; once it is older than the input's stale timeout it is
//!   *stale*: the road torque fades linearly to 0 ([`fade`]), the simulated human falls back to
//!   the intent-driven one. The message's `tick` is not waited for (diagnostics only).
//! - **By coverage** (inside a lockstep trial): the value at tick t is exactly that of a
//!   message of the running trial whose range covers t, `tick <= t < tick + valid_ticks`
//!   ([`fit`], [`Track::cover`]). Messages are taken in arrival order: ones whose range ended
//!   before t, made for another trial, or sent "apply on arrival" (tick −1) are skipped (and
//!   counted); one that starts after t is set aside until its first tick comes. While the held
//!   message still covers t it stays in use (so where ranges overlap the earlier message wins,
//!   whatever the arrival timing of the later one).

/// Where a message applies.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Range {
    /// First tick, −1 = on arrival.
    pub tick: i64,
    /// Ticks covered from `tick`, ≥ 1.
    pub valid_ticks: u32,
    /// Trial it belongs to, −1 = none.
    pub trial_id: i32,
}

/// A message with a [`Range`].
pub trait Ranged {
    /// The ticks and trial the message's fields hold.
    fn range(&self) -> Range;
}

impl Ranged for super::io::RoadSample {
    fn range(&self) -> Range {
        Range {
            tick: self.tick,
            valid_ticks: self.valid_ticks,
            trial_id: self.trial_id,
        }
    }
}

impl Ranged for super::io::SimHumanSample {
    fn range(&self) -> Range {
        Range {
            tick: self.tick,
            valid_ticks: self.valid_ticks,
            trial_id: self.trial_id,
        }
    }
}

/// How a message relates to tick `t` of trial `trial_id`.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Fit {
    /// `tick <= t < tick + valid_ticks`, same trial.
    Covers,
    /// Its range ended before t.
    Past,
    /// Its range starts after t.
    Future,
    /// Made for another trial (or for none).
    OtherTrial,
    /// tick −1: meant to apply on arrival, never covers a lockstep tick.
    OnArrival,
}

/// Where a message sits relative to tick `t` of trial `trial_id`.
pub fn fit(r: Range, t: u64, trial_id: i32) -> Fit {
    if r.trial_id != trial_id {
        return Fit::OtherTrial;
    }
    let Ok(start) = u64::try_from(r.tick) else {
        return Fit::OnArrival;
    };
    if t < start {
        Fit::Future
    } else if t - start < u64::from(r.valid_ticks) {
        Fit::Covers
    } else {
        Fit::Past
    }
}

/// The factor on a value `age_s` old and whether it is stale: 1 up to `stale_timeout_s`, then
/// linearly down to 0 over `fade_s` (0 at once when `fade_s` is 0). A NaN age counts as stale
/// and faded out.
pub fn fade(age_s: f64, stale_timeout_s: f64, fade_s: f64) -> (f64, bool) {
    if age_s <= stale_timeout_s {
        return (1.0, false);
    }
    if !(age_s.is_finite() && fade_s > 0.0) {
        return (0.0, true);
    }
    let factor = 1.0 - (age_s - stale_timeout_s) / fade_s;
    (factor.clamp(0.0, 1.0), true)
}

/// The message in use.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Held<T> {
    /// The message as received.
    pub value: T,
    /// Loop time the value became valid, s (its age is measured from here).
    pub valid_from_s: f64,
    /// The tick its value is for (a sim-human target is extrapolated from here).
    pub start_tick: u64,
}

/// One world input: the message in use and, in lockstep, one set aside for a later tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Track<T> {
    held: Option<Held<T>>,
    next: Option<T>,
    /// Messages skipped by [`Track::cover`] (past, other trial, on arrival).
    pub skipped: u64,
}

impl<T> Default for Track<T> {
    fn default() -> Self {
        Self {
            held: None,
            next: None,
            skipped: 0,
        }
    }
}

impl<T: Copy + Ranged> Track<T> {
    /// The message in use, if any.
    pub fn held(&self) -> Option<&Held<T>> {
        self.held.as_ref()
    }

    /// On arrival: the newest of the set-aside message and up to `max` messages from `pop`
    /// becomes the value in use, valid from `valid_from_s(&msg)`, for tick `tick`. Returns the
    /// messages taken (oldest first is not kept: only the count and the newest matter).
    pub fn take_newest(
        &mut self,
        mut pop: impl FnMut() -> Option<T>,
        max: usize,
        tick: u64,
        valid_from_s: impl Fn(&T) -> f64,
    ) -> usize {
        let mut newest = self.next.take();
        let mut n = usize::from(newest.is_some());
        for _ in 0..max {
            let Some(m) = pop() else { break };
            newest = Some(m);
            n += 1;
        }
        if let Some(m) = newest {
            self.held = Some(Held {
                value: m,
                valid_from_s: valid_from_s(&m),
                start_tick: tick,
            });
        }
        n
    }

    /// By coverage: makes the value in use a message covering tick `t` of trial `trial_id`,
    /// taking messages from `pop` in order (see the module docs); `period_s` places a
    /// message's first tick on the loop's timeline. Returns whether one covers `t`.
    pub fn cover(
        &mut self,
        mut pop: impl FnMut() -> Option<T>,
        t: u64,
        trial_id: i32,
        period_s: f64,
    ) -> bool {
        if let Some(h) = &self.held
            && fit(h.value.range(), t, trial_id) == Fit::Covers
        {
            return true;
        }
        loop {
            let Some(m) = self.next.take().or_else(&mut pop) else {
                return false;
            };
            match fit(m.range(), t, trial_id) {
                Fit::Covers => {
                    // Covers, so tick >= 0.
                    let start = u64::try_from(m.range().tick).unwrap_or(t);
                    self.held = Some(Held {
                        value: m,
                        valid_from_s: start as f64 * period_s,
                        start_tick: start,
                    });
                    return true;
                }
                Fit::Future => {
                    self.next = Some(m);
                    return false;
                }
                Fit::Past | Fit::OtherTrial | Fit::OnArrival => self.skipped += 1,
            }
        }
    }

    /// Whether the value in use covers tick `t` of trial `trial_id`.
    pub fn covers(&self, t: u64, trial_id: i32) -> bool {
        self.held
            .as_ref()
            .is_some_and(|h| fit(h.value.range(), t, trial_id) == Fit::Covers)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::runtime::io::RoadSample;

    fn road(seq: i64, tick: i64, valid_ticks: u32, trial_id: i32, torque_nm: f64) -> RoadSample {
        RoadSample {
            seq,
            recv_utime: 0,
            tick,
            valid_ticks,
            trial_id,
            torque_nm,
        }
    }

    #[test]
    fn fit_is_the_half_open_range_of_the_same_trial() {
        let r = |tick, valid_ticks, trial_id| Range {
            tick,
            valid_ticks,
            trial_id,
        };
        assert_eq!(fit(r(100, 10, 3), 100, 3), Fit::Covers);
        assert_eq!(fit(r(100, 10, 3), 109, 3), Fit::Covers);
        assert_eq!(fit(r(100, 10, 3), 110, 3), Fit::Past);
        assert_eq!(fit(r(100, 10, 3), 99, 3), Fit::Future);
        assert_eq!(fit(r(100, 10, 2), 105, 3), Fit::OtherTrial);
        assert_eq!(fit(r(100, 10, -1), 105, 3), Fit::OtherTrial);
        assert_eq!(fit(r(-1, 10, 3), 105, 3), Fit::OnArrival);
        // No overflow at the ends.
        assert_eq!(
            fit(r(i64::MAX, u32::MAX, 0), i64::MAX as u64 + 5, 0),
            Fit::Covers
        );
        assert_eq!(fit(r(0, u32::MAX, 0), u64::MAX, 0), Fit::Past);
    }

    #[test]
    fn a_stale_value_fades_linearly_to_zero() {
        assert_eq!(fade(0.0, 0.05, 0.2), (1.0, false));
        assert_eq!(fade(0.05, 0.05, 0.2), (1.0, false));
        let (f, stale) = fade(0.15, 0.05, 0.2);
        assert!(stale && (f - 0.5).abs() < 1e-12, "{f}");
        assert_eq!(fade(0.25, 0.05, 0.2), (0.0, true));
        assert_eq!(fade(10.0, 0.05, 0.2), (0.0, true));
        assert_eq!(fade(0.051, 0.05, 0.0), (0.0, true), "no fade: 0 at once");
        assert_eq!(fade(f64::INFINITY, 0.05, 0.2), (0.0, true));
        assert_eq!(fade(f64::NAN, 0.05, 0.2), (0.0, true));
        // Monotonic.
        let mut last = 1.0;
        for i in 0..400 {
            let (f, _) = fade(f64::from(i) * 1e-3, 0.05, 0.2);
            assert!(f <= last && (0.0..=1.0).contains(&f));
            last = f;
        }
    }

    #[test]
    fn on_arrival_the_newest_wins() {
        let mut q = vec![road(1, -1, 1, -1, 0.1), road(2, -1, 1, -1, 0.2)].into_iter();
        let mut t: Track<RoadSample> = Track::default();
        assert_eq!(t.take_newest(|| q.next(), 64, 7, |_| 0.5), 2);
        let h = t.held().copied().unwrap_or_else(|| panic!("held"));
        assert_eq!((h.value.seq, h.start_tick, h.valid_from_s), (2, 7, 0.5));
        // Nothing new: the value holds.
        assert_eq!(t.take_newest(|| None, 64, 8, |_| 9.0), 0);
        assert_eq!(t.held().map(|h| (h.value.seq, h.start_tick)), Some((2, 7)));
    }

    #[test]
    fn coverage_takes_blocks_in_order_and_skips_what_does_not_apply() {
        let msgs = [
            road(1, -1, 1, -1, 9.0),  // on arrival: skipped in lockstep
            road(2, 90, 10, 4, 9.0),  // past
            road(3, 100, 10, 3, 9.0), // another trial
            road(4, 100, 10, 4, 1.0), // covers 100..110
            road(5, 105, 10, 4, 9.0), // overlaps: the earlier one wins while it covers
            road(6, 110, 10, 4, 2.0), // covers 110..120
            road(7, 130, 10, 4, 3.0), // a gap before it
        ];
        let mut q = msgs.into_iter();
        let mut t: Track<RoadSample> = Track::default();
        let p = 1e-3;
        assert!(t.cover(|| q.next(), 100, 4, p));
        assert_eq!(t.skipped, 3);
        for tick in 100..110 {
            assert!(t.cover(|| q.next(), tick, 4, p));
            assert_eq!(t.held().map(|h| h.value.seq), Some(4));
        }
        assert!((t.held().map_or(0.0, |h| h.valid_from_s) - 0.1).abs() < 1e-12);
        // 105..115 was taken next (it covers 110) — it starts before 110 and overlaps.
        assert!(t.cover(|| q.next(), 110, 4, p));
        assert_eq!(t.held().map(|h| h.value.seq), Some(5));
        assert!(t.cover(|| q.next(), 114, 4, p));
        // 115: message 6 (110..120) covers it.
        assert!(t.cover(|| q.next(), 115, 4, p));
        assert_eq!(t.held().map(|h| h.value.seq), Some(6));
        // 120..130 is a gap: message 7 is set aside, nothing covers.
        assert!(!t.cover(|| q.next(), 120, 4, p));
        assert!(!t.covers(120, 4));
        assert!(!t.cover(|| None, 129, 4, p));
        assert!(t.cover(|| None, 130, 4, p));
        assert_eq!(
            t.held().map(|h| (h.value.seq, h.start_tick)),
            Some((7, 130))
        );
        assert_eq!(t.skipped, 3);
    }

    #[test]
    fn a_message_set_aside_is_still_taken_on_arrival_after_the_trial() {
        let mut q = vec![road(1, 500, 10, 4, 1.0)].into_iter();
        let mut t: Track<RoadSample> = Track::default();
        assert!(!t.cover(|| q.next(), 100, 4, 1e-3));
        assert_eq!(t.take_newest(|| None, 64, 200, |_| 0.2), 1);
        assert_eq!(t.held().map(|h| h.value.seq), Some(1));
    }
}
