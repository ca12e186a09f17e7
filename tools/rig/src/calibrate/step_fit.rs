//! The motor step's fit, pure: the wheel's angular acceleration under a torque step from the
//! device's own samples, timed by the device's clock (`device_time_us` in every SAMPLE,
//! drivers/PROTOCOL.md §3), never by when the host happened to read them. A stalled host or IO
//! thread then only costs points: it cannot stretch or squeeze the time axis, which is what
//! skewed the old host-timestamped fit (4 % low once in a loaded test run).

use super::fit::{FitError, fit_quadratic};

/// One sample the host read during the step, as the device stamped it. The host reads the
/// newest sample in a polling loop, so the same sample may come twice (same `sample_seq`) and
/// samples may be missed; the fit takes care of both.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct StepSample {
    /// The device's sample counter (wrapping): a repeat is the same sample read again.
    pub sample_seq: u32,
    /// The device's clock when it took the sample, µs since its reset (wrapping).
    pub device_time_us: u32,
    /// Whether the amplifier was enabled in this sample (SAMPLE flag ENABLED).
    pub enabled: bool,
    /// Measured motor current, mA (signed like the command).
    pub current_ma: i32,
    /// Wheel angle, rad (the raw count through the starting calibration).
    pub angle_rad: f64,
}

/// What the step fit found.
#[derive(Debug, Clone, PartialEq)]
pub struct StepFit {
    /// Angular acceleration, rad/s² (2 × the quadratic's t² coefficient).
    pub alpha_rad_s2: f64,
    /// Distinct samples in the fitted window.
    pub points: usize,
    /// Samples the device counted inside the window that the host never read (gaps in
    /// `sample_seq`): harmless with device time, reported so a slow host shows.
    pub missed_samples: u64,
    /// Device time from the current onset to the last fitted sample, s.
    pub span_s: f64,
    /// Root mean square of angle − fit over the window, rad.
    pub rms_residual_rad: f64,
}

/// Why the samples of a step cannot be fitted (beyond too few points).
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum StepError {
    /// No sample shows the amplifier enabled with at least the onset current.
    #[error("no sample with the amplifier enabled and at least {onset_ma} mA: is it powered?")]
    NoCurrent {
        /// The onset threshold, mA.
        onset_ma: u32,
    },
    /// After the onset the amplifier was disabled or its current fell below the threshold
    /// (a device watchdog trip, a fault): the step was not a step.
    #[error(
        "the current fell to {current_ma} mA (enabled: {enabled}) {t_s:.3} s into the step: the step was interrupted"
    )]
    Interrupted {
        /// Device time since the onset, s.
        t_s: f64,
        /// Measured current then, mA.
        current_ma: i32,
        /// Whether the amplifier was still enabled.
        enabled: bool,
    },
    /// `sample_seq` or `device_time_us` went backwards (a device reset mid-step).
    #[error("the device's sample counter or clock went backwards at sample {0}")]
    Backwards(u32),
    /// The quadratic fit refused the window.
    #[error(transparent)]
    Fit(#[from] FitError),
}

/// Counter and clock differences that are "backwards" when read as wrapping u32 (more than
/// half the range: a step lasts well under the clock's 71-minute wrap).
const HALF: u32 = 1 << 31;

/// Fits θ = c0 + c1 t + c2 t² over the step's samples, t in device seconds from the current
/// onset: the first sample with the amplifier enabled and |current| ≥ `onset_ma` (the host
/// sends ENABLE and the first current command separately, so the enable itself is not the
/// step's start). Samples up to `skip_s` after the onset (the current's rise and settling) are
/// left out; repeats of one `sample_seq` count once. Refused when no sample reaches the
/// onset, when after the onset the amplifier is disabled or the current falls below
/// `onset_ma`, when the counter or clock runs backwards, or with fewer than `min_points`
/// (at least 3) distinct samples in the window.
pub fn fit_torque_step(
    samples: &[StepSample],
    onset_ma: u32,
    skip_s: f64,
    min_points: usize,
) -> Result<StepFit, StepError> {
    let on = |s: &StepSample| s.enabled && s.current_ma.unsigned_abs() >= onset_ma;
    let first = samples
        .iter()
        .position(on)
        .ok_or(StepError::NoCurrent { onset_ma })?;
    let origin = samples[first];
    let mut prev = origin;
    let mut pts: Vec<(f64, f64)> = Vec::with_capacity(samples.len() - first);
    let mut missed = 0u64;
    let mut last_in_window: Option<u32> = None;
    for (i, s) in samples.iter().enumerate().skip(first) {
        let dseq = s.sample_seq.wrapping_sub(prev.sample_seq);
        let dt_us = s.device_time_us.wrapping_sub(prev.device_time_us);
        if dseq >= HALF || dt_us >= HALF {
            return Err(StepError::Backwards(s.sample_seq));
        }
        if dseq == 0 && i > first {
            continue; // the same sample read again
        }
        prev = *s;
        let t_s = f64::from(s.device_time_us.wrapping_sub(origin.device_time_us)) * 1e-6;
        if !on(s) {
            return Err(StepError::Interrupted {
                t_s,
                current_ma: s.current_ma,
                enabled: s.enabled,
            });
        }
        if t_s < skip_s {
            continue;
        }
        if let Some(q) = last_in_window {
            missed += u64::from(s.sample_seq.wrapping_sub(q).saturating_sub(1));
        }
        last_in_window = Some(s.sample_seq);
        pts.push((t_s, s.angle_rad));
    }
    if pts.len() < min_points.max(3) {
        return Err(FitError::TooFewPoints {
            got: pts.len(),
            need: min_points.max(3),
        }
        .into());
    }
    let (c0, c1, c2) = fit_quadratic(&pts)?;
    let rms_residual_rad = (pts
        .iter()
        .map(|&(t, y)| (y - (c0 + c1 * t + c2 * t * t)).powi(2))
        .sum::<f64>()
        / pts.len() as f64)
        .sqrt();
    Ok(StepFit {
        alpha_rad_s2: 2.0 * c2,
        points: pts.len(),
        missed_samples: missed,
        span_s: pts.last().map_or(0.0, |p| p.0),
        rms_residual_rad,
    })
}

/// The motor calibration a step implies: the torque produced is `inertia_kg_m2 · alpha`
/// against `test_torque_nm` asked with the starting calibration (`start_direction`,
/// `start_kt_nm_per_a`). Returns (direction, torque constant N·m/A, produced torque N·m), or
/// None when the wheel hardly moved (|produced / asked| ≤ 5 %, or not finite).
pub fn motor_from_step(
    alpha_rad_s2: f64,
    inertia_kg_m2: f64,
    test_torque_nm: f64,
    start_direction: i8,
    start_kt_nm_per_a: f64,
) -> Option<(i8, f64, f64)> {
    let produced_nm = inertia_kg_m2 * alpha_rad_s2;
    let ratio = produced_nm / test_torque_nm;
    if !(ratio.is_finite() && ratio.abs() > 0.05) {
        return None;
    }
    let direction = if ratio < 0.0 {
        -start_direction
    } else {
        start_direction
    };
    Some((direction, start_kt_nm_per_a * ratio.abs(), produced_nm))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The emulated test rig's numbers: J = 0.102 kg·m², 0.3 N·m asked with the nominal
    /// 0.1 N·m/A, a device with 0.08 N·m/A and the motor reversed, 10,000 counts per rev.
    const J: f64 = 0.102;
    const ASKED_NM: f64 = 0.3;
    const TRUE_KT: f64 = 0.08;
    /// 0.3 N·m / 4.8 / 0.1 N·m/A.
    const CMD_MA: i32 = 625;
    const COUNT_RAD: f64 = std::f64::consts::TAU / 10_000.0;

    fn alpha_true() -> f64 {
        // Reversed motor: the wheel turns the other way, with 0.08/0.1 of the torque.
        -(f64::from(CMD_MA) * 1e-3 * TRUE_KT * 4.8) / J
    }

    /// One device sample `k` ms after ENABLE: zero current for the first 4 ms (the first
    /// current command is late), then the step; the angle quantised to encoder counts. The
    /// counter and the clock start just below their wrap, so both wrap during the step.
    fn device_sample(k: u32) -> StepSample {
        let onset_ms = 4;
        let t_s = f64::from(k.saturating_sub(onset_ms)) * 1e-3;
        let theta = 0.3 + 0.5 * alpha_true() * t_s * t_s;
        StepSample {
            sample_seq: (u32::MAX - 40).wrapping_add(k),
            device_time_us: (u32::MAX - 30_000).wrapping_add(k * 1000),
            enabled: true,
            current_ma: if k >= onset_ms { CMD_MA } else { 0 },
            angle_rad: (theta / COUNT_RAD).round() * COUNT_RAD,
        }
    }

    /// What a host polling the newest sample about every 1.3 ms reads, with its receive
    /// times: the link delivers each sample 0.3–1.8 ms after the device took it (jitter), and
    /// once the IO thread stalls for 50 ms (from 50 ms), so the host reads the same stale
    /// sample over and over and then jumps to a fresh one — a host-timestamped fit sees the
    /// wheel stop and leap.
    fn host_reads() -> Vec<(f64, StepSample)> {
        let mut reads = Vec::new();
        let mut lcg = 12_345u64;
        let mut host_ms = 0.5;
        while host_ms < 210.0 {
            lcg = lcg
                .wrapping_mul(6_364_136_223_846_793_005)
                .wrapping_add(1_442_695_040_888_963_407);
            let latency_ms = 0.3 + 1.5 * ((lcg >> 33) as f64 / f64::from(u32::MAX));
            let newest_ms = if (50.0..100.0).contains(&host_ms) {
                49.0 // stalled IO thread: nothing newer published
            } else {
                (host_ms - latency_ms).floor().max(0.0)
            };
            reads.push((host_ms * 1e-3, device_sample(newest_ms as u32)));
            host_ms += 1.3;
        }
        reads
    }

    #[test]
    fn device_time_fit_ignores_a_stalled_and_jittery_host() {
        let reads = host_reads();
        let samples: Vec<StepSample> = reads.iter().map(|r| r.1).collect();
        let fit = fit_torque_step(&samples, (CMD_MA / 2) as u32, 0.02, 20)
            .unwrap_or_else(|e| panic!("{e}"));
        let (dir, kt, _) = motor_from_step(fit.alpha_rad_s2, J, ASKED_NM, 1, 0.1)
            .unwrap_or_else(|| panic!("no motion: {fit:?}"));
        assert_eq!(dir, -1, "{fit:?}");
        assert!((kt - TRUE_KT).abs() < 0.01 * TRUE_KT, "kt {kt}, {fit:?}");
        // The stall's samples were never read: counted, not fatal.
        assert!(fit.missed_samples >= 40, "{fit:?}");
        assert!(fit.points < samples.len(), "repeats count once: {fit:?}");

        // The same reads timed by the host: the test above would fail with host timestamps.
        let host_pts: Vec<(f64, f64)> = reads
            .iter()
            .filter(|r| r.0 >= 0.02 + 0.004)
            .map(|r| (r.0, r.1.angle_rad))
            .collect();
        let (_, _, c2) = fit_quadratic(&host_pts).unwrap_or_else(|e| panic!("{e}"));
        let (_, kt_host, _) = motor_from_step(2.0 * c2, J, ASKED_NM, 1, 0.1)
            .unwrap_or_else(|| panic!("no motion (host fit)"));
        assert!(
            (kt_host - TRUE_KT).abs() > 0.03 * TRUE_KT,
            "host-timed kt {kt_host} should be off by more than 3 %"
        );
    }

    #[test]
    fn step_refusals() {
        let good: Vec<StepSample> = (0..150).map(device_sample).collect();
        let onset = (CMD_MA / 2) as u32;
        assert!(fit_torque_step(&good, onset, 0.02, 20).is_ok());
        // No current ever.
        let dead: Vec<StepSample> = good
            .iter()
            .map(|s| StepSample {
                current_ma: 3,
                ..*s
            })
            .collect();
        assert_eq!(
            fit_torque_step(&dead, onset, 0.02, 20),
            Err(StepError::NoCurrent { onset_ma: onset })
        );
        // A watchdog trip 80 ms in: disabled, no current.
        let mut tripped = good.clone();
        for s in &mut tripped[84..] {
            s.enabled = false;
            s.current_ma = 0;
        }
        assert!(matches!(
            fit_torque_step(&tripped, onset, 0.02, 20),
            Err(StepError::Interrupted { enabled: false, t_s, .. }) if (t_s - 0.08).abs() < 1e-9
        ));
        // A device reset: the counter starts again.
        let mut reset = good.clone();
        reset[100].sample_seq = 1;
        assert_eq!(
            fit_torque_step(&reset, onset, 0.02, 20),
            Err(StepError::Backwards(1))
        );
        // Too short a step.
        assert!(matches!(
            fit_torque_step(&good[..30], onset, 0.02, 20),
            Err(StepError::Fit(FitError::TooFewPoints { got: 6, need: 20 }))
        ));
        // Hardly any motion → no calibration.
        assert_eq!(motor_from_step(0.01, J, ASKED_NM, 1, 0.1), None);
        assert_eq!(motor_from_step(f64::NAN, J, ASKED_NM, 1, 0.1), None);
    }
}
