//! What to send at a given script time (pure: times and sequence numbers are passed in).
//!
//! Preview layout: at script time t the current sample is k = floor(t / Ts). Preview sample 0
//! is sample k − [`LEAD_SAMPLES`] (the daemon differentiates theta at its current sample
//! against the one before), and the preview runs to sample k + Np + [`TRAIL_SAMPLES`], so
//! n = Np + 1 + LEAD + TRAIL. The daemon's horizon starts wherever its trial's sample falls
//! inside the current Ts slot and a message is used until the next one arrives; the extra
//! samples keep that horizon covered (no `*_preview_held`) however the two grids are offset.
//! `preview_start_sample` is -1 (align by time): this tool does not know the daemon's trial
//! sample numbers, only its timeline.
//!
//! Script time past the script's length holds the end value (or wraps with `--loop`).

use hsc_lcmtypes::hsc::{automation_intent_t, human_intent_t};

use super::script::Script;

/// Preview samples sent before the current sample.
pub const LEAD_SAMPLES: usize = 1;
/// Preview samples sent beyond the horizon's last sample.
pub const TRAIL_SAMPLES: usize = 2;
/// Largest |angle| the daemon accepts, rad (±4π).
pub const MAX_ANGLE_RAD: f64 = 4.0 * std::f64::consts::PI;
/// Slack when finding the sample of a time, so k·Ts rounding never drops a sample.
const SAMPLE_SLACK: f64 = 1e-9;

/// Why a plan cannot be made or a frame built.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PlanError {
    /// `--loop` without a script length to wrap at.
    #[error("--loop needs a script length (duration_s in the script) and `{script}` has none")]
    LoopNeedsLength {
        /// The script's name.
        script: String,
    },
    /// A path gave an angle the daemon would reject.
    #[error(
        "{who} path at script time {t_s} s: angle {angle_rad} rad is not finite or beyond ±4π \
         (the daemon rejects it)"
    )]
    Angle {
        /// `human` or `automation`.
        who: &'static str,
        /// Script time of the bad sample, s.
        t_s: f64,
        /// The angle, rad.
        angle_rad: f64,
    },
}

/// A script made ready to send: its Ts, Np, looping and sender name resolved.
#[derive(Debug, Clone)]
pub struct Plan {
    /// The validated script.
    pub script: Script,
    /// Preview sample spacing Ts, s (`--ts`, else the script's, else [`super::DEFAULT_TS_S`]).
    pub ts_s: f64,
    /// Preview samples per frame Np (`--np`, else the script's, else [`super::DEFAULT_NP`]).
    pub np: usize,
    /// `--loop`: script time wraps at the script's length.
    pub looping: bool,
    /// `source` of every message.
    pub source: String,
}

/// One publish instant: the messages and where they sit in script time.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Script time of this frame, s (`--start-at` included; not wrapped).
    pub t_s: f64,
    /// Current sample k (not wrapped).
    pub sample: i64,
    /// Script time of preview sample 0 (not wrapped): (k − LEAD)·Ts.
    pub preview_start_t_s: f64,
    /// The HSC_HUMAN_INTENT message (None when the script has no human part).
    pub human: Option<human_intent_t>,
    /// The HSC_AUTOMATION_INTENT message (None when the script has no automation part).
    pub automation: Option<automation_intent_t>,
}

impl Plan {
    /// `looping` needs a script length.
    pub fn new(
        script: Script,
        ts_s: f64,
        np: usize,
        looping: bool,
        source: String,
    ) -> Result<Self, PlanError> {
        if looping && script.length_s.is_none() {
            return Err(PlanError::LoopNeedsLength {
                script: script.name,
            });
        }
        Ok(Self {
            script,
            ts_s,
            np,
            looping,
            source,
        })
    }

    /// Samples per preview: Np + 1 + LEAD + TRAIL.
    pub fn preview_len(&self) -> usize {
        self.np + 1 + LEAD_SAMPLES + TRAIL_SAMPLES
    }

    /// The sample whose slot holds `t_s`.
    pub fn sample_at(&self, t_s: f64) -> i64 {
        (t_s / self.ts_s + SAMPLE_SLACK).floor() as i64
    }

    /// Where the script is evaluated for script time `t_s`: wrapped into [0, length) with
    /// `--loop`, else held at the length once past it.
    pub fn eval_time_s(&self, t_s: f64) -> f64 {
        match self.script.length_s {
            Some(len) if self.looping => t_s.rem_euclid(len),
            Some(len) => t_s.min(len),
            None => t_s,
        }
    }

    /// The messages for script time `t_s`. `origin_utime`: wall (or daemon-timeline) µs of
    /// script time 0; `utime`: the build time; `seq`: this frame's sequence number (one per
    /// message on each channel). Fails if an angle is non-finite or beyond ±4π.
    pub fn frame(
        &self,
        t_s: f64,
        origin_utime: i64,
        utime: i64,
        seq: i64,
    ) -> Result<Frame, PlanError> {
        let k = self.sample_at(t_s);
        let first = k - LEAD_SAMPLES as i64;
        let preview_start_t_s = first as f64 * self.ts_s;
        let preview_start_utime = origin_utime + (preview_start_t_s * 1e6).round() as i64;
        let n = self.preview_len();
        let times = (0..n).map(|i| self.eval_time_s((first + i as i64) as f64 * self.ts_s));
        let check = |who: &'static str, t: f64, a: f64| {
            if a.is_finite() && a.abs() <= MAX_ANGLE_RAD {
                Ok(a)
            } else {
                Err(PlanError::Angle {
                    who,
                    t_s: t,
                    angle_rad: a,
                })
            }
        };
        let human = match &self.script.human {
            Some(_) => {
                let mut preview = Vec::with_capacity(n);
                for t in times.clone() {
                    let a = self.script.human_angle_rad(t).unwrap_or(0.0);
                    preview.push(check("human", t, a)?);
                }
                let k_eval = self
                    .sample_at(self.eval_time_s(k as f64 * self.ts_s))
                    .max(0);
                let (k_h, b_h) = self
                    .script
                    .z_h_at(usize::try_from(k_eval).unwrap_or(0), self.ts_s)
                    .unwrap_or((0.0, 0.0));
                Some(human_intent_t {
                    utime,
                    seq,
                    preview_start_utime,
                    preview_start_sample: -1,
                    ts_s: self.ts_s,
                    n: n as i32,
                    preview_angle_rad: preview,
                    k_h_nm_per_rad: k_h,
                    b_h_nms_per_rad: b_h,
                    source: self.source.clone(),
                })
            }
            None => None,
        };
        let automation = match &self.script.automation {
            Some(_) => {
                let mut preview = Vec::with_capacity(n);
                for t in times {
                    let a = self.script.automation_angle_rad(t).unwrap_or(0.0);
                    preview.push(check("automation", t, a)?);
                }
                Some(automation_intent_t {
                    utime,
                    seq,
                    preview_start_utime,
                    preview_start_sample: -1,
                    ts_s: self.ts_s,
                    n: n as i32,
                    preview_angle_rad: preview,
                    source: self.source.clone(),
                })
            }
            None => None,
        };
        Ok(Frame {
            t_s,
            sample: k,
            preview_start_t_s,
            human,
            automation,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::intent::script::HumanScript;
    use hsc_control::scenario::{AutomationIntent, Intent, Profile};

    fn plan(length_s: Option<f64>, looping: bool) -> Plan {
        let script = Script {
            name: "t".into(),
            ts_s: None,
            np: None,
            length_s,
            human: Some(HumanScript {
                path: Intent::Ramp {
                    start_s: 0.0,
                    end_s: 10.0,
                    from_rad: 0.0,
                    to_rad: 1.0,
                },
                k_h: Profile::by_step(&[(0, 1.0), (30, 0.05)]),
                b_h: Profile::constant(0.01),
            }),
            automation: Some(AutomationIntent::ScaledHuman { c: -1.0 }),
        };
        Plan::new(script, 0.1, 20, looping, "src".into()).unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn preview_starts_one_sample_back_and_spans_the_horizon() {
        let p = plan(None, false);
        let f = p
            .frame(2.05, 1_000_000, 7, 3)
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(f.sample, 20);
        let h = f.human.unwrap_or_default();
        assert_eq!((h.n, h.preview_angle_rad.len()), (24, 24));
        assert_eq!(h.preview_start_utime, 1_000_000 + 1_900_000);
        assert_eq!((h.seq, h.utime, h.preview_start_sample), (3, 7, -1));
        for (i, a) in h.preview_angle_rad.iter().enumerate() {
            let t = (19 + i) as f64 * 0.1;
            assert!((a - t / 10.0).abs() < 1e-12, "{i}");
        }
        let a = f.automation.unwrap_or_default();
        assert!(
            a.preview_angle_rad
                .iter()
                .zip(&h.preview_angle_rad)
                .all(|(x, y)| (x + y).abs() < 1e-15)
        );
        // K_H switches on the sample: 29 → 1.0, 30 → 0.05.
        assert_eq!(
            p.frame(2.99, 0, 0, 0)
                .ok()
                .and_then(|f| f.human)
                .map(|h| h.k_h_nm_per_rad),
            Some(1.0)
        );
        assert_eq!(
            p.frame(3.0, 0, 0, 0)
                .ok()
                .and_then(|f| f.human)
                .map(|h| h.k_h_nm_per_rad),
            Some(0.05)
        );
    }

    #[test]
    fn past_the_end_holds_and_loop_wraps() {
        let held = plan(Some(5.0), false);
        let h = held
            .frame(4.95, 0, 0, 0)
            .ok()
            .and_then(|f| f.human)
            .unwrap_or_default();
        // Samples from 4.8 s on: 4.8, 4.9, then 5.0 held.
        assert!((h.preview_angle_rad[0] - 0.48).abs() < 1e-12);
        assert!(
            h.preview_angle_rad[2..]
                .iter()
                .all(|a| (a - 0.5).abs() < 1e-12)
        );
        let looped = plan(Some(5.0), true);
        let h = looped
            .frame(4.95, 0, 0, 0)
            .ok()
            .and_then(|f| f.human)
            .unwrap_or_default();
        assert!((h.preview_angle_rad[2]).abs() < 1e-12, "5.0 s wraps to 0");
        assert!((h.preview_angle_rad[3] - 0.01).abs() < 1e-12);
        assert!(Plan::new(held.script.clone(), 0.1, 20, true, String::new()).is_ok());
        let mut endless = held.script;
        endless.length_s = None;
        assert!(Plan::new(endless, 0.1, 20, true, String::new()).is_err());
    }

    #[test]
    fn angles_beyond_four_pi_are_refused() {
        let mut p = plan(None, false);
        if let Some(h) = &mut p.script.human {
            h.path = Intent::Step {
                time_s: 5.0,
                before_rad: 0.0,
                after_rad: 20.0,
            };
        }
        // The preview reaches (k + 22)·Ts: at 2.7 s up to 4.9 s, at 2.8 s to 5.0 s.
        assert!(p.frame(2.7, 0, 0, 0).is_ok());
        let e = p.frame(2.8, 0, 0, 0).err();
        assert!(
            matches!(e, Some(PlanError::Angle { who: "human", t_s, .. }) if (t_s - 5.0).abs() < 1e-9),
            "{e:?}"
        );
        let text = e.map(|e| e.to_string()).unwrap_or_default();
        assert!(text.contains("human path at script time 5"), "{text}");
    }
}
