//! The guided steps against the device (the rig's bridge or `hsc-bridge-emu`), through the
//! hardware driver set. Each step prints a `STEP name: what to do` line, waits for a line on
//! the input (Enter), records, and returns what it found; `run.rs` writes the file.

use std::io::{BufRead, Write};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use hsc_drivers::hardware::message::sample_flags;
use hsc_drivers::hardware::{HardwareCalibration, HardwareSet, HwError};
use hsc_drivers::{DriverSet, Motor};

use super::step_fit::{StepError, StepSample, fit_torque_step, motor_from_step};

/// Prompts and waits for Enter.
pub fn prompt(
    input: &mut impl BufRead,
    out: &mut impl Write,
    step: &str,
    what: &str,
) -> anyhow::Result<()> {
    writeln!(out, "STEP {step}: {what} — press Enter when done")?;
    out.flush()?;
    let mut line = String::new();
    if input.read_line(&mut line)? == 0 {
        bail!("input closed before step `{step}` was confirmed");
    }
    Ok(())
}

/// Where the encoder and grip steps read raw values from: the device itself, or a running
/// hscd's HSC_WHEEL_STATE (see `bus.rs`).
pub trait RawSource {
    /// Mean raw encoder count and mean raw grip ADC over `dur`.
    fn average(&mut self, dur: Duration) -> anyhow::Result<(f64, f64)>;
}

impl RawSource for HardwareSet {
    fn average(&mut self, dur: Duration) -> anyhow::Result<(f64, f64)> {
        let t0 = Instant::now();
        let (mut c, mut g, mut n) = (0.0, 0.0, 0usize);
        while t0.elapsed() < dur {
            let (raw, adc, ..) = self.raw().context("no sample from the device")?;
            c += raw as f64;
            g += f64::from(adc);
            n += 1;
            std::thread::sleep(Duration::from_millis(1));
        }
        if n == 0 {
            bail!("no samples recorded");
        }
        Ok((c / n as f64, g / n as f64))
    }
}

/// Encoder zero and direction: the wheel straight, then turned counter-clockwise (positive).
pub fn encoder(
    set: &mut impl RawSource,
    cal: &mut HardwareCalibration,
    input: &mut impl BufRead,
    out: &mut impl Write,
) -> anyhow::Result<()> {
    prompt(input, out, "encoder-zero", "hold the wheel straight ahead")?;
    let (zero, _) = set.average(Duration::from_millis(300))?;
    prompt(
        input,
        out,
        "encoder-direction",
        "turn the wheel about a quarter turn counter-clockwise (to the left) and hold it",
    )?;
    let (turned, _) = set.average(Duration::from_millis(300))?;
    let delta = turned - zero;
    let quarter = f64::from(cal.encoder.counts_per_rev) / 4.0;
    if delta.abs() < quarter / 4.0 {
        bail!(
            "the wheel moved only {delta:.0} counts (a quarter turn is {quarter:.0}): repeat the step"
        );
    }
    cal.encoder.zero_count = zero.round() as i64;
    cal.encoder.direction = if delta > 0.0 { 1 } else { -1 };
    writeln!(
        out,
        "encoder: zero at raw count {}, direction {:+}, the turn was {:.1} degrees",
        cal.encoder.zero_count,
        cal.encoder.direction,
        delta.abs() / f64::from(cal.encoder.counts_per_rev) * 360.0
    )?;
    Ok(())
}

/// The step: current flowing for this long by the device's clock (the fit skips the first
/// [`STEP_SKIP_S`] of it). 250 ms, not the 150 ms of old: at 0.24 N·m on 0.102 kg·m² the
/// wheel turns only ~75 counts in 150 ms, and encoder quantisation alone put a 150 ms fit
/// beyond 3 % in 0.17 % of simulated runs, 0.2 % at 200 ms when a 50 ms host stall takes out
/// a block of samples; at 250 ms none of 5,000 such runs was beyond 2.7 % (the wheel turns
/// 4°). The price is a bias from viscous damping B of about −B·t̄/J (t̄ the window's mean
/// time: −1.3 % on the emulated rig), which a longer step would grow.
pub const STEP_S: f64 = 0.25;
/// The current's rise and the amplifier's settling, left out of the fit, s.
pub const STEP_SKIP_S: f64 = 0.02;
/// Fewest distinct samples in the fitted window (of about 230 at 1 kHz).
pub const STEP_MIN_POINTS: usize = 40;
/// How long the host waits for the device to show the step, s (a missing amplifier).
const STEP_GUARD_S: f64 = 2.0;
/// Runs of the step before an interruption (a link fault, the device watchdog after a host
/// stall) is the answer: a loaded host misses a sample timeout now and then.
pub const STEP_ATTEMPTS: u32 = 3;

/// Motor direction and torque constant: hands off, a short torque step; the wheel's angular
/// acceleration α gives the torque J·α actually produced. The samples are timed by the
/// device's clock (`step_fit`), so a host that stalls mid-step loses points, not accuracy;
/// one that stalls past the device watchdog (100 ms here) cuts the current, and the fit
/// refuses the interrupted step. An interrupted step (that, or a link fault) is repeated, up
/// to [`STEP_ATTEMPTS`] runs in all, saying so.
pub fn motor(
    set: &mut HardwareSet,
    cal: &mut HardwareCalibration,
    inertia_kg_m2: f64,
    test_torque_nm: f64,
    input: &mut impl BufRead,
    out: &mut impl Write,
) -> anyhow::Result<()> {
    prompt(
        input,
        out,
        "motor",
        "let go of the wheel (hands off, nothing in its way)",
    )?;
    // The driver converts with the calibration as it stands (the starting values).
    let start = *cal;
    // The step has begun when the device measures half the commanded current.
    let onset_ma = (start.current_ma(test_torque_nm).unsigned_abs() / 2).max(1);
    let mut attempt = 1;
    let fit = loop {
        let why = match step_once(set, &start, test_torque_nm, onset_ma) {
            Ok(samples) => {
                match fit_torque_step(&samples, onset_ma, STEP_SKIP_S, STEP_MIN_POINTS) {
                    Ok(fit) => break fit,
                    Err(e @ StepError::Interrupted { .. }) => e.to_string(),
                    Err(e) => return Err(anyhow::Error::from(e).context("fitting the torque step")),
                }
            }
            Err(StepAbort::Link(e)) => e.to_string(),
            Err(StepAbort::Fatal(e)) => return Err(e),
        };
        if attempt == STEP_ATTEMPTS {
            bail!("the torque step was interrupted {STEP_ATTEMPTS} times, last: {why}");
        }
        attempt += 1;
        writeln!(
            out,
            "motor: the step was interrupted ({why}); repeating it (attempt {attempt} of {STEP_ATTEMPTS})"
        )?;
        out.flush()?;
        wait_link_healthy(set, Duration::from_secs(2))?;
    };
    let alpha = fit.alpha_rad_s2;
    let (direction, kt, produced_nm) = motor_from_step(
        alpha,
        inertia_kg_m2,
        test_torque_nm,
        start.motor.direction,
        start.motor.torque_constant_nm_per_a,
    )
    .with_context(|| {
        format!("the wheel hardly moved (alpha {alpha:.3} rad/s²): is the amplifier powered?")
    })?;
    cal.motor.direction = direction;
    cal.motor.torque_constant_nm_per_a = kt;
    writeln!(
        out,
        "motor: asked {test_torque_nm} N·m, got {produced_nm:.4} N·m (alpha {alpha:.3} rad/s², J {inertia_kg_m2}); direction {:+}, torque constant {:.4} N·m/A",
        cal.motor.direction, cal.motor.torque_constant_nm_per_a
    )?;
    writeln!(
        out,
        "motor: fitted {} device samples over {:.3} s of device time ({} missed), rms residual {:.2e} rad",
        fit.points, fit.span_s, fit.missed_samples, fit.rms_residual_rad
    )?;
    Ok(())
}

/// Why one run of the torque step stopped short.
enum StepAbort {
    /// A link fault or a full command queue: transient, the step is repeated.
    Link(HwError),
    /// Anything else (no sample at all, no current within the guard time).
    Fatal(anyhow::Error),
}

/// One torque step: ENABLE, the test torque every millisecond until the device's clock shows
/// [`STEP_S`] of current (see [`fit_torque_step`] for the onset), then zero torque and
/// DISABLE whatever happened. Returns every sample read, repeats included.
fn step_once(
    set: &mut HardwareSet,
    start: &HardwareCalibration,
    test_torque_nm: f64,
    onset_ma: u32,
) -> Result<Vec<StepSample>, StepAbort> {
    let step_us = (STEP_S * 1e6) as u32;
    set.motor().enable().map_err(StepAbort::Link)?;
    let guard = Instant::now();
    let mut samples: Vec<StepSample> = Vec::with_capacity(2048);
    let result = (|| -> Result<(), StepAbort> {
        let mut onset_us: Option<u32> = None;
        loop {
            set.motor()
                .set_torque_nm(test_torque_nm)
                .map_err(|e| match e {
                    HwError::Link(_) | HwError::QueueFull => StepAbort::Link(e),
                    other => StepAbort::Fatal(anyhow::Error::from(other).context("motor command")),
                })?;
            let l = set
                .latest_sample()
                .ok_or_else(|| StepAbort::Fatal(anyhow::anyhow!("no sample from the device")))?;
            let s = StepSample {
                sample_seq: l.sample_seq,
                device_time_us: l.device_time_us,
                enabled: l.flags & sample_flags::ENABLED != 0,
                current_ma: l.current_ma,
                angle_rad: start.angle_rad(l.raw_count),
            };
            samples.push(s);
            if onset_us.is_none() && s.enabled && s.current_ma.unsigned_abs() >= onset_ma {
                onset_us = Some(s.device_time_us);
            }
            if onset_us.is_some_and(|t| s.device_time_us.wrapping_sub(t) >= step_us) {
                return Ok(());
            }
            if guard.elapsed().as_secs_f64() > STEP_GUARD_S {
                return Err(StepAbort::Fatal(anyhow::anyhow!(
                    "the device did not show a {STEP_S} s step within {STEP_GUARD_S} s \
                     (current {} mA, onset at {onset_ma} mA): is the amplifier powered?",
                    s.current_ma
                )));
            }
            std::thread::sleep(Duration::from_millis(1));
        }
    })();
    let _ = set.motor().set_torque_nm(0.0);
    let _ = set.motor().disable();
    result.map(|()| samples)
}

/// Waits for the link to recover after an interrupted step (a sample timeout clears with the
/// next sample).
fn wait_link_healthy(set: &HardwareSet, timeout: Duration) -> anyhow::Result<()> {
    let t0 = Instant::now();
    while let Some(f) = set.stats().condition() {
        if t0.elapsed() > timeout {
            bail!("the link did not recover within {timeout:?}: {f}");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
    Ok(())
}

/// Grip ADC line: no grip, then a known reference force.
pub fn grip_adc(
    set: &mut impl RawSource,
    cal: &mut HardwareCalibration,
    reference_n: f64,
    input: &mut impl BufRead,
    out: &mut impl Write,
) -> anyhow::Result<()> {
    prompt(
        input,
        out,
        "grip-zero",
        "take your hands off the grip sensor",
    )?;
    let (_, zero) = set.average(Duration::from_millis(400))?;
    prompt(
        input,
        out,
        "grip-reference",
        &format!("apply the reference force of {reference_n} N to the grip sensor and hold it"),
    )?;
    let (_, loaded) = set.average(Duration::from_millis(400))?;
    let counts = loaded - zero;
    if counts <= 1.0 {
        bail!(
            "the grip ADC rose by only {counts:.1} counts under {reference_n} N: repeat the step"
        );
    }
    cal.grip.adc_zero = zero;
    cal.grip.newtons_per_count = reference_n / counts;
    writeln!(
        out,
        "grip: zero at ADC {zero:.1}, {:.5} N per count",
        cal.grip.newtons_per_count
    )?;
    Ok(())
}

/// Whether the set's name is what the steps expect (a guard against a mixed-up build).
pub fn check_set(set: &HardwareSet) -> anyhow::Result<()> {
    if set.name() != "hardware" {
        bail!("not the hardware driver set");
    }
    Ok(())
}
