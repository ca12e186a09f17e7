//! Metrics of spec §5: torques, differential torque, interaction torques, authority share
//! K_A/(K_A+K_H), as means and RMS over named windows on t_k.

use serde::Serialize;

use crate::sim::{Sample, SimResult};

/// A window whose end is before its start (or either is NaN).
#[derive(Debug, Clone, Copy, PartialEq, thiserror::Error)]
#[error("needs start_s <= end_s, got [{start_s}, {end_s}]")]
pub struct WindowError {
    /// The window's start, s.
    pub start_s: f64,
    /// The window's end, s.
    pub end_s: f64,
}

/// A named window on t_k: [start, end) or [start, end].
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Window {
    /// The name results report it under (`P1`, `Q2`, ...).
    pub name: String,
    /// First t_k inside, s.
    pub start_s: f64,
    /// End on t_k, s; inside only if `end_inclusive`.
    pub end_s: f64,
    /// `[start, end]` rather than `[start, end)` (the spec's P3 = [20, 30] includes the run's
    /// last sample).
    pub end_inclusive: bool,
}

/// Slack on window edges, so that t_k = k·Ts rounding never moves a sample across an edge.
const EDGE_TOL_S: f64 = 1e-9;

impl Window {
    /// `[start_s, end_s)`.
    pub fn half_open(name: &str, start_s: f64, end_s: f64) -> Self {
        Self {
            name: name.to_string(),
            start_s,
            end_s,
            end_inclusive: false,
        }
    }

    /// `[start_s, end_s]`.
    pub fn closed(name: &str, start_s: f64, end_s: f64) -> Self {
        Self {
            name: name.to_string(),
            start_s,
            end_s,
            end_inclusive: true,
        }
    }

    /// Whether sample time `t_s` is inside, with 1 ns of slack on both edges so that
    /// t_k = k·Ts rounding never moves a sample across one.
    pub fn contains(&self, t_s: f64) -> bool {
        let after_start = t_s >= self.start_s - EDGE_TOL_S;
        let before_end = if self.end_inclusive {
            t_s <= self.end_s + EDGE_TOL_S
        } else {
            t_s < self.end_s - EDGE_TOL_S
        };
        after_start && before_end
    }

    /// Refuses a window whose end is before its start or that has a NaN edge.
    pub fn check(&self) -> Result<(), WindowError> {
        if self.start_s.is_nan() || self.end_s.is_nan() || self.end_s < self.start_s {
            return Err(WindowError {
                start_s: self.start_s,
                end_s: self.end_s,
            });
        }
        Ok(())
    }
}

/// Mean and RMS of one quantity over a window (both 0 for an empty window).
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct Stats {
    /// Arithmetic mean, in the quantity's unit.
    pub mean: f64,
    /// Root mean square, in the quantity's unit.
    pub rms: f64,
}

impl Stats {
    fn of(values: impl Iterator<Item = f64>) -> Self {
        let (mut n, mut sum, mut sq) = (0usize, 0.0, 0.0);
        for v in values {
            n += 1;
            sum += v;
            sq += v * v;
        }
        if n == 0 {
            return Self::default();
        }
        Self {
            mean: sum / n as f64,
            rms: (sq / n as f64).sqrt(),
        }
    }
}

/// The spec §5 statistics of one window (field names are the results' column names).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct WindowMetrics {
    /// The window's name (`all` for the whole run).
    pub name: String,
    /// As [`Window::start_s`].
    pub start_s: f64,
    /// As [`Window::end_s`].
    pub end_s: f64,
    /// As [`Window::end_inclusive`].
    pub end_inclusive: bool,
    /// Samples inside the window (0: every statistic is 0).
    pub samples: usize,
    /// tau_H = Theta_H·Z_H, the human's intent torque, N·m.
    pub tau_h_nm: Stats,
    /// tau_A = Theta_A·Z_A, the automation's intent torque, N·m.
    pub tau_a_nm: Stats,
    /// d = |tau_H - tau_A|, N·m.
    pub differential_torque_nm: Stats,
    /// The human's interaction torque K_H (th_H - th_S) + B_H (dth_H - thd_S), N·m.
    pub tau_h_int_nm: Stats,
    /// The automation's interaction torque, N·m.
    pub tau_a_int_nm: Stats,
    /// K_A/(K_A+K_H) (see [`authority_share`]), dimensionless.
    pub authority_share: Stats,
    /// The automation's damping B_A, N·m·s/rad.
    pub b_a: Stats,
    /// The automation's stiffness K_A, N·m/rad.
    pub k_a: Stats,
    /// The human's stiffness K_H, N·m/rad.
    pub k_h: Stats,
    /// The wheel angle th_S, rad.
    pub theta_s_rad: Stats,
}

/// The metrics of one run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Metrics {
    /// The scenario's name.
    pub scenario: String,
    /// "all" first, then the requested windows in order.
    pub windows: Vec<WindowMetrics>,
}

impl Metrics {
    /// The window called `name`, if it was requested (`all` always is).
    pub fn window(&self, name: &str) -> Option<&WindowMetrics> {
        self.windows.iter().find(|w| w.name == name)
    }
}

/// K_A/(K_A+K_H); 0.5 when both stiffnesses are 0 (neither agent holds any authority).
pub fn authority_share(k_a: f64, k_h: f64) -> f64 {
    let sum = k_a + k_h;
    if sum > 0.0 { k_a / sum } else { 0.5 }
}

/// Metrics over "all" samples plus each of `windows`.
pub fn metrics(result: &SimResult, windows: &[Window]) -> Metrics {
    let all = match (result.samples.first(), result.samples.last()) {
        (Some(a), Some(b)) => Window::closed("all", a.t_s, b.t_s),
        _ => Window::closed("all", 0.0, 0.0),
    };
    let windows = std::iter::once(&all).chain(windows.iter());
    Metrics {
        scenario: result.scenario.clone(),
        windows: windows
            .map(|w| window_metrics(&result.samples, w))
            .collect(),
    }
}

fn window_metrics(samples: &[Sample], w: &Window) -> WindowMetrics {
    let inside = || samples.iter().filter(|s| w.contains(s.t_s));
    let stat = |f: fn(&Sample) -> f64| Stats::of(inside().map(f));
    WindowMetrics {
        name: w.name.clone(),
        start_s: w.start_s,
        end_s: w.end_s,
        end_inclusive: w.end_inclusive,
        samples: inside().count(),
        tau_h_nm: stat(|s| s.tau_h_nm),
        tau_a_nm: stat(|s| s.tau_a_nm),
        differential_torque_nm: stat(|s| s.d_nm),
        tau_h_int_nm: stat(|s| s.tau_h_int_nm),
        tau_a_int_nm: stat(|s| s.tau_a_int_nm),
        authority_share: stat(|s| authority_share(s.k_a, s.k_h)),
        b_a: stat(|s| s.b_a),
        k_a: stat(|s| s.k_a),
        k_h: stat(|s| s.k_h),
        theta_s_rad: stat(|s| s.theta_s_rad),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stats_mean_and_rms() {
        let s = Stats::of([3.0, -3.0, 3.0, -3.0].into_iter());
        assert_eq!((s.mean, s.rms), (0.0, 3.0));
        assert_eq!(Stats::of(std::iter::empty()), Stats::default());
    }

    #[test]
    fn authority_share_edges() {
        assert_eq!(authority_share(1.0, 1.0), 0.5);
        assert_eq!(authority_share(0.0, 0.0), 0.5);
        assert_eq!(authority_share(0.0, 2.0), 0.0);
        assert!((authority_share(3.0, 1.0) - 0.75).abs() < 1e-15);
    }

    #[test]
    fn window_edges_survive_rounding() {
        let p1 = Window::half_open("P1", 0.0, 8.0);
        let p3 = Window::closed("P3", 20.0, 30.0);
        // 80 * 0.1 and 300 * 0.1 are not exactly 8 and 30 in every rounding; edges must hold.
        assert!(!p1.contains(80.0 * 0.1) && p1.contains(79.0 * 0.1) && p1.contains(0.0));
        assert!(p3.contains(300.0 * 0.1) && p3.contains(200.0 * 0.1) && !p3.contains(199.0 * 0.1));
        assert!(Window::half_open("x", 2.0, 1.0).check().is_err());
    }
}
