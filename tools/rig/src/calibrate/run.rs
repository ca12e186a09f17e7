//! `hsc-calibrate`: the CLI. `rig` runs the guided steps against the device; `grip-fit` fits
//! the grip-force → K_H line from recorded pairs; `nominal` writes the nominal rig. Each writes
//! the calibration file the hardware driver loads (starting from `--from`, or the nominal rig).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::Duration;

use anyhow::Context;
use clap::{Parser, Subcommand};
use hsc_drivers::hardware::{HardwareCalibration, HardwareConfig, HardwareSet};

use super::fit::fit_grip;
use super::steps;
use hsc_cli::{EXIT_CODES_HELP, InvalidInput, Verbosity};

/// Calibrates the rig and writes the hardware driver's calibration file.
#[derive(Debug, Parser)]
#[command(name = "hsc-calibrate", version, after_help = EXIT_CODES_HELP)]
pub struct Args {
    /// Which calibration to run.
    #[command(subcommand)]
    pub command: Cmd,
    /// `-v`/`-q` → tracing level.
    #[command(flatten)]
    pub verbosity: Verbosity,
}

/// The subcommands (their `--help` text is on each variant).
#[derive(Debug, Subcommand)]
pub enum Cmd {
    /// Guided steps: encoder zero and direction, motor direction and torque constant, grip ADC
    /// zero and scale. Against the device (`--device`; stop hscd first, the port is exclusive)
    /// or, for the encoder and grip steps, against a running hscd (`--lcm-url`).
    Rig {
        /// Serial device of the bridge (or the emulator's --link).
        #[arg(long, conflicts_with = "lcm_url")]
        device: Option<PathBuf>,
        /// Bus of a running hscd on the hardware set: read its HSC_WHEEL_STATE instead of the
        /// device (needs --from: the calibration hscd runs with).
        #[arg(long)]
        lcm_url: Option<String>,
        /// Baud rate of the serial link.
        #[arg(long, default_value_t = 921_600)]
        baud: u32,
        /// Calibration to start from (default: the nominal rig).
        #[arg(long)]
        from: Option<PathBuf>,
        /// Where to write the result.
        #[arg(long)]
        out: PathBuf,
        /// Steps to run, in order.
        #[arg(long, value_delimiter = ',', default_value = "encoder,motor,grip")]
        steps: Vec<Step>,
        /// Wheel-side inertia J_SW + J_H + J_A for the torque step, kg·m².
        #[arg(long, default_value_t = 0.102)]
        inertia_kg_m2: f64,
        /// Wheel torque of the test step (with the starting calibration), N·m.
        #[arg(long, default_value_t = 0.3)]
        test_torque_nm: f64,
        /// Reference force for the grip step, N.
        #[arg(long, default_value_t = 50.0)]
        reference_n: f64,
    },
    /// Fits K_H = k0 + k1·F to recorded pairs (CSV `force_n,k_h_nm_per_rad`, header optional),
    /// shows the residuals, and stores the line; refuses too few points or a non-monotone fit.
    GripFit {
        /// CSV of `force_n,k_h_nm_per_rad` pairs.
        #[arg(long)]
        pairs: PathBuf,
        /// Calibration to start from (default: the nominal rig); only its grip line changes.
        #[arg(long)]
        from: Option<PathBuf>,
        /// Where to write the result.
        #[arg(long)]
        out: PathBuf,
        /// Fewest points accepted.
        #[arg(long, default_value_t = 5)]
        min_points: usize,
        /// How far K_H may dip as the force grows (measurement noise), N·m/rad.
        #[arg(long, default_value_t = 0.05)]
        monotone_tolerance: f64,
    },
    /// Writes the nominal rig's calibration (the data-sheet values the emulator's default truth
    /// also uses): a starting point for `rig --from`, and what hscd needs to run the hardware
    /// set against `hsc-bridge-emu` out of the box.
    Nominal {
        /// Where to write it.
        #[arg(long)]
        out: PathBuf,
    },
}

/// One guided step of `rig --steps`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, clap::ValueEnum)]
pub enum Step {
    /// Encoder zero and direction.
    Encoder,
    /// Motor direction and torque constant (a torque step; device only).
    Motor,
    /// Grip ADC zero and scale.
    Grip,
}

fn start_from(from: Option<&Path>) -> anyhow::Result<HardwareCalibration> {
    match from {
        Some(p) => HardwareCalibration::load(p).map_err(|e| InvalidInput(e.to_string()).into()),
        None => Ok(HardwareCalibration::nominal()),
    }
}

/// Reads `force_n,k_h_nm_per_rad` pairs; a first line that does not parse is a header.
pub fn read_pairs(path: &Path) -> anyhow::Result<Vec<(f64, f64)>> {
    let text =
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
    let mut pairs = Vec::new();
    for (i, line) in text.lines().enumerate() {
        let line = line.trim();
        if line.is_empty() || line.starts_with('#') {
            continue;
        }
        let parsed: Option<(f64, f64)> = line
            .split_once(',')
            .and_then(|(a, b)| Some((a.trim().parse().ok()?, b.trim().parse().ok()?)));
        match parsed {
            Some(p) => pairs.push(p),
            None if i == 0 => {} // header
            None => {
                return Err(InvalidInput(format!(
                    "{}:{}:1: expected `force_n,k_h_nm_per_rad`, got `{line}`",
                    path.display(),
                    i + 1
                ))
                .into());
            }
        }
    }
    Ok(pairs)
}

/// Run the chosen subcommand and write its calibration file; results and prompts go to
/// stdout.
pub fn run(args: Args) -> anyhow::Result<()> {
    let mut out = std::io::stdout().lock();
    match args.command {
        Cmd::Nominal { out: file } => {
            HardwareCalibration::nominal().save(&file)?;
            writeln!(out, "wrote {}", file.display())?;
        }
        Cmd::GripFit {
            pairs,
            from,
            out: file,
            min_points,
            monotone_tolerance,
        } => {
            let mut cal = start_from(from.as_deref())?;
            let pts = read_pairs(&pairs)?;
            let (line, fit) = fit_grip(&pts, min_points, monotone_tolerance)
                .map_err(|e| InvalidInput(format!("{}: fit refused: {e}", pairs.display())))?;
            writeln!(out, "force_n,k_h_nm_per_rad,fitted,residual")?;
            for (p, r) in pts.iter().zip(&fit.residuals) {
                writeln!(out, "{},{},{:.6},{:+.6}", p.0, p.1, p.1 - r, r)?;
            }
            writeln!(
                out,
                "K_H = {:.6} + {:.6} F (N·m/rad, F in N); rms residual {:.6} N·m/rad over {} points",
                line.k0_nm_per_rad,
                line.k1_nm_per_rad_per_n,
                fit.rms_residual,
                pts.len()
            )?;
            cal.grip_k_h = Some(line);
            cal.save(&file)?;
            writeln!(out, "wrote {}", file.display())?;
        }
        Cmd::Rig {
            device,
            lcm_url,
            baud,
            from,
            out: file,
            steps: which,
            inertia_kg_m2,
            test_torque_nm,
            reference_n,
        } => {
            let mut cal = start_from(from.as_deref())?;
            let mut input = std::io::stdin().lock();
            if let Some(url) = lcm_url {
                // Against a running hscd: encoder and grip only (torque is the daemon's).
                if from.is_none() {
                    return Err(InvalidInput(
                        "--lcm-url needs --from: the calibration hscd runs with".into(),
                    )
                    .into());
                }
                if which.contains(&Step::Motor) {
                    return Err(InvalidInput(
                        "the motor step drives the motor itself: stop hscd and use --device".into(),
                    )
                    .into());
                }
                let mut src = super::bus::BusSource::new(&url, cal)?;
                src.wait_ready(Duration::from_secs(5))?;
                for s in which {
                    match s {
                        Step::Encoder => steps::encoder(&mut src, &mut cal, &mut input, &mut out)?,
                        Step::Grip => {
                            steps::grip_adc(&mut src, &mut cal, reference_n, &mut input, &mut out)?
                        }
                        Step::Motor => {}
                    }
                }
            } else {
                let device = device.ok_or_else(|| {
                    InvalidInput("give --device (the bridge) or --lcm-url (a running hscd)".into())
                })?;
                let mut hc = HardwareConfig::new(&device, cal);
                hc.baud = baud;
                // Not a control loop: the device's watchdog (100 ms) guards the motor, and the
                // host may miss the loop's 50 ms sample timeout on a loaded desktop (or a test
                // machine), which would only interrupt the torque step.
                hc.watchdog_ms = 100;
                hc.link.sample_timeout_us = 250_000;
                let mut set = HardwareSet::start(hc).context("starting the bridge")?;
                set.wait_ready(Duration::from_secs(5))
                    .with_context(|| format!("bridge on {}", device.display()))?;
                steps::check_set(&set)?;
                for s in which {
                    match s {
                        Step::Encoder => steps::encoder(&mut set, &mut cal, &mut input, &mut out)?,
                        Step::Motor => steps::motor(
                            &mut set,
                            &mut cal,
                            inertia_kg_m2,
                            test_torque_nm,
                            &mut input,
                            &mut out,
                        )?,
                        Step::Grip => {
                            steps::grip_adc(&mut set, &mut cal, reference_n, &mut input, &mut out)?
                        }
                    }
                }
            }
            cal.save(&file)?;
            writeln!(out, "wrote {}", file.display())?;
        }
    }
    Ok(())
}
