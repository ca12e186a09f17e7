//! The safety stage's hard-clip counters (status_t.clip_count, clip_peak_nm: cumulative over
//! the daemon's run) carried into a replay that starts mid-session, without the daemon's
//! history ([`resumes`]).
//!
//! Before the first replayed tick `first` the daemon had counted `C0` clips and seen a peak
//! `P0`; the recording does not say so directly: its first status from `first` on (tick `S`)
//! is, on the real-time clock, a decimated one (one status every 100 ticks at 1 kHz), and its
//! counters already hold the clips of ticks `first..=S`. Restoring them before `first` counted
//! those twice. So they are *calibrated*: the recorded session is replayed from `first` with
//! zero counters up to `S`, and
//!
//! - `C0 = recorded clip_count(S) − replayed clip_count(S)`;
//! - `P0 = recorded clip_peak_nm(S)` when it exceeds the replayed peak at `S` (the peak before
//!   `first` is then the only place it can come from), else 0: the peak is a max, so any `P0`
//!   up to the replayed one gives the same messages from `S` on, and 0 is the value of a run
//!   with nothing before.
//!
//! Exact whenever the replay of `first..=S` is (what verify checks on every other field of those
//! ticks); and on the count at `S`, by construction. Why not the last status *before* `first`:
//! a trial's log seldom holds one (hsc-trial's recorder starts a few ticks before the ARM), and
//! clips between it and `first` were made without being replayed. A replay that clips more
//! often than the recording on `first..=S` gets `C0 = 0` and shows the difference at `S`; one
//! that clips less is seen on those ticks' wheel states (`limiter_flags` CLIP,
//! `torque_applied_nm`), not on the count.
//!
//! The counters are write-only in the loop (read only for HSC_STATUS and the shutdown summary),
//! so a replay restores zero and adds `C0` to every replayed status's count and maxes `P0` into
//! its peak afterwards, which is what restoring them before `first` would have published. A
//! replay that was the recording's up to `S` (verify; a counterfactual whose first changed
//! command comes after `S`, as in a lockstep rehearsal, where `S` is the ARM's tick) is
//! calibrated on itself, in one pass; one that was not (a command changed on `first..=S`, the
//! world re-run, another config or seed: `C0` is the recorded daemon's, whatever is replayed)
//! on a pre-run of the recorded inputs on the recorded config up to `S` (skipped when the
//! recorded counters at `S` are zero: nothing before `first` then).
//!
//! A re-planned trial ([`crate::rehearsal`]) carries the counters its recorded daemon had just
//! before its ARM ([`before`]), known exactly from a replay of the recording.

use hsc_daemon::config::Config;
use hsc_daemon::replay::Output;
use hsc_lcmtypes::channels::names;
use hsc_lcmtypes::hsc::status_t;
use lcm::Message;

use crate::exec::{CommandChanges, ExecError, Span, execute_span};
use crate::session::Session;

/// The hard clip's cumulative counters at some tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct ClipCounters {
    /// Ticks the hard clip has acted on (status_t.clip_count).
    pub count: u64,
    /// Largest |torque| that has reached the hard clip, N·m (status_t.clip_peak_nm).
    pub peak_nm: f64,
}

impl ClipCounters {
    /// A status's counters.
    pub fn of(st: &status_t) -> Self {
        Self {
            count: u64::try_from(st.clip_count).unwrap_or(0),
            peak_nm: st.clip_peak_nm,
        }
    }

    /// What a recorded status at `S` says the counters were before the first replayed tick,
    /// given the replayed status at `S` of a run from zero counters (see the module docs).
    pub fn before_from(recorded: &status_t, replayed: Option<&status_t>) -> Self {
        let rec = Self::of(recorded);
        let rep = replayed.map(Self::of).unwrap_or_default();
        Self {
            count: rec.count.saturating_sub(rep.count),
            peak_nm: if rec.peak_nm > rep.peak_nm {
                rec.peak_nm
            } else {
                0.0
            },
        }
    }
}

/// Whether `s` is replayed from its first tick with restored bookkeeping (neither from the
/// daemon's start nor with its history).
pub fn resumes(s: &Session) -> bool {
    !s.from_daemon_start && !s.history
}

/// The recorded session's first status from tick `first` on.
pub fn first_status(s: &Session, first: u64) -> Option<status_t> {
    let first = i64::try_from(first).unwrap_or(i64::MAX);
    s.outputs
        .get(names::STATUS)
        .and_then(|v| v.iter().find(|o| o.tick >= first))
        .and_then(|o| status_t::decode(&o.data).ok())
}

/// The counters before `s`'s first tick, calibrated on a replay of its recorded inputs (on its
/// own config and seed) up to its first status (see the module docs); zero when the recorded
/// counters there are zero.
pub fn calibrated(s: &Session) -> Result<ClipCounters, ExecError> {
    let Some(rec) = counting_first_status(s) else {
        return Ok(ClipCounters::default());
    };
    let last = u64::try_from(rec.tick).unwrap_or(s.first_tick());
    let outputs = replay_recording(s, last, false, ClipCounters::default())?;
    Ok(ClipCounters::before_from(
        &rec,
        replayed_status(&outputs, rec.tick),
    ))
}

/// The recorded first status ([`first_status`] of the first tick) when it has counted
/// anything: with both counters zero there, there was nothing before the first tick either
/// (both only grow).
fn counting_first_status(s: &Session) -> Option<status_t> {
    first_status(s, s.first_tick()).filter(|r| r.clip_count != 0 || r.clip_peak_nm != 0.0)
}

/// The outputs of a replay of the recording of `s` (its inputs, config and seed) up to tick
/// `last`, with `clips` restored (`finish`: ended with the loop's shutdown).
fn replay_recording(
    s: &Session,
    last: u64,
    finish: bool,
    clips: ClipCounters,
) -> Result<Vec<Output>, ExecError> {
    let ex = execute_span(
        s,
        &s.config(s.bundle.seed)?,
        &CommandChanges::default(),
        None,
        Span {
            last,
            finish,
            clips: Some(clips),
        },
    )?;
    Ok(ex.outputs)
}

/// A run of `s` on `cfg` that restored zero counters: the calibrated ones added to its statuses
/// (see the module docs), calibrated on the run itself when it was the recording's up to the
/// first status (its inputs the recording's before tick `departed`, `cfg` the recording's),
/// else on a pre-run of the recording ([`calibrated`]).
pub(crate) fn calibrate(
    s: &Session,
    cfg: &Config,
    departed: Option<u64>,
    outputs: &mut [Output],
) -> Result<(), ExecError> {
    let Some(rec) = counting_first_status(s) else {
        return Ok(());
    };
    let own = departed.is_none_or(|d| i64::try_from(d).is_ok_and(|d| d > rec.tick))
        && s.config(s.bundle.seed)?.hash() == cfg.hash();
    let c = if own {
        ClipCounters::before_from(&rec, replayed_status(outputs, rec.tick))
    } else {
        calibrated(s)?
    };
    if c == ClipCounters::default() {
        return Ok(());
    }
    let count = i64::try_from(c.count).unwrap_or(i64::MAX);
    for o in outputs {
        if let Output::Status(st) = o {
            st.clip_count = st.clip_count.saturating_add(count);
            st.clip_peak_nm = st.clip_peak_nm.max(c.peak_nm);
        }
    }
    Ok(())
}

/// The counters the recorded daemon of `s` had at the end of tick `tick − 1` (just before
/// `tick`; `tick` at or after the first): from a replay of the recording up to there, ended
/// with the loop's shutdown, whose last status holds them — exact from the daemon's start or
/// with its history (the whole run before is replayed: its length is the cost), and from the
/// calibrated counters before the first tick otherwise.
pub fn before(s: &Session, tick: u64) -> Result<ClipCounters, ExecError> {
    let clips = if resumes(s) {
        let c = calibrated(s)?;
        if tick <= s.first_tick() {
            return Ok(c);
        }
        c
    } else {
        ClipCounters::default()
    };
    let Some(last) = tick.checked_sub(1) else {
        return Ok(ClipCounters::default()); // nothing ran before tick 0
    };
    Ok(replay_recording(s, last, true, clips)?
        .iter()
        .rev()
        .find_map(|o| match o {
            Output::Status(st) => Some(ClipCounters::of(st)),
            _ => None,
        })
        .unwrap_or(clips))
}

/// The replayed status of tick `tick`.
fn replayed_status(outputs: &[Output], tick: i64) -> Option<&status_t> {
    outputs.iter().find_map(|o| match o {
        Output::Status(st) if st.tick == tick => Some(&**st),
        _ => None,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn status(count: i64, peak: f64) -> status_t {
        status_t {
            clip_count: count,
            clip_peak_nm: peak,
            ..Default::default()
        }
    }

    #[test]
    fn the_counters_before_are_the_recorded_minus_the_replayed_window() {
        // 5 clips recorded at S, 3 of them replayed in first..=S: 2 before; the peak was
        // reached in the window (replayed as recorded): nothing to carry.
        let c = ClipCounters::before_from(&status(5, 0.4), Some(&status(3, 0.4)));
        assert_eq!(
            c,
            ClipCounters {
                count: 2,
                peak_nm: 0.0
            }
        );
        // A recorded peak beyond the window's: it was reached before.
        let c = ClipCounters::before_from(&status(0, 0.4), Some(&status(0, 0.1)));
        assert_eq!(c.peak_nm, 0.4);
        // A replay that clips more than the recording: nothing carried (verify shows it at S).
        let c = ClipCounters::before_from(&status(1, 0.1), Some(&status(4, 0.3)));
        assert_eq!(c, ClipCounters::default());
        // No replayed status at S: the recorded counters (all of them from before).
        let c = ClipCounters::before_from(&status(2, 0.3), None);
        assert_eq!(
            c,
            ClipCounters {
                count: 2,
                peak_nm: 0.3
            }
        );
    }
}
