//! `hsc-trial run`'s progress on the terminal: a bar over the protocol (trials done of all, the
//! time since the start, an ETA) and one over the running trial (seconds of its planned length,
//! what is left), drawn with indicatif as hsc-sim's is. Hidden under `-q` and when stderr is not
//! a terminal; then nothing is drawn, no thread runs, and [`TrialBars::say`] is a plain
//! `eprintln!`.
//!
//! The ETA is [`EtaModel`] (pure): the trials finished in this run give the ratio of wall time
//! to planned trial length (ARM, fade-in, recording tail, metrics; under `--rehearse` the
//! lockstep's speed-up), the trials still to come are taken at the mean planned length seen so
//! far, plus the protocol's rest between trials. Before a trial has finished: its planned
//! length plus [`DEFAULT_OVERHEAD_S`] (real time), or no estimate (lockstep).

use std::io::IsTerminal;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex, MutexGuard};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

use indicatif::{MultiProgress, ProgressBar, ProgressDrawTarget, ProgressStyle};

/// Before any trial has finished: what a trial takes beyond its planned length (ARM, the
/// intents' lead, STOP/DISARM, the recording's tail, the metrics), a guess the first finished
/// trial replaces.
pub const DEFAULT_OVERHEAD_S: f64 = 2.0;

/// How often the bars are recomputed and redrawn.
const TICK: Duration = Duration::from_millis(200);

/// The running trial, for the ETA.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Current {
    /// Its planned length (`None`: not known yet, the trial is still starting).
    pub planned_s: Option<f64>,
    /// Wall time since it began.
    pub elapsed_s: f64,
}

/// The protocol's remaining time from what this run has seen (pure: times are passed in).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct EtaModel {
    /// Per trial finished in this run: (wall seconds it took, its planned length).
    done: Vec<(f64, f64)>,
    /// Planned lengths of the trials begun in this run (finished or running).
    planned: Vec<f64>,
    /// The rest before each further trial.
    rest_s: f64,
    /// The trials run on the daemon's clock (lockstep), faster than real time by a factor only
    /// a finished trial tells: no estimate before one.
    lockstep: bool,
}

impl EtaModel {
    /// No trial timed yet; `rest_s` is the protocol's rest between trials (negative: 0).
    pub fn new(rest_s: f64) -> Self {
        EtaModel {
            rest_s: rest_s.max(0.0),
            ..Self::default()
        }
    }

    /// A trial's planned length became known; `lockstep`: it runs on the daemon's clock.
    pub fn planned(&mut self, planned_s: f64, lockstep: bool) {
        self.planned.push(planned_s);
        self.lockstep |= lockstep;
    }

    /// A trial finished after `wall_s` with `planned_s` planned.
    pub fn finished(&mut self, wall_s: f64, planned_s: f64) {
        self.done.push((wall_s, planned_s));
    }

    /// Expected wall time of a trial of `planned_s`.
    fn expect_s(&self, planned_s: f64) -> f64 {
        let (wall, planned) = self
            .done
            .iter()
            .fold((0.0, 0.0), |(w, p), (dw, dp)| (w + dw, p + dp));
        if self.done.is_empty() || planned <= 0.0 {
            planned_s + DEFAULT_OVERHEAD_S
        } else {
            planned_s * wall / planned
        }
    }

    /// Seconds left: the running trial's rest of its expected time (or the rest period left,
    /// `rest_left_s`), then `after` more trials, each after a rest. `None` while no trial's
    /// length is known yet, and under lockstep until a trial has finished.
    pub fn eta_s(&self, current: Option<Current>, rest_left_s: f64, after: usize) -> Option<f64> {
        if self.planned.is_empty() || (self.lockstep && self.done.is_empty()) {
            return None;
        }
        let mean_planned = self.planned.iter().sum::<f64>() / self.planned.len() as f64;
        let now = match current {
            Some(Current {
                planned_s: Some(p),
                elapsed_s,
            }) => (self.expect_s(p) - elapsed_s).max(0.0),
            // Starting (length not known yet): a trial of the mean length.
            Some(Current {
                planned_s: None,
                elapsed_s,
            }) => (self.expect_s(mean_planned) - elapsed_s).max(0.0),
            None => 0.0,
        };
        Some(
            rest_left_s.max(0.0) + now + after as f64 * (self.rest_s + self.expect_s(mean_planned)),
        )
    }
}

/// `1 h 02 min`, `4 min 05 s`, `12 s`.
pub fn fmt_duration(s: f64) -> String {
    let s = s.max(0.0).round() as u64;
    match (s / 3600, (s % 3600) / 60, s % 60) {
        (0, 0, sec) => format!("{sec} s"),
        (0, min, sec) => format!("{min} min {sec:02} s"),
        (h, min, _) => format!("{h} h {min:02} min"),
    }
}

/// What the ticker and the runner share.
#[derive(Debug)]
struct State {
    eta: EtaModel,
    /// Trials not finished (before this run, or in it) that are still to run, the current one
    /// included.
    left: usize,
    trial: Option<(Instant, Option<f64>, bool)>,
    resting_until: Option<Instant>,
}

#[derive(Debug)]
struct Live {
    multi: MultiProgress,
    protocol: ProgressBar,
    trial: ProgressBar,
    state: Arc<Mutex<State>>,
    stop: Arc<AtomicBool>,
    ticker: Option<JoinHandle<()>>,
}

/// The two bars (or nothing, when hidden).
#[derive(Debug)]
pub struct TrialBars {
    live: Option<Live>,
}

impl TrialBars {
    /// Bars for a protocol of `total` trials of which `finished` are done; `rest_s` before each
    /// further trial. Drawn only when not `quiet` and stderr is a terminal.
    pub fn new(total: usize, finished: usize, rest_s: f64, quiet: bool) -> Self {
        Self::with_visibility(
            total,
            finished,
            rest_s,
            !quiet && std::io::stderr().is_terminal(),
        )
    }

    /// [`TrialBars::new`] with the decision made by the caller.
    pub fn with_visibility(total: usize, finished: usize, rest_s: f64, visible: bool) -> Self {
        if !visible {
            return TrialBars { live: None };
        }
        let multi = MultiProgress::with_draw_target(ProgressDrawTarget::stderr());
        let protocol = multi.add(ProgressBar::new(total as u64));
        protocol.set_position(finished as u64);
        if let Ok(style) = ProgressStyle::with_template(
            "{bar:30.cyan/blue} {pos}/{len} trials, {elapsed} so far, {msg}",
        ) {
            protocol.set_style(style.progress_chars("=> "));
        }
        let trial = multi.add(ProgressBar::new(1000));
        if let Ok(style) = ProgressStyle::with_template("{bar:30} {msg}") {
            trial.set_style(style.progress_chars("=> "));
        }
        let state = Arc::new(Mutex::new(State {
            eta: EtaModel::new(rest_s),
            left: total.saturating_sub(finished),
            trial: None,
            resting_until: None,
        }));
        let stop = Arc::new(AtomicBool::new(false));
        let ticker = {
            let (state, stop) = (Arc::clone(&state), Arc::clone(&stop));
            let (protocol, trial) = (protocol.clone(), trial.clone());
            std::thread::Builder::new()
                .name("hsc-trial-bar".into())
                .spawn(move || {
                    while !stop.load(Ordering::Acquire) {
                        redraw(&lock(&state), &protocol, &trial);
                        std::thread::sleep(TICK);
                    }
                })
                .ok()
        };
        TrialBars {
            live: Some(Live {
                multi,
                protocol,
                trial,
                state,
                stop,
                ticker,
            }),
        }
    }

    /// Whether anything is drawn.
    pub fn is_visible(&self) -> bool {
        self.live.is_some()
    }

    /// A line for the experimenter: above the bars, or on stderr when they are hidden.
    pub fn say(&self, line: &str) {
        match &self.live {
            Some(l) => {
                if l.multi.println(line).is_err() {
                    eprintln!("{line}");
                }
            }
            None => eprintln!("{line}"),
        }
    }

    /// The rest before the next trial begins (`rest_s` long).
    pub fn resting(&self, rest_s: f64) {
        if let Some(l) = &self.live {
            lock(&l.state).resting_until = Some(Instant::now() + Duration::from_secs_f64(rest_s));
        }
    }

    /// A trial begins (its length comes with [`TrialBars::planned`]); `label` names it.
    pub fn begins(&self, label: &str) {
        if let Some(l) = &self.live {
            let mut s = lock(&l.state);
            s.resting_until = None;
            s.trial = Some((Instant::now(), None, false));
            l.trial.set_prefix(label.to_owned());
            l.trial.set_position(0);
        }
    }

    /// The running trial's planned length; `lockstep`: it runs on the daemon's clock, faster
    /// than the wall clock, so its bar shows the time spent, not a share of the length.
    pub fn planned(&self, planned_s: f64, lockstep: bool) {
        if let Some(l) = &self.live {
            let mut s = lock(&l.state);
            s.eta.planned(planned_s, lockstep);
            if let Some(t) = s.trial.as_mut() {
                t.1 = Some(planned_s);
                t.2 = lockstep;
            }
        }
    }

    /// The running trial ended (done, failed or interrupted).
    pub fn ends(&self, finished: bool) {
        if let Some(l) = &self.live {
            let mut s = lock(&l.state);
            if let Some((t0, planned, _)) = s.trial.take() {
                if let (true, Some(p)) = (finished, planned) {
                    s.eta.finished(t0.elapsed().as_secs_f64(), p);
                }
            }
            if finished {
                s.left = s.left.saturating_sub(1);
                l.protocol.inc(1);
            }
            redraw(&s, &l.protocol, &l.trial);
        }
    }
}

impl Drop for TrialBars {
    fn drop(&mut self) {
        if let Some(mut l) = self.live.take() {
            l.stop.store(true, Ordering::Release);
            if let Some(h) = l.ticker.take() {
                let _ = h.join();
            }
            l.trial.finish_and_clear();
            l.protocol.finish_and_clear();
            let _ = l.multi.clear();
        }
    }
}

fn lock(m: &Mutex<State>) -> MutexGuard<'_, State> {
    // A panic while holding it leaves plain numbers behind: keep drawing.
    m.lock().unwrap_or_else(|p| p.into_inner())
}

/// Recomputes both bars' messages and the trial bar's position.
fn redraw(s: &State, protocol: &ProgressBar, trial: &ProgressBar) {
    let now = Instant::now();
    let rest_left = s
        .resting_until
        .map_or(0.0, |u| u.saturating_duration_since(now).as_secs_f64());
    let current = s.trial.map(|(t0, planned_s, _)| Current {
        planned_s,
        elapsed_s: now.duration_since(t0).as_secs_f64(),
    });
    // The running (or next, while resting) trial is one of `left`.
    let after = s.left.saturating_sub(1);
    let eta = if current.is_none() && s.resting_until.is_none() {
        // Between trials: the next one is about to begin.
        s.eta.eta_s(None, 0.0, s.left)
    } else {
        s.eta.eta_s(current, rest_left, after)
    };
    protocol.set_message(match eta {
        Some(e) => format!("about {} left", fmt_duration(e)),
        None => "ETA once a trial has run".to_owned(),
    });
    match s.trial {
        Some((t0, Some(planned), lockstep)) => {
            let el = now.duration_since(t0).as_secs_f64();
            if lockstep {
                trial.set_position(0);
                trial.set_message(format!(
                    "{}: {:.0} s trial in lockstep, {} so far",
                    trial.prefix(),
                    planned,
                    fmt_duration(el)
                ));
            } else {
                let frac = if planned > 0.0 { el / planned } else { 1.0 };
                trial.set_position((frac.clamp(0.0, 1.0) * 1000.0) as u64);
                trial.set_message(format!(
                    "{}: {} of {}, {} left",
                    trial.prefix(),
                    fmt_duration(el.min(planned)),
                    fmt_duration(planned),
                    fmt_duration(planned - el)
                ));
            }
        }
        Some((_, None, _)) => {
            trial.set_position(0);
            trial.set_message(format!("{}: starting", trial.prefix()));
        }
        None => {
            trial.set_position(0);
            trial.set_message(match s.resting_until {
                Some(_) => format!("rest, {} left", fmt_duration(rest_left)),
                None => String::new(),
            });
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn no_eta_before_any_length_is_known() {
        let m = EtaModel::new(10.0);
        assert_eq!(m.eta_s(None, 0.0, 4), None);
        let cur = Current {
            planned_s: None,
            elapsed_s: 1.0,
        };
        assert_eq!(m.eta_s(Some(cur), 0.0, 3), None);
    }

    #[test]
    fn first_trial_counts_its_length_plus_the_default_overhead() {
        let mut m = EtaModel::new(10.0);
        m.planned(60.0, false);
        let cur = Current {
            planned_s: Some(60.0),
            elapsed_s: 20.0,
        };
        // (60 + 2 - 20) now, then 3 more of (10 rest + 62).
        let e = m.eta_s(Some(cur), 0.0, 3).unwrap_or(f64::NAN);
        assert!((e - (42.0 + 3.0 * 72.0)).abs() < 1e-9, "{e}");
    }

    #[test]
    fn finished_trials_set_the_wall_to_planned_ratio() {
        let mut m = EtaModel::new(0.0);
        m.planned(60.0, false);
        m.finished(66.0, 60.0); // 1.1
        m.planned(30.0, false);
        let cur = Current {
            planned_s: Some(30.0),
            elapsed_s: 3.0,
        };
        // 33 - 3 now; the rest at the mean planned length 45 s × 1.1.
        let e = m.eta_s(Some(cur), 0.0, 2).unwrap_or(f64::NAN);
        assert!((e - (30.0 + 2.0 * 49.5)).abs() < 1e-9, "{e}");
        // Lockstep rehearsal: 60 s trials done in 6 s.
        let mut fast = EtaModel::new(0.0);
        fast.planned(60.0, true);
        assert_eq!(
            fast.eta_s(None, 0.0, 10),
            None,
            "no guess at the lockstep's speed"
        );
        fast.finished(6.0, 60.0);
        let e = fast.eta_s(None, 0.0, 10).unwrap_or(f64::NAN);
        assert!((e - 60.0).abs() < 1e-9, "{e}");
    }

    #[test]
    fn an_overrunning_trial_and_the_rest_period() {
        let mut m = EtaModel::new(5.0);
        m.planned(10.0, false);
        let late = Current {
            planned_s: Some(10.0),
            elapsed_s: 30.0,
        };
        // Past its expected end: nothing left of it, never negative.
        assert_eq!(m.eta_s(Some(late), 0.0, 0), Some(0.0));
        // Resting (3 s left) before the next trial, with one more after it.
        let e = m.eta_s(None, 3.0, 1).unwrap_or(f64::NAN);
        assert!((e - (3.0 + 17.0)).abs() < 1e-9, "{e}");
    }

    #[test]
    fn durations_read_naturally() {
        assert_eq!(fmt_duration(0.4), "0 s");
        assert_eq!(fmt_duration(12.0), "12 s");
        assert_eq!(fmt_duration(245.0), "4 min 05 s");
        assert_eq!(fmt_duration(3720.0), "1 h 02 min");
        assert_eq!(fmt_duration(-3.0), "0 s");
    }

    #[test]
    fn hidden_bars_draw_nothing_and_start_no_thread() {
        // The test's stderr is not a terminal (cargo captures it), as in a pipe or a log file.
        let b = TrialBars::new(4, 1, 10.0, false);
        assert!(!b.is_visible() || std::io::stderr().is_terminal());
        let q = TrialBars::new(4, 1, 10.0, true);
        assert!(!q.is_visible(), "-q hides the bars");
        let h = TrialBars::with_visibility(4, 1, 10.0, false);
        assert!(h.live.is_none());
        h.begins("trial 1");
        h.planned(30.0, false);
        h.ends(true);
    }

    #[test]
    fn visible_bars_follow_the_trials() {
        // Drawn to a hidden target here; the state is what the ticker draws from.
        let b = TrialBars::with_visibility(3, 0, 0.0, true);
        let l = b.live.as_ref().unwrap_or_else(|| panic!("visible"));
        l.multi.set_draw_target(ProgressDrawTarget::hidden());
        b.begins("trial 0 P01 adaptive ramp");
        b.planned(20.0, false);
        b.ends(true);
        assert_eq!(l.protocol.position(), 1);
        let s = lock(&l.state);
        assert_eq!(s.left, 2);
        assert_eq!(s.eta.done.len(), 1);
        assert!(s.trial.is_none());
    }
}
