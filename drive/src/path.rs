//! An agent's path: a lane of the track plus a lateral-offset profile along the arc length.
//!
//! The profile starts at 0 and changes by smooth transitions: each moves the offset from its
//! value before to `offset_m` over `[s_m, s_m + length_m]` with a quintic smoothstep (zero
//! slope and curvature at both ends, so the path's curvature stays continuous). A lane change
//! is one transition of one lane width; an evasive manoeuvre is two (out and back).

/// One change of the lateral offset.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct OffsetChange {
    /// Arc length where the transition starts, m.
    pub s_m: f64,
    /// Its length along the track, m (0: a step, which a planner cannot follow smoothly).
    pub length_m: f64,
    /// The offset after it, m, left positive, relative to the path's lane centre.
    pub offset_m: f64,
}

/// An agent's path.
#[derive(Debug, Clone, PartialEq, Default, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct Path {
    /// Lane kept (numbered from the right, see [`crate::Lanes`]).
    #[serde(default)]
    pub lane: u32,
    /// Offset changes, in increasing `s_m`, not overlapping.
    #[serde(default, rename = "offset")]
    pub offsets: Vec<OffsetChange>,
}

/// Lateral position of a path relative to the track centreline at one arc length, and its
/// first two derivatives along s.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Lateral {
    /// Offset from the centreline, m, left positive.
    pub offset_m: f64,
    /// d offset / d s (dimensionless).
    pub slope: f64,
    /// d² offset / d s², 1/m.
    pub curvature_1_m: f64,
}

/// Why a path is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum PathError {
    /// An offset change with a negative or non-finite value.
    #[error("offset {index}: {what} must be finite and non-negative")]
    Invalid {
        /// The offset change's index.
        index: usize,
        /// Which value.
        what: &'static str,
    },
    /// An offset change that starts before the previous one ends.
    #[error("offset {index} starts at s = {s_m} m, before offset {prev} ends at {prev_end_m} m")]
    Overlap {
        /// The offset change's index.
        index: usize,
        /// The previous one's index.
        prev: usize,
        /// Where this one starts, m.
        s_m: f64,
        /// Where the previous one ends, m.
        prev_end_m: f64,
    },
    /// The path's lane is not on the track.
    #[error("lane {lane} does not exist (the track has {count})")]
    NoLane {
        /// The lane asked for (0-based).
        lane: u32,
        /// The track's lane count.
        count: u32,
    },
}

impl Path {
    /// Checks the profile is ordered and finite and the lane exists.
    pub fn validate(&self, lane_count: u32) -> Result<(), PathError> {
        if self.lane >= lane_count {
            return Err(PathError::NoLane {
                lane: self.lane,
                count: lane_count,
            });
        }
        for (i, c) in self.offsets.iter().enumerate() {
            if !(c.s_m.is_finite() && c.s_m >= 0.0) {
                return Err(PathError::Invalid {
                    index: i,
                    what: "s_m",
                });
            }
            if !(c.length_m.is_finite() && c.length_m >= 0.0) {
                return Err(PathError::Invalid {
                    index: i,
                    what: "length_m",
                });
            }
            if !c.offset_m.is_finite() {
                return Err(PathError::Invalid {
                    index: i,
                    what: "offset_m",
                });
            }
            if i > 0 {
                let p = &self.offsets[i - 1];
                if c.s_m < p.s_m + p.length_m {
                    return Err(PathError::Overlap {
                        index: i,
                        prev: i - 1,
                        s_m: c.s_m,
                        prev_end_m: p.s_m + p.length_m,
                    });
                }
            }
        }
        Ok(())
    }

    /// The offset from the lane centre at `s_m` (already wrapped to the track), with its
    /// derivatives. Allocation-free; O(number of changes).
    pub fn offset_at(&self, s_m: f64) -> Lateral {
        let mut before = 0.0;
        for c in &self.offsets {
            if s_m < c.s_m {
                break;
            }
            let end = c.s_m + c.length_m;
            if s_m >= end {
                before = c.offset_m;
                continue;
            }
            // Inside the transition: quintic smoothstep 10t³ − 15t⁴ + 6t⁵.
            let d = c.offset_m - before;
            let t = (s_m - c.s_m) / c.length_m;
            let t2 = t * t;
            let h = t2 * t * (10.0 - 15.0 * t + 6.0 * t2);
            let h1 = 30.0 * t2 * (1.0 - t) * (1.0 - t);
            let h2 = 60.0 * t * (1.0 - t) * (1.0 - 2.0 * t);
            return Lateral {
                offset_m: before + d * h,
                slope: d * h1 / c.length_m,
                curvature_1_m: d * h2 / (c.length_m * c.length_m),
            };
        }
        Lateral {
            offset_m: before,
            slope: 0.0,
            curvature_1_m: 0.0,
        }
    }

    /// Lateral position relative to the track centreline (lane centre + offset).
    pub fn lateral_at(&self, lanes: &crate::Lanes, s_m: f64) -> Lateral {
        let mut l = self.offset_at(s_m);
        l.offset_m += lanes.centre_offset_m(self.lane);
        l
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_lane_change_is_smooth_and_ends_at_its_offset() {
        let p = Path {
            lane: 0,
            offsets: vec![OffsetChange {
                s_m: 100.0,
                length_m: 50.0,
                offset_m: 3.5,
            }],
        };
        assert_eq!(p.offset_at(99.0).offset_m, 0.0);
        assert_eq!(p.offset_at(150.0).offset_m, 3.5);
        let mid = p.offset_at(125.0);
        assert!((mid.offset_m - 1.75).abs() < 1e-12);
        assert!(mid.slope > 0.0 && mid.curvature_1_m.abs() < 1e-12);
        // Derivatives against finite differences.
        for s in [105.0, 112.0, 131.0, 147.0] {
            let h = 1e-4;
            let (a, b, c) = (p.offset_at(s - h), p.offset_at(s), p.offset_at(s + h));
            assert!(((c.offset_m - a.offset_m) / (2.0 * h) - b.slope).abs() < 1e-7);
            assert!(((c.slope - a.slope) / (2.0 * h) - b.curvature_1_m).abs() < 1e-7);
        }
    }

    #[test]
    fn validation() {
        let mut p = Path {
            lane: 2,
            offsets: vec![],
        };
        assert!(matches!(p.validate(2), Err(PathError::NoLane { .. })));
        p.lane = 1;
        p.offsets = vec![
            OffsetChange {
                s_m: 10.0,
                length_m: 20.0,
                offset_m: 1.0,
            },
            OffsetChange {
                s_m: 25.0,
                length_m: 5.0,
                offset_m: 0.0,
            },
        ];
        assert!(matches!(
            p.validate(2),
            Err(PathError::Overlap { index: 1, .. })
        ));
    }
}
