//! The guided steps against the device (the rig's bridge or `hsc-bridge-emu`), through the
//! hardware driver set. Each step prints a `STEP name: what to do` line, waits for a line on
//! the input (Enter), records, and returns what it found; `run.rs` writes the file.

use std::io::{BufRead, Write};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use hsc_drivers::hardware::{HardwareCalibration, HardwareSet};
use hsc_drivers::{DriverSet, Motor};

use super::fit::fit_quadratic;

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

/// Motor direction and torque constant: hands off, a short torque step; the wheel's angular
/// acceleration α (quadratic fit) gives the torque J·α actually produced.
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
    let angle = |set: &HardwareSet| -> anyhow::Result<f64> {
        let (raw, ..) = set.raw().context("no sample")?;
        Ok(start.angle_rad(raw))
    };
    set.motor().enable().context("enabling the motor")?;
    let t0 = Instant::now();
    let mut pts = Vec::new();
    let step = Duration::from_millis(150);
    let result = (|| -> anyhow::Result<()> {
        while t0.elapsed() < step {
            set.motor()
                .set_torque_nm(test_torque_nm)
                .context("motor command")?;
            pts.push((t0.elapsed().as_secs_f64(), angle(set)?));
            std::thread::sleep(Duration::from_millis(1));
        }
        Ok(())
    })();
    let _ = set.motor().set_torque_nm(0.0);
    let _ = set.motor().disable();
    result?;
    // Skip the first 20 ms: current rise and the link's latency.
    let window: Vec<(f64, f64)> = pts.into_iter().filter(|p| p.0 >= 0.02).collect();
    let (_, _, c2) = fit_quadratic(&window).context("fitting the torque step")?;
    let alpha = 2.0 * c2;
    let produced_nm = inertia_kg_m2 * alpha;
    let ratio = produced_nm / test_torque_nm;
    if !(ratio.is_finite() && ratio.abs() > 0.05) {
        bail!("the wheel hardly moved (alpha {alpha:.3} rad/s²): is the amplifier powered?");
    }
    if ratio < 0.0 {
        cal.motor.direction = -start.motor.direction;
    }
    cal.motor.torque_constant_nm_per_a = start.motor.torque_constant_nm_per_a * ratio.abs();
    writeln!(
        out,
        "motor: asked {test_torque_nm} N·m, got {produced_nm:.4} N·m (alpha {alpha:.3} rad/s², J {inertia_kg_m2}); direction {:+}, torque constant {:.4} N·m/A",
        cal.motor.direction, cal.motor.torque_constant_nm_per_a
    )?;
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
