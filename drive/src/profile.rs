//! A quantity along the track: constant, or piecewise linear in the arc length. The vehicle's
//! speed (from the scenario or an imported trajectory's speed column) and a participant's
//! stiffness K_H (e.g. stiffening before an obstacle) are profiles.

/// A value along the track.
#[derive(Debug, Clone, PartialEq)]
pub enum Profile {
    /// The same value everywhere.
    Constant(f64),
    /// (s_m, value) knots, increasing in s; held beyond the ends (on a closed track the
    /// caller wraps s first).
    AlongTrack(Vec<(f64, f64)>),
}

/// Why a profile is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ProfileError {
    /// A value that is negative or not finite (the value).
    #[error("values must be finite and non-negative, got {0}")]
    Invalid(f64),
    /// A knot whose s is not above the previous knot's.
    #[error("profile knot {index}: s must increase (s = {s_m} m)")]
    NotIncreasing {
        /// The knot's index.
        index: usize,
        /// Its s, m.
        s_m: f64,
    },
    /// `AlongTrack` with no knots.
    #[error("a profile needs at least one knot")]
    Empty,
}

impl Profile {
    /// Checks finiteness, non-negative speeds and increasing knots.
    pub fn validate(&self) -> Result<(), ProfileError> {
        match self {
            Self::Constant(v) => check(*v),
            Self::AlongTrack(knots) => {
                if knots.is_empty() {
                    return Err(ProfileError::Empty);
                }
                for (i, &(s, v)) in knots.iter().enumerate() {
                    check(v)?;
                    if !s.is_finite() || (i > 0 && s <= knots[i - 1].0) {
                        return Err(ProfileError::NotIncreasing { index: i, s_m: s });
                    }
                }
                Ok(())
            }
        }
    }

    /// The value at arc length `s_m`. O(log n).
    pub fn at(&self, s_m: f64) -> f64 {
        match self {
            Self::Constant(v) => *v,
            Self::AlongTrack(knots) => {
                let i = knots.partition_point(|k| k.0 <= s_m);
                if i == 0 {
                    return knots[0].1;
                }
                if i == knots.len() {
                    return knots[i - 1].1;
                }
                let (a, b) = (knots[i - 1], knots[i]);
                a.1 + (s_m - a.0) / (b.0 - a.0) * (b.1 - a.1)
            }
        }
    }
}

fn check(v: f64) -> Result<(), ProfileError> {
    if v.is_finite() && v >= 0.0 {
        Ok(())
    } else {
        Err(ProfileError::Invalid(v))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn piecewise_linear_and_held() {
        let p = Profile::AlongTrack(vec![(0.0, 10.0), (100.0, 20.0)]);
        p.validate().expect("valid");
        assert_eq!(p.at(-5.0), 10.0);
        assert_eq!(p.at(50.0), 15.0);
        assert_eq!(p.at(500.0), 20.0);
        assert!(
            Profile::AlongTrack(vec![(0.0, 1.0), (0.0, 2.0)])
                .validate()
                .is_err()
        );
        assert!(Profile::Constant(f64::NAN).validate().is_err());
    }
}
