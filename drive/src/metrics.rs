//! Driving metrics of one trial, accumulated sample by sample (allocation-free).
//!
//! - Lateral deviation from the assigned lane's centre and from each agent's path: RMS, max.
//! - Lane departures: the footprint outside the assigned lane (count of entries, time out).
//! - Minimum time to line crossing (TLC): the distance from the footprint to the assigned
//!   lane's nearer edge over the lateral speed toward it (first order), over samples moving
//!   toward an edge.
//! - Steering reversal rate: reversals of the wheel angle of at least the gap (2° by default,
//!   the standard definition), low-passed first (2nd-order Butterworth, 0.6 Hz), per minute.
//! - Collisions (count of entries into an obstacle's footprint) and minimum obstacle clearance.

/// The per-sample facts the metrics read (the world fills them in).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Sample {
    /// Time since the previous sample, s (the weight of this one).
    pub dt_s: f64,
    /// The steering-wheel angle, rad (steering reversals).
    pub wheel_angle_rad: f64,
    /// Lateral offset of the vehicle from the assigned lane's centre, m, left positive.
    pub lane_centre_offset_m: f64,
    /// Lateral offset from the human's path, m, left positive.
    pub human_path_offset_m: f64,
    /// Lateral offset from the automation's path, m, left positive.
    pub automation_path_offset_m: f64,
    /// Footprint distance inside the assigned lane's left and right edges, m (negative when
    /// outside).
    pub margin_left_m: f64,
    /// As `margin_left_m`, to the right edge.
    pub margin_right_m: f64,
    /// Lateral speed of the vehicle relative to the track, m/s, left positive.
    pub lateral_speed_m_s: f64,
    /// The footprint overlaps an obstacle's.
    pub colliding: bool,
    /// Distance from the footprint to the nearest obstacle, m (0 when colliding, infinite
    /// without obstacles).
    pub obstacle_clearance_m: f64,
}

/// Steering-reversal detector (gap method) over a low-passed wheel angle.
#[derive(Debug, Clone, Copy, PartialEq)]
struct Reversals {
    gap_rad: f64,
    /// Biquad state (direct form II transposed) and coefficients.
    z1: f64,
    z2: f64,
    b: [f64; 3],
    a: [f64; 2],
    started: bool,
    extreme: f64,
    /// +1 rising, −1 falling, 0 not yet known.
    direction: i8,
    count: u64,
}

impl Reversals {
    fn new(gap_rad: f64, cutoff_hz: f64, dt_s: f64) -> Self {
        // Bilinear-transform Butterworth low pass, Q = 1/√2.
        let k = (std::f64::consts::PI * cutoff_hz * dt_s).tan();
        let q = std::f64::consts::FRAC_1_SQRT_2;
        let norm = 1.0 / (1.0 + k / q + k * k);
        let b0 = k * k * norm;
        Self {
            gap_rad,
            z1: 0.0,
            z2: 0.0,
            b: [b0, 2.0 * b0, b0],
            a: [2.0 * (k * k - 1.0) * norm, (1.0 - k / q + k * k) * norm],
            started: false,
            extreme: 0.0,
            direction: 0,
            count: 0,
        }
    }

    fn push(&mut self, x: f64) {
        if !self.started {
            // Start the filter at rest at the first value (no start-up transient).
            let dc = x;
            self.z1 = dc - self.b[0] * dc;
            self.z2 = self.b[2] * dc - self.a[1] * dc;
            self.extreme = dc;
            self.started = true;
        }
        let y = self.b[0] * x + self.z1;
        self.z1 = self.b[1] * x - self.a[0] * y + self.z2;
        self.z2 = self.b[2] * x - self.a[1] * y;
        match self.direction {
            0 => {
                if y - self.extreme >= self.gap_rad {
                    self.direction = 1;
                    self.extreme = y;
                } else if self.extreme - y >= self.gap_rad {
                    self.direction = -1;
                    self.extreme = y;
                }
            }
            1 => {
                if y > self.extreme {
                    self.extreme = y;
                } else if self.extreme - y >= self.gap_rad {
                    self.count += 1;
                    self.direction = -1;
                    self.extreme = y;
                }
            }
            _ => {
                if y < self.extreme {
                    self.extreme = y;
                } else if y - self.extreme >= self.gap_rad {
                    self.count += 1;
                    self.direction = 1;
                    self.extreme = y;
                }
            }
        }
    }
}

/// Running sums for one RMS/max pair.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
struct Dev {
    sum2: f64,
    max: f64,
}

impl Dev {
    fn push(&mut self, v: f64, dt: f64) {
        self.sum2 += v * v * dt;
        self.max = self.max.max(v.abs());
    }
    fn rms(&self, t: f64) -> f64 {
        if t > 0.0 { (self.sum2 / t).sqrt() } else { 0.0 }
    }
}

/// Accumulates a trial's driving metrics.
#[derive(Debug, Clone, PartialEq)]
pub struct DriveMetrics {
    time_s: f64,
    lane: Dev,
    human: Dev,
    automation: Dev,
    departures: u64,
    out_of_lane_s: f64,
    out: bool,
    min_tlc_s: f64,
    reversals: Reversals,
    collisions: u64,
    colliding: bool,
    min_clearance_m: f64,
}

/// The metrics of a trial.
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct DriveSummary {
    /// Sum of the samples' `dt_s`, s.
    pub duration_s: f64,
    /// Time-weighted RMS of the lateral offset from the lane centre, m.
    pub lane_rms_m: f64,
    /// Largest |offset| from the lane centre, m.
    pub lane_max_m: f64,
    /// RMS offset from the human's path, m.
    pub human_path_rms_m: f64,
    /// Largest |offset| from the human's path, m.
    pub human_path_max_m: f64,
    /// RMS offset from the automation's path, m.
    pub automation_path_rms_m: f64,
    /// Largest |offset| from the automation's path, m.
    pub automation_path_max_m: f64,
    /// Times the footprint left the assigned lane (entries, not samples).
    pub lane_departures: u64,
    /// Time with the footprint partly outside the lane, s.
    pub time_out_of_lane_s: f64,
    /// None when the vehicle never moved toward an edge.
    pub min_tlc_s: Option<f64>,
    /// Reversals of the low-passed wheel angle by at least the gap.
    pub steering_reversals: u64,
    /// `steering_reversals` over the duration, per minute.
    pub steering_reversals_per_min: f64,
    /// Entries into an obstacle's footprint.
    pub collisions: u64,
    /// None without obstacles.
    pub min_obstacle_clearance_m: Option<f64>,
}

impl DriveMetrics {
    /// `gap_rad`: the reversal gap (2° standard); `dt_s`: the sample period the reversal
    /// filter is designed for.
    pub fn new(gap_rad: f64, dt_s: f64) -> Self {
        Self {
            time_s: 0.0,
            lane: Dev::default(),
            human: Dev::default(),
            automation: Dev::default(),
            departures: 0,
            out_of_lane_s: 0.0,
            out: false,
            min_tlc_s: f64::INFINITY,
            reversals: Reversals::new(gap_rad, 0.6, dt_s),
            collisions: 0,
            colliding: false,
            min_clearance_m: f64::INFINITY,
        }
    }

    /// The standard gap, 2°.
    pub const STANDARD_GAP_RAD: f64 = 2.0 * std::f64::consts::PI / 180.0;

    /// Accumulates one sample (no allocation).
    pub fn push(&mut self, s: &Sample) {
        let dt = s.dt_s;
        self.time_s += dt;
        self.lane.push(s.lane_centre_offset_m, dt);
        self.human.push(s.human_path_offset_m, dt);
        self.automation.push(s.automation_path_offset_m, dt);
        let out = s.margin_left_m < 0.0 || s.margin_right_m < 0.0;
        if out {
            self.out_of_lane_s += dt;
            if !self.out {
                self.departures += 1;
            }
        } else {
            // TLC toward the edge the vehicle moves to.
            let tlc = if s.lateral_speed_m_s > 1e-3 {
                s.margin_left_m / s.lateral_speed_m_s
            } else if s.lateral_speed_m_s < -1e-3 {
                s.margin_right_m / -s.lateral_speed_m_s
            } else {
                f64::INFINITY
            };
            self.min_tlc_s = self.min_tlc_s.min(tlc);
        }
        self.out = out;
        self.reversals.push(s.wheel_angle_rad);
        if s.colliding && !self.colliding {
            self.collisions += 1;
        }
        self.colliding = s.colliding;
        self.min_clearance_m = self.min_clearance_m.min(s.obstacle_clearance_m);
    }

    /// The metrics of the samples pushed so far.
    pub fn summary(&self) -> DriveSummary {
        let t = self.time_s;
        DriveSummary {
            duration_s: t,
            lane_rms_m: self.lane.rms(t),
            lane_max_m: self.lane.max,
            human_path_rms_m: self.human.rms(t),
            human_path_max_m: self.human.max,
            automation_path_rms_m: self.automation.rms(t),
            automation_path_max_m: self.automation.max,
            lane_departures: self.departures,
            time_out_of_lane_s: self.out_of_lane_s,
            min_tlc_s: Some(self.min_tlc_s).filter(|v| v.is_finite()),
            steering_reversals: self.reversals.count,
            steering_reversals_per_min: if t > 0.0 {
                self.reversals.count as f64 * 60.0 / t
            } else {
                0.0
            },
            collisions: self.collisions,
            min_obstacle_clearance_m: Some(self.min_clearance_m).filter(|v| v.is_finite()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(angle: f64) -> Sample {
        Sample {
            dt_s: 0.01,
            wheel_angle_rad: angle,
            margin_left_m: 1.0,
            margin_right_m: 1.0,
            obstacle_clearance_m: f64::INFINITY,
            ..Sample::default()
        }
    }

    #[test]
    fn a_slow_sine_of_5_degrees_reverses_twice_per_period() {
        let mut m = DriveMetrics::new(DriveMetrics::STANDARD_GAP_RAD, 0.01);
        let amp = 5f64.to_radians();
        // 0.2 Hz for 60 s: 12 periods, 24 reversals (the first extreme is no reversal).
        for i in 0..6000 {
            let t = f64::from(i) * 0.01;
            m.push(&sample(amp * (std::f64::consts::TAU * 0.2 * t).sin()));
        }
        let s = m.summary();
        assert!(
            (22..=24).contains(&s.steering_reversals),
            "{}",
            s.steering_reversals
        );
        // Below the gap: no reversal.
        let mut m = DriveMetrics::new(DriveMetrics::STANDARD_GAP_RAD, 0.01);
        for i in 0..6000 {
            let t = f64::from(i) * 0.01;
            m.push(&sample(
                0.5f64.to_radians() * (std::f64::consts::TAU * 0.2 * t).sin(),
            ));
        }
        assert_eq!(m.summary().steering_reversals, 0);
    }

    #[test]
    fn departures_tlc_and_collisions_count_entries() {
        let mut m = DriveMetrics::new(DriveMetrics::STANDARD_GAP_RAD, 0.01);
        let mut s = sample(0.0);
        s.lateral_speed_m_s = 0.5;
        s.margin_left_m = 0.4;
        m.push(&s); // TLC 0.8 s
        s.margin_left_m = -0.1;
        s.colliding = true;
        s.obstacle_clearance_m = 0.0;
        m.push(&s);
        m.push(&s);
        s.margin_left_m = 0.2;
        s.colliding = false;
        m.push(&s);
        s.margin_left_m = -0.2;
        m.push(&s);
        let r = m.summary();
        assert_eq!(r.lane_departures, 2);
        assert!((r.time_out_of_lane_s - 0.03).abs() < 1e-12);
        assert!(
            r.min_tlc_s.is_some_and(|t| (t - 0.4).abs() < 1e-12),
            "{r:?}"
        );
        assert_eq!(r.collisions, 1);
        assert_eq!(r.min_obstacle_clearance_m, Some(0.0));
    }
}
