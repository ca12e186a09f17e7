//! Intent functions th(t), evaluable at any t (including t < 0), with analytic rates.

use serde::Serialize;
use std::f64::consts::PI;

/// What is wrong with an intent's parameters: the parameter (`param`) and the problem, shown as
/// `` `param` problem `` (e.g. `` `period_s` must be finite and > 0, got -2 ``).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("`{param}` {problem}")]
pub struct IntentError {
    /// The offending parameter, as the TOML key names it.
    pub param: &'static str,
    /// What is wrong with it.
    pub problem: String,
}

/// An agent's intended wheel angle as a function of time.
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum Intent {
    /// offset + amplitude sin(2π t / period + phase).
    Sine {
        /// Peak deviation from the offset.
        amplitude_rad: f64,
        /// One period, > 0.
        period_s: f64,
        /// Phase at t = 0.
        phase_rad: f64,
        /// Centre angle.
        offset_rad: f64,
    },
    /// `before_rad` for t < time_s, `after_rad` from time_s on. The rate is taken as 0
    /// everywhere (the impulse at the jump is not representable; the sampled regressor still
    /// sees the jump through its backward difference).
    Step {
        /// When the angle jumps.
        time_s: f64,
        /// The angle before.
        before_rad: f64,
        /// The angle from `time_s` on.
        after_rad: f64,
    },
    /// `from_rad` until start_s, linear to `to_rad` at end_s, held after.
    Ramp {
        /// When the ramp starts.
        start_s: f64,
        /// When it reaches `to_rad` (> `start_s`).
        end_s: f64,
        /// The angle up to `start_s`.
        from_rad: f64,
        /// The angle from `end_s` on.
        to_rad: f64,
    },
    /// Piecewise-linear through (t_s, angle_rad) points (strictly increasing t), held outside.
    Table {
        /// `(t_s, angle_rad)`, at least one, t strictly increasing.
        points: Vec<(f64, f64)>,
    },
    /// A single-period sine steer (left then right, the steering pattern of a lane change):
    /// amplitude sin(2π (t - start_s) / duration_s) on [start_s, start_s + duration_s], else 0.
    LaneChange {
        /// When the manoeuvre starts.
        start_s: f64,
        /// Its length (one sine period), > 0.
        duration_s: f64,
        /// Peak steer angle (positive: the first half steers positive).
        amplitude_rad: f64,
    },
}

impl Intent {
    /// The paper's human intent: 0.3 sin(2π t / 14).
    pub fn paper_human() -> Self {
        Intent::Sine {
            amplitude_rad: 0.3,
            period_s: 14.0,
            phase_rad: 0.0,
            offset_rad: 0.0,
        }
    }

    /// th(t), rad, for any t.
    pub fn angle_rad(&self, t_s: f64) -> f64 {
        match self {
            Intent::Sine {
                amplitude_rad,
                period_s,
                phase_rad,
                offset_rad,
            } => offset_rad + amplitude_rad * (2.0 * PI * t_s / period_s + phase_rad).sin(),
            Intent::Step {
                time_s,
                before_rad,
                after_rad,
            } => {
                if t_s < *time_s {
                    *before_rad
                } else {
                    *after_rad
                }
            }
            Intent::Ramp {
                start_s,
                end_s,
                from_rad,
                to_rad,
            } => {
                if t_s <= *start_s {
                    *from_rad
                } else if t_s >= *end_s {
                    *to_rad
                } else {
                    from_rad + (to_rad - from_rad) * (t_s - start_s) / (end_s - start_s)
                }
            }
            Intent::Table { points } => table_eval(points, t_s).0,
            Intent::LaneChange {
                start_s,
                duration_s,
                amplitude_rad,
            } => {
                let u = (t_s - start_s) / duration_s;
                if (0.0..=1.0).contains(&u) {
                    amplitude_rad * (2.0 * PI * u).sin()
                } else {
                    0.0
                }
            }
        }
    }

    /// The analytic rate dth/dt at t, rad/s (a step's jump is not representable: its rate is
    /// 0 everywhere; at a ramp's corners it is 0).
    pub fn rate_rad_s(&self, t_s: f64) -> f64 {
        match self {
            Intent::Sine {
                amplitude_rad,
                period_s,
                phase_rad,
                ..
            } => {
                let w = 2.0 * PI / period_s;
                amplitude_rad * w * (w * t_s + phase_rad).cos()
            }
            Intent::Step { .. } => 0.0,
            Intent::Ramp {
                start_s,
                end_s,
                from_rad,
                to_rad,
            } => {
                if t_s > *start_s && t_s < *end_s {
                    (to_rad - from_rad) / (end_s - start_s)
                } else {
                    0.0
                }
            }
            Intent::Table { points } => table_eval(points, t_s).1,
            Intent::LaneChange {
                start_s,
                duration_s,
                amplitude_rad,
            } => {
                let u = (t_s - start_s) / duration_s;
                if (0.0..=1.0).contains(&u) {
                    amplitude_rad * 2.0 * PI / duration_s * (2.0 * PI * u).cos()
                } else {
                    0.0
                }
            }
        }
    }

    /// Problems with the parameters, if any (finite values, positive periods, ordering).
    pub fn check(&self) -> Result<(), IntentError> {
        let bad = |param: &'static str, problem: String| IntentError { param, problem };
        let finite = |name: &'static str, v: f64| {
            if v.is_finite() {
                Ok(())
            } else {
                Err(bad(name, format!("must be finite, got {v}")))
            }
        };
        let positive = |name: &'static str, v: f64| {
            if v.is_finite() && v > 0.0 {
                Ok(())
            } else {
                Err(bad(name, format!("must be finite and > 0, got {v}")))
            }
        };
        match self {
            Intent::Sine {
                amplitude_rad,
                period_s,
                phase_rad,
                offset_rad,
            } => {
                finite("amplitude_rad", *amplitude_rad)?;
                positive("period_s", *period_s)?;
                finite("phase_rad", *phase_rad)?;
                finite("offset_rad", *offset_rad)
            }
            Intent::Step {
                time_s,
                before_rad,
                after_rad,
            } => {
                finite("time_s", *time_s)?;
                finite("before_rad", *before_rad)?;
                finite("after_rad", *after_rad)
            }
            Intent::Ramp {
                start_s,
                end_s,
                from_rad,
                to_rad,
            } => {
                finite("start_s", *start_s)?;
                finite("end_s", *end_s)?;
                finite("from_rad", *from_rad)?;
                finite("to_rad", *to_rad)?;
                if end_s > start_s {
                    Ok(())
                } else {
                    Err(bad(
                        "end_s",
                        format!("({end_s}) must be after `start_s` ({start_s})"),
                    ))
                }
            }
            Intent::Table { points } => {
                if points.is_empty() {
                    return Err(bad(
                        "points",
                        "must hold at least one [t_s, angle_rad] pair".into(),
                    ));
                }
                for (i, (t, a)) in points.iter().enumerate() {
                    finite("points", *t)?;
                    finite("points", *a)?;
                    if i > 0 && *t <= points[i - 1].0 {
                        return Err(bad(
                            "points",
                            format!(
                                "times must increase strictly (entry {i}: {t} after {})",
                                points[i - 1].0
                            ),
                        ));
                    }
                }
                Ok(())
            }
            Intent::LaneChange {
                start_s,
                duration_s,
                amplitude_rad,
            } => {
                finite("start_s", *start_s)?;
                positive("duration_s", *duration_s)?;
                finite("amplitude_rad", *amplitude_rad)
            }
        }
    }
}

/// Angle and slope of a piecewise-linear table at t (held flat outside its range).
fn table_eval(points: &[(f64, f64)], t_s: f64) -> (f64, f64) {
    let Some(first) = points.first() else {
        return (0.0, 0.0);
    };
    if t_s <= first.0 {
        return (first.1, 0.0);
    }
    for w in points.windows(2) {
        let ((t0, a0), (t1, a1)) = (w[0], w[1]);
        if t_s < t1 {
            let slope = (a1 - a0) / (t1 - t0);
            return (a0 + slope * (t_s - t0), slope);
        }
    }
    (points[points.len() - 1].1, 0.0)
}

/// The automation's intent: a function of its own, or c times the human's (the paper's runs).
#[derive(Debug, Clone, PartialEq, Serialize)]
#[serde(tag = "kind", rename_all = "snake_case")]
pub enum AutomationIntent {
    /// th_A(t) = c th_H(t): c = +1 cooperative, -1 non-cooperative.
    ScaledHuman {
        /// The scale factor.
        c: f64,
    },
    /// th_A(t) is an intent of its own.
    Own {
        /// The automation's intent.
        intent: Intent,
    },
}

#[cfg(test)]
mod tests {
    use super::*;

    fn numeric_rate(i: &Intent, t: f64) -> f64 {
        let h = 1e-6;
        (i.angle_rad(t + h) - i.angle_rad(t - h)) / (2.0 * h)
    }

    #[test]
    fn rates_match_numeric_derivatives() {
        let intents = [
            Intent::paper_human(),
            Intent::Sine {
                amplitude_rad: 0.2,
                period_s: 3.0,
                phase_rad: 0.4,
                offset_rad: 0.1,
            },
            Intent::Ramp {
                start_s: 1.0,
                end_s: 3.0,
                from_rad: 0.0,
                to_rad: 0.5,
            },
            Intent::Table {
                points: vec![(0.0, 0.0), (1.0, 0.3), (2.5, -0.2)],
            },
            Intent::LaneChange {
                start_s: 1.0,
                duration_s: 4.0,
                amplitude_rad: 0.1,
            },
        ];
        for i in &intents {
            assert!(i.check().is_ok());
            for t in [-0.7, 0.5, 1.3, 2.2, 2.9, 4.1, 7.0] {
                assert!(
                    (i.rate_rad_s(t) - numeric_rate(i, t)).abs() < 1e-6,
                    "{i:?} at {t}"
                );
            }
        }
    }

    #[test]
    fn shapes() {
        let p = Intent::paper_human();
        assert!((p.angle_rad(3.5) - 0.3).abs() < 1e-15);
        assert!((p.angle_rad(-3.5) + 0.3).abs() < 1e-15);
        let s = Intent::Step {
            time_s: 2.0,
            before_rad: 0.0,
            after_rad: 0.2,
        };
        assert_eq!((s.angle_rad(1.999), s.angle_rad(2.0)), (0.0, 0.2));
        let t = Intent::Table {
            points: vec![(0.0, 0.0), (1.0, 0.3)],
        };
        assert_eq!(
            (t.angle_rad(-1.0), t.angle_rad(0.5), t.angle_rad(9.0)),
            (0.0, 0.15, 0.3)
        );
        let l = Intent::LaneChange {
            start_s: 1.0,
            duration_s: 4.0,
            amplitude_rad: 0.1,
        };
        assert_eq!((l.angle_rad(0.5), l.angle_rad(6.0)), (0.0, 0.0));
        assert!((l.angle_rad(2.0) - 0.1).abs() < 1e-15);
        assert!(
            Intent::Table {
                points: vec![(1.0, 0.0), (1.0, 0.1)]
            }
            .check()
            .is_err()
        );
    }
}
