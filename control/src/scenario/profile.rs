//! Piecewise-constant impedance profiles (K_H, B_H), switching on the integer step k.

use serde::Serialize;

/// What is wrong with a profile (entries counted from 0).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProfileError {
    /// No entries: the profile would have no value at k = 0.
    #[error("profile must have at least one entry")]
    Empty,
    /// The first entry starts after step 0 / time 0.
    #[error("the first entry must start at step 0 (or time 0)")]
    LateStart,
    /// An impedance value that is negative or not finite.
    #[error("entry {entry}: value must be finite and >= 0, got {value}")]
    Value {
        /// The entry's index.
        entry: usize,
        /// Its value.
        value: f64,
    },
    /// A `from_s` that is NaN or infinite.
    #[error("entry {entry}: from_s must be finite")]
    FromS {
        /// The entry's index.
        entry: usize,
    },
    /// Switch points not strictly increasing.
    #[error("entry {entry}: switch points must increase strictly")]
    NotIncreasing {
        /// The first entry out of order.
        entry: usize,
    },
    /// Step- and time-based entries in one profile (their order would depend on Ts).
    #[error("entry {entry}: do not mix from_step and from_s in one profile")]
    Mixed {
        /// The first entry of the other kind.
        entry: usize,
    },
}

/// Where an entry starts: at a step index, or at a time (resolved with the scenario's Ts, so a
/// time-based profile keeps its timing when Ts is swept).
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Switch {
    /// From step k on.
    Step(usize),
    /// From the first t_k at or after this time, s.
    Time(f64),
}

impl Switch {
    /// Does this entry apply at step k (t_k = k Ts)? Times get 1e-9 Ts of slack so that
    /// 8.0 s with Ts = 0.1 switches at k = 80 despite rounding in k·Ts.
    fn reached(self, k: usize, ts_s: f64) -> bool {
        match self {
            Switch::Step(s) => k >= s,
            Switch::Time(t) => k as f64 * ts_s >= t - 1e-9 * ts_s,
        }
    }
}

/// One piece of a [`Profile`]: `value` from `from` on, until the next entry.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct ProfileEntry {
    /// Where it starts.
    pub from: Switch,
    /// The impedance value (N·m/rad for K_H, N·m·s/rad for B_H), finite, >= 0.
    pub value: f64,
}

/// A piecewise-constant profile; the first entry must start at step 0 / time ≤ 0.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Profile {
    /// The pieces, in increasing start order.
    pub entries: Vec<ProfileEntry>,
}

impl Profile {
    /// `value` at every step.
    pub fn constant(value: f64) -> Self {
        Self {
            entries: vec![ProfileEntry {
                from: Switch::Step(0),
                value,
            }],
        }
    }

    /// Steps and values, e.g. `&[(0, 1.0), (80, 0.05), (200, 0.75)]`.
    pub fn by_step(table: &[(usize, f64)]) -> Self {
        Self {
            entries: table
                .iter()
                .map(|(k, v)| ProfileEntry {
                    from: Switch::Step(*k),
                    value: *v,
                })
                .collect(),
        }
    }

    /// The value at step k: the last entry whose switch has been reached.
    pub fn value_at(&self, k: usize, ts_s: f64) -> f64 {
        self.entries
            .iter()
            .rev()
            .find(|e| e.from.reached(k, ts_s))
            .or(self.entries.first())
            .map_or(0.0, |e| e.value)
    }

    /// Problems, if any: empty, not starting at 0, non-monotone switches, negative values.
    pub fn check(&self) -> Result<(), ProfileError> {
        let Some(first) = self.entries.first() else {
            return Err(ProfileError::Empty);
        };
        let start_ok = match first.from {
            Switch::Step(s) => s == 0,
            Switch::Time(t) => t <= 0.0,
        };
        if !start_ok {
            return Err(ProfileError::LateStart);
        }
        let key = |s: Switch| match s {
            Switch::Step(k) => (0, k as f64),
            Switch::Time(t) => (1, t),
        };
        for (i, e) in self.entries.iter().enumerate() {
            if !(e.value.is_finite() && e.value >= 0.0) {
                return Err(ProfileError::Value {
                    entry: i,
                    value: e.value,
                });
            }
            if let Switch::Time(t) = e.from {
                if !t.is_finite() {
                    return Err(ProfileError::FromS { entry: i });
                }
            }
            if i > 0 {
                let (a, b) = (key(self.entries[i - 1].from), key(e.from));
                if a.0 == b.0 && b.1 <= a.1 {
                    return Err(ProfileError::NotIncreasing { entry: i });
                }
                if a.0 != b.0 {
                    return Err(ProfileError::Mixed { entry: i });
                }
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn switches_on_the_step() {
        let p = Profile::by_step(&[(0, 1.0), (80, 0.05), (200, 0.75)]);
        assert_eq!(p.value_at(79, 0.1), 1.0);
        assert_eq!(p.value_at(80, 0.1), 0.05);
        assert_eq!(p.value_at(199, 0.1), 0.05);
        assert_eq!(p.value_at(300, 0.1), 0.75);
        let t = Profile {
            entries: vec![
                ProfileEntry {
                    from: Switch::Time(0.0),
                    value: 1.0,
                },
                ProfileEntry {
                    from: Switch::Time(8.0),
                    value: 0.05,
                },
            ],
        };
        assert_eq!(t.value_at(79, 0.1), 1.0);
        assert_eq!(t.value_at(80, 0.1), 0.05);
        assert_eq!(t.value_at(160, 0.05), 0.05);
        assert_eq!(t.value_at(159, 0.05), 1.0);
        assert!(p.check().is_ok() && t.check().is_ok());
        assert!(Profile::by_step(&[(1, 1.0)]).check().is_err());
        assert!(Profile::by_step(&[(0, 1.0), (0, 2.0)]).check().is_err());
        assert!(Profile::by_step(&[(0, -1.0)]).check().is_err());
    }
}
