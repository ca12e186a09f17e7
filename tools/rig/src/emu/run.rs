//! `hsc-bridge-emu`: the device loop on a pseudo-terminal. One thread: wait (ppoll, µs
//! deadlines) for host bytes or the next sample time, hand frames to the [`Device`], step it,
//! send its messages through the fault injector.

use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Instant;

use anyhow::Context;
use clap::Parser;
use hsc_drivers::hardware::frame::{self, Deframer};
use hsc_drivers::hardware::{DeviceMsg, HardwareCalibration};
use hsc_drivers::{SimConfig, SimRig};

use super::device::{Device, Note};
use super::faults::{LinkFaultKind, ScheduledLinkFault, active};
use super::pty::{Pty, relink};
use hsc_cli::{EXIT_CODES_HELP, InvalidInput, Verbosity};

/// Plays the rig's microcontroller on a pseudo-terminal (drivers/PROTOCOL.md), with the
/// simulated wheel plant and human behind it and the device-side watchdog.
#[derive(Debug, Parser)]
#[command(name = "hsc-bridge-emu", version, after_help = EXIT_CODES_HELP)]
pub struct Args {
    /// Write the pty's slave path here (rewritten after each emulated replug).
    #[arg(long)]
    pub path_file: Option<PathBuf>,
    /// Keep a symlink here pointing at the current slave (point the host driver at it).
    #[arg(long)]
    pub link: Option<PathBuf>,
    /// The device's physical truth as a calibration file (default: the nominal rig).
    #[arg(long)]
    pub truth: Option<PathBuf>,
    /// SimConfig TOML for the plant and human (drivers/README.md).
    #[arg(long)]
    pub sim_config: Option<PathBuf>,
    /// Drive the simulated human from a paper run (name, or paper-coop / paper-noncoop),
    /// starting at the first ENABLE.
    #[arg(long)]
    pub scenario: Option<String>,
    /// Link fault: KIND@START_S[+DURATION_S], KIND = drop | crc | stall | unplug; seconds from
    /// the first ENABLE. Repeatable.
    #[arg(long = "fault")]
    pub faults: Vec<ScheduledLinkFault>,
    /// Protocol version the device claims (to test the host's refusal).
    #[arg(long, default_value_t = hsc_drivers::hardware::PROTOCOL_VERSION)]
    pub protocol_version: u16,
    /// CSV trace: one line per sample period (t_s, enabled, setpoint_ma, wheel_torque_nm,
    /// angle_rad, latched, note).
    #[arg(long)]
    pub trace: Option<PathBuf>,
    /// Read hand commands from stdin, one a line: `hand ANGLE_RAD [K_NM_PER_RAD [B_NMS_PER_RAD]]`
    /// (the simulated hand holds the wheel there; default a firm 20 N·m/rad, 2 N·m·s/rad) and
    /// `release` (hands off). For guided calibration (`hsc-calibrate rig`).
    #[arg(long)]
    pub stdin_commands: bool,
    /// Stop after this many seconds (default: until SIGINT/SIGTERM).
    #[arg(long)]
    pub duration: Option<f64>,
    /// `-v`/`-q` → tracing level.
    #[command(flatten)]
    pub verbosity: Verbosity,
}

fn load<T: serde::de::DeserializeOwned>(p: &PathBuf) -> anyhow::Result<T> {
    let text = std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
    toml::from_str(&text).map_err(|e| InvalidInput(format!("{}: {e}", p.display())).into())
}

struct Emu {
    args: Args,
    dev: Device,
    pty: Option<Pty>,
    deframer: Deframer,
    start: Instant,
    trace: Option<std::io::BufWriter<std::fs::File>>,
    out: Vec<u8>,
    msgs: Vec<DeviceMsg>,
    hand: Option<std::sync::mpsc::Receiver<String>>,
}

/// A stdin hand command the emulator cannot use (logged, then ignored).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum HandCommandError {
    /// A word that should be a finite number (the word).
    #[error("`{0}` is not a number")]
    NotANumber(String),
    /// K or B below 0.
    #[error("impedance must be >= 0")]
    NegativeImpedance,
    /// Neither `hand` with 1–3 numbers nor a bare `release` (the line).
    #[error("`{0}`: expected `hand ANGLE [K [B]]` or `release`")]
    Syntax(String),
}

/// A stdin hand command: (angle, impedance), or an error for the log.
pub fn parse_hand(line: &str) -> Result<(f64, hsc_control::Impedance), HandCommandError> {
    let w: Vec<&str> = line.split_whitespace().collect();
    let num = |i: usize, default: f64| -> Result<f64, HandCommandError> {
        w.get(i).map_or(Ok(default), |t| {
            t.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite())
                .ok_or_else(|| HandCommandError::NotANumber((*t).to_string()))
        })
    };
    match w.first().copied() {
        Some("release") if w.len() == 1 => Ok((0.0, hsc_control::Impedance::new(0.0, 0.0))),
        Some("hand") if (2..=4).contains(&w.len()) => {
            let (a, k, b) = (num(1, 0.0)?, num(2, 20.0)?, num(3, 2.0)?);
            if k < 0.0 || b < 0.0 {
                return Err(HandCommandError::NegativeImpedance);
            }
            Ok((a, hsc_control::Impedance::new(b, k)))
        }
        _ => Err(HandCommandError::Syntax(line.to_string())),
    }
}

/// Runs the emulator until the duration or a signal.
pub fn run(args: Args) -> anyhow::Result<()> {
    let truth = match &args.truth {
        Some(p) => HardwareCalibration::load(p).map_err(|e| InvalidInput(e.to_string()))?,
        None => HardwareCalibration::nominal(),
    };
    let sim: SimConfig = match &args.sim_config {
        Some(p) => load(p)?,
        None => SimConfig::default(),
    };
    let rig = SimRig::new(&sim).map_err(|e| InvalidInput(format!("sim config: {e}")))?;
    let scenario = match &args.scenario {
        Some(name) => {
            // The paper's run names and hscd's `--sim-scenario` aliases.
            Some(
                hsc_control::paper_run_or_alias(name)
                    .ok_or_else(|| InvalidInput(format!("unknown scenario `{name}`")))?,
            )
        }
        None => None,
    };
    let mut dev = Device::new(truth, rig, scenario);
    dev.protocol_version = args.protocol_version;
    let trace = match &args.trace {
        Some(p) => {
            let mut w = std::io::BufWriter::new(
                std::fs::File::create(p).with_context(|| format!("creating {}", p.display()))?,
            );
            writeln!(
                w,
                "t_s,enabled,setpoint_ma,wheel_torque_nm,angle_rad,latched,note"
            )?;
            Some(w)
        }
        None => None,
    };
    let stop = Arc::new(AtomicBool::new(false));
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(sig, stop.clone()).context("signal handlers")?;
    }
    let mut emu = Emu {
        args,
        dev,
        pty: None,
        deframer: Deframer::new(),
        start: Instant::now(),
        trace,
        out: Vec::with_capacity(256),
        msgs: Vec::with_capacity(4),
        hand: None,
    };
    if emu.args.stdin_commands {
        let (tx, rx) = std::sync::mpsc::channel();
        std::thread::spawn(move || {
            for line in std::io::stdin().lines().map_while(Result::ok) {
                if tx.send(line).is_err() {
                    break;
                }
            }
        });
        emu.hand = Some(rx);
    }
    emu.plug()?;
    emu.main_loop(&stop)?;
    if let Some(t) = emu.trace.as_mut() {
        t.flush()?;
    }
    Ok(())
}

impl Emu {
    fn now_us(&self) -> u64 {
        u64::try_from(self.start.elapsed().as_micros()).unwrap_or(u64::MAX)
    }

    /// Fault-schedule time: seconds since the first ENABLE (or since start).
    fn fault_t_s(&self, now_us: u64) -> f64 {
        now_us.saturating_sub(self.dev.first_enable_us().unwrap_or(0)) as f64 * 1e-6
    }

    fn plug(&mut self) -> anyhow::Result<()> {
        let pty = Pty::open().context("opening a pseudo-terminal")?;
        if let Some(l) = &self.args.link {
            relink(l, &pty.slave_path).with_context(|| format!("linking {}", l.display()))?;
        }
        if let Some(p) = &self.args.path_file {
            let tmp = p.with_extension("tmp");
            std::fs::write(&tmp, format!("{}\n", pty.slave_path.display()))?;
            std::fs::rename(&tmp, p)?;
        }
        println!("{}", pty.slave_path.display());
        std::io::stdout().flush()?;
        tracing::info!(path = %pty.slave_path.display(), "device plugged in");
        self.pty = Some(pty);
        self.deframer = Deframer::new();
        Ok(())
    }

    fn unplug(&mut self) {
        self.pty = None;
        self.dev.reset_link();
        tracing::info!("device unplugged");
    }

    fn main_loop(&mut self, stop: &AtomicBool) -> anyhow::Result<()> {
        let mut next_us = self.now_us();
        while !stop.load(Ordering::Acquire) {
            let now = self.now_us();
            if self.args.duration.is_some_and(|d| now as f64 * 1e-6 >= d) {
                break;
            }
            let t = self.fault_t_s(now);
            let unplugged = active(&self.args.faults, t, LinkFaultKind::Unplug);
            match (unplugged, self.pty.is_some()) {
                (true, true) => self.unplug(),
                (false, false) => self.plug()?,
                _ => {}
            }
            self.hand_commands();
            let stalled = active(&self.args.faults, t, LinkFaultKind::Stall);
            if now >= next_us {
                next_us += u64::from(self.dev.sample_period_us());
                if next_us < now {
                    next_us = now; // fell behind (machine busy): do not burst
                }
                self.step(now, t, stalled);
                continue;
            }
            self.wait(next_us - now, stalled);
        }
        Ok(())
    }

    fn hand_commands(&mut self) {
        let Some(rx) = &self.hand else { return };
        while let Ok(line) = rx.try_recv() {
            let applied = match parse_hand(&line) {
                Ok((a, z)) => self.dev.set_hand(a, z).map_err(anyhow::Error::from),
                Err(e) => Err(e.into()),
            };
            match applied {
                Ok(()) => tracing::info!(command = %line, "hand"),
                Err(e) => tracing::warn!("stdin: {e}"),
            }
        }
    }

    fn step(&mut self, now: u64, t: f64, stalled: bool) {
        self.msgs.clear();
        let note = self.dev.step(now, &mut self.msgs);
        if let Some(Note::WatchdogTrip) = note {
            tracing::warn!("device watchdog: torque off");
        }
        if !stalled {
            let msgs = std::mem::take(&mut self.msgs);
            for m in &msgs {
                self.send(m, t);
            }
            self.msgs = msgs;
        }
        if let Some(w) = self.trace.as_mut() {
            let _ = writeln!(
                w,
                "{:.6},{},{},{:.6},{:.6},{},{}",
                now as f64 * 1e-6,
                u8::from(self.dev.is_enabled()),
                self.dev.setpoint_ma(),
                self.dev.wheel_torque_nm(),
                self.dev.rig().wheel_state().angle_rad,
                self.dev.latched(),
                if note.is_some() { "watchdog" } else { "" }
            );
        }
    }

    fn send(&mut self, m: &DeviceMsg, t: f64) {
        let Some(pty) = &self.pty else { return };
        if active(&self.args.faults, t, LinkFaultKind::Drop) {
            return;
        }
        self.out.clear();
        frame::encode_device(m, &mut self.out);
        if active(&self.args.faults, t, LinkFaultKind::Crc) && self.out.len() > 2 {
            // Flip a bit of the last payload/CRC byte before the delimiter, then re-check it
            // is not 0x00 (that would change the framing rather than the CRC).
            let i = self.out.len() - 2;
            self.out[i] ^= 0x01;
            if self.out[i] == 0 {
                self.out[i] = 0x02;
            }
        }
        pty.write(&self.out);
    }

    fn wait(&mut self, timeout_us: u64, stalled: bool) {
        let Some(pty) = &self.pty else {
            std::thread::sleep(std::time::Duration::from_micros(timeout_us.min(1000)));
            return;
        };
        use std::os::fd::AsRawFd;
        let mut fds = [libc::pollfd {
            fd: pty.master.as_raw_fd(),
            events: if stalled { 0 } else { libc::POLLIN },
            revents: 0,
        }];
        let ts = libc::timespec {
            tv_sec: (timeout_us / 1_000_000) as libc::time_t,
            tv_nsec: ((timeout_us % 1_000_000) * 1000) as libc::c_long,
        };
        // SAFETY: one live pollfd, a live timespec, no signal mask change.
        let r = unsafe { libc::ppoll(fds.as_mut_ptr(), 1, &ts, std::ptr::null()) };
        if r <= 0 || stalled || fds[0].revents & libc::POLLIN == 0 {
            if r > 0 && !stalled && fds[0].revents & libc::POLLHUP != 0 {
                // No host attached (slave closed by the host): do not spin on the hang-up.
                std::thread::sleep(std::time::Duration::from_micros(timeout_us.min(1000)));
            }
            return;
        }
        let mut buf = [0u8; 1024];
        let n = match pty.read(&mut buf) {
            Ok(n) => n,
            Err(_) => return,
        };
        let now = self.now_us();
        let mut got = Vec::new();
        self.deframer.push_host(&buf[..n], |r| got.push(r));
        let t = self.fault_t_s(now);
        for r in got {
            match r {
                Ok(msg) => {
                    if let Some(reply) = self.dev.on_host(msg, now) {
                        self.send(&reply, t);
                    }
                }
                Err(_) => self.dev.bad_frame(),
            }
        }
    }
}
