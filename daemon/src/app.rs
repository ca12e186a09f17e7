//! Wiring and lifecycle of hscd: build the drivers, controller and loop from the config; on
//! the caller's bus, start the loop thread, the publisher thread and the tokio input tasks (one
//! current-thread runtime); stop when the caller's shutdown flag is set (the `hscd` binary
//! sets it on SIGINT/SIGTERM) or after `--duration`; flush; report.
//!
//! [`run`] takes the bus and the shutdown flag, the way mini-redis's `run(listener, shutdown)`
//! does: the binary opens the bus from the config and installs the signal handlers; a test
//! runs the daemon in its own process on a named `memq://` bus and stops it by setting the flag.
//!
//! Shutdown order: the stop flag (signal) or the tick budget ends the loop, which writes zero
//! torque and disables the motor itself (and its drop guard does so again, also on a panic);
//! the publisher then drains every queue (the last status and events reach the bus) and the
//! journal is flushed; only then does `run` return.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};

use anyhow::{Context, bail};
use hsc_control::{Condition, Controller, Scenario, paper_run_or_alias};
use hsc_drivers::{FaultPlan, SimRig};

use crate::bus::inputs::{InputSubscriptions, WorldOptions};
use crate::bus::publish::{self, PublishCounts, PublisherInfo};
use crate::bus::validate::CommandLimits;
use crate::config::{ClockKind, Config, DriverSet};
use crate::runtime::params::sim_config;
use crate::runtime::{
    LoopCore, LoopParams, LoopSummary, ManualClock, MonotonicClock, Shared, WorldHook,
    controller_config,
};

/// The daemon's version string (status_t.version).
pub fn version() -> String {
    format!("hscd {}", env!("CARGO_PKG_VERSION"))
}

/// The scenario `--sim-scenario NAME` runs, as the daemon runs it: the paper's intents and K_H
/// profile, with the controller, condition and Z_A(0) of the daemon's config (so `hsc-sim` on
/// this scenario computes the Z_A sequence the daemon publishes).
pub fn sim_scenario(name: &str, cfg: &Config) -> Option<Scenario> {
    // A paper run's name or one of `hsc_control::scenario::PAPER_SCENARIO_ALIASES`.
    let mut sc = paper_run_or_alias(name)?;
    sc.controller = controller_config(cfg);
    let c = cfg.controller();
    sc.condition = c.condition;
    sc.z_a0 = match sc.condition {
        Condition::Adaptive => c.z_a_initial,
        Condition::Fixed => c.fixed_z_a,
    };
    Some(sc)
}

/// Everything `run` needs, resolved by the binary from flags and config
/// ([`crate::cli::Cli::options`]); [`Options::validate`] checks the values.
#[derive(Debug, Clone)]
pub struct Options {
    /// The effective config (CLI overrides applied, `lcm.url` resolved).
    pub config: Config,
    /// `--duration`: seconds of loop time, then a clean shutdown; None: until the flag is set.
    pub duration_s: Option<f64>,
    /// `--realtime`: SCHED_FIFO, mlockall, prefaulted stack, 1 ns timer slack (reported).
    pub realtime: bool,
    /// `--sim-scenario`: the paper run the simulated human and the automation intent follow.
    pub scenario: Option<Scenario>,
    /// Faults injected into the simulated set (test-only `--sim-fault`).
    pub faults: FaultPlan,
    /// Replay journal: one JSON line per consumed input with its tick.
    pub journal: Option<PathBuf>,
    /// `--lockstep` with its `--lockstep-timeout` (s, manual clock only): the wall-clock wait
    /// for a covering intent before the loop faults (`runtime::lockstep`); None: no lockstep.
    pub lockstep_timeout_s: Option<f64>,
    /// `--lockstep-hold`: between lockstep trials the loop ticks only on request.
    pub lockstep_hold: bool,
    /// `--epoch-utime` (manual clock): wall-clock µs of loop time 0; None: the wall clock now.
    pub epoch_utime: Option<i64>,
    /// `--rt-cpu`: the loop thread alone on this CPU, every other thread off it.
    pub rt_cpu: Option<usize>,
    /// `--rt-spin-us`: the loop spins this long before each deadline instead of sleeping
    /// (0: sleeps all the way). Needs `rt_cpu`; at most half a period.
    pub rt_spin_us: u32,
}

impl Options {
    /// `config` with every flag at its default: run until the shutdown flag, no scenario, no
    /// lockstep, no real-time setup.
    pub fn new(config: Config) -> Options {
        Options {
            config,
            duration_s: None,
            realtime: false,
            scenario: None,
            faults: FaultPlan::new(),
            journal: None,
            lockstep_timeout_s: None,
            lockstep_hold: false,
            epoch_utime: None,
            rt_cpu: None,
            rt_spin_us: 0,
        }
    }

    /// Every check of the flags' values and of how they combine with the config (the only
    /// place they are checked; [`run`] calls it first). The messages name the flag.
    pub fn validate(&self) -> Result<(), OptionsError> {
        let bad = |m: String| Err(OptionsError(m));
        let manual = self.config.loop_().clock == ClockKind::Manual;
        if let Some(d) = self.duration_s
            && !(d.is_finite() && d > 0.0)
        {
            return bad(format!(
                "--duration must be a positive number of seconds, got {d}"
            ));
        }
        if let Some(t) = self.lockstep_timeout_s {
            if !manual {
                return bad(
                    "--lockstep needs the manual clock (--clock manual or loop.clock = \"manual\")"
                        .to_owned(),
                );
            }
            if !(t.is_finite() && t > 0.0 && t <= 3600.0) {
                return bad(format!(
                    "--lockstep-timeout must be in (0, 3600] seconds, got {t}"
                ));
            }
        } else if self.lockstep_hold {
            return bad("--lockstep-hold needs --lockstep".to_owned());
        }
        if let Some(e) = self.epoch_utime {
            if !manual {
                return bad(
                    "--epoch-utime needs the manual clock: the real-time clock's stamps \
                            are the wall clock"
                        .to_owned(),
                );
            }
            if e < 0 {
                return bad(format!("--epoch-utime must be >= 0, got {e}"));
            }
        }
        check_spin(
            self.rt_spin_us,
            self.rt_cpu,
            self.config.loop_().rate_hz,
            manual,
        )
    }
}

/// A flag value [`Options::validate`] refused (a usage error: the message names the flag).
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("{0}")]
pub struct OptionsError(pub String);

/// What a run produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunReport {
    /// The loop's own figures (ticks, final state, lateness, drops, ...).
    pub summary: LoopSummary,
    /// What the publisher put on the bus.
    pub published: PublishCounts,
    /// A signal (not the duration) ended the run.
    pub signalled: bool,
}

impl RunReport {
    /// The `hscd_summary` object `hscd` prints as its last stdout line (scripts/bench-hscd and
    /// the tests read it).
    pub fn summary_json(&self) -> serde_json::Value {
        let s = &self.summary;
        serde_json::json!({
            "hscd_summary": {
                "ticks": s.ticks,
                "final_state": s.final_state.name(),
                "lateness_p50_us": s.lateness.p50_us,
                "lateness_p99_us": s.lateness.p99_us,
                "lateness_max_us": s.lateness.max_us,
                "overruns": s.overruns,
                "late_ticks": s.late_ticks,
                "max_compute_us": s.max_compute_us,
                "max_mpc_us": s.max_mpc_us,
                "telemetry_dropped": s.telemetry_dropped,
                // Per output, as status_t.*_dropped (their sum is telemetry_dropped).
                "dropped": {
                    "wheel_state": s.dropped.wheel,
                    "authority": s.dropped.authority,
                    "event": s.dropped.events,
                    "status": s.dropped.status,
                    "journal": s.dropped.applied,
                },
                "clip_count": s.clip_count,
                "realtime_flags": s.realtime.flags(),
                "published": {
                    "wheel_state": self.published.wheel,
                    "authority": self.published.authority,
                    "event": self.published.events,
                    "status": self.published.status,
                    "errors": self.published.errors,
                },
                "signalled": self.signalled,
            }
        })
    }
}

/// Runs the daemon to completion on `bus` (the caller opened it, normally from
/// `cfg.lcm().url`); setting `shutdown` stops it cleanly (the loop disables the motor, the
/// publisher drains, the journal is flushed). [`Options::validate`] is checked first.
pub fn run(opts: Options, bus: lcm::Lcm, shutdown: Arc<AtomicBool>) -> anyhow::Result<RunReport> {
    opts.validate()?;
    let cfg = &opts.config;
    // Before any thread exists: every thread spawned from here on inherits "off the loop's
    // CPU"; the loop thread then pins itself to it.
    if let Some(cpu) = opts.rt_cpu {
        crate::runtime::affinity::keep_off(cpu)?;
    }
    match cfg.drivers().set {
        DriverSet::Sim => {
            let rig =
                SimRig::new(&sim_config(cfg, opts.faults.clone())).context("simulated rig")?;
            run_on(opts, rig, Some(WorldHook::sim_rig()), None, bus, shutdown)
        }
        DriverSet::Hardware => {
            let set = open_hardware(cfg)?;
            let link = set.stats();
            let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
            let logger = spawn_link_log(link.clone(), stop.clone());
            let report = run_on(opts, set, None, Some(link.clone()), bus, shutdown);
            stop.store(true, Ordering::Release);
            let _ = logger.map(|h| h.join());
            tracing::info!(link = %link.snapshot(), "bridge link statistics");
            report
        }
    }
}

/// The daemon on a given driver set (the loop is monomorphised over it); `world`: the
/// simulated world behind it (None on hardware); `link`: the hardware bridge's statistics for
/// HSC_STATUS.
fn run_on<S: hsc_drivers::DriverSet + 'static>(
    opts: Options,
    rig: S,
    world: Option<WorldHook<S>>,
    link: Option<hsc_drivers::hardware::LinkStatsHandle>,
    lcm: lcm::Lcm,
    shutdown: Arc<AtomicBool>,
) -> anyhow::Result<RunReport> {
    let cfg = &opts.config;
    let driver = hsc_drivers::DriverSet::name(&rig);
    // For the log only: the caller opened the bus (normally from this URL).
    let url = cfg.lcm().url.clone().unwrap_or_else(|| "-".to_owned());
    let params = LoopParams::from_config(cfg, opts.duration_s);
    let controller =
        Controller::new(controller_config(cfg)).context("controller config rejected")?;

    // Half a second of wheel states buffered, at least.
    let mut shared = Shared::new(usize::try_from(cfg.loop_().rate_hz).unwrap_or(1000) / 2);
    // The caller's flag is the loop's stop flag (hscd: set by SIGINT/SIGTERM).
    shared.stop = shutdown;
    let shared = Arc::new(shared);
    // Lockstep: the world inputs are handed to the loop on the receive thread (`inputs.rs`).
    let lockstep_on = opts.lockstep_timeout_s.is_some() && cfg.loop_().clock == ClockKind::Manual;
    let lockstep_world = lockstep_on.then(|| (shared.clone(), WorldOptions::from_config(cfg)));
    let subs = InputSubscriptions::with_world(&lcm, lockstep_world).context("subscribing")?;

    let journal: Option<Box<dyn std::io::Write + Send>> = match &opts.journal {
        Some(p) => Some(Box::new(std::io::BufWriter::new(
            std::fs::File::create(p).with_context(|| format!("creating {}", p.display()))?,
        ))),
        None => None,
    };

    let manual = cfg.loop_().clock == ClockKind::Manual;
    let epoch_utime = match opts.epoch_utime {
        Some(e) if manual => e,
        _ => lcm::utime_now(),
    };
    let mut core = LoopCore::new(
        cfg,
        params,
        rig,
        controller,
        opts.scenario.clone(),
        shared.clone(),
        epoch_utime,
    );
    core.set_world(world);
    let lockstep = opts
        .lockstep_timeout_s
        .map(std::time::Duration::from_secs_f64);
    core.set_lockstep(lockstep.filter(|_| manual));
    core.set_hold(opts.lockstep_hold);
    let info = PublisherInfo {
        epoch_utime,
        driver,
        version: version(),
        config_hash: format!("{:016x}", cfg.hash()),
        link,
        manual_clock: manual,
    };
    let limits = CommandLimits {
        torque_max_nm: cfg.limits().torque_max_nm,
        z_max: cfg.controller().z_max,
        controller: controller_config(cfg),
    };

    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_time()
        .build()
        .context("tokio runtime")?;
    let published = runtime.block_on(async {
        // Held until the run ends: the lockstep world handlers, if any.
        let _world_handlers = subs.spawn(shared.clone(), limits, WorldOptions::from_config(cfg));
        // The publisher on its own thread: input floods on this runtime cannot starve it.
        let (done_tx, done_rx) = tokio::sync::oneshot::channel::<()>();
        let publisher = {
            let (lcm, shared) = (lcm.clone(), shared.clone());
            std::thread::Builder::new()
                .name("hscd-pub".into())
                .spawn(move || {
                    let counts = publish::run(lcm, shared, info, journal);
                    // The runtime keeps serving the inputs until the publisher has flushed.
                    let _ = done_tx.send(());
                    counts
                })
                .context("spawning the publisher thread")?
        };
        tracing::info!(
            url = %url,
            clock = if manual { "manual" } else { "realtime" },
            scenario = opts.scenario.as_ref().map_or("-", |s| s.name.as_str()),
            "hscd ready"
        );
        let handle = match if manual {
            crate::runtime::spawn(core, ManualClock::new(), opts.realtime, opts.rt_cpu)
        } else {
            crate::runtime::spawn(
                core,
                MonotonicClock::with_spin_ns(u64::from(opts.rt_spin_us) * 1000),
                opts.realtime,
                opts.rt_cpu,
            )
        } {
            Ok(h) => h,
            Err(e) => {
                // No loop will ever mark itself done: let the publisher flush and end.
                shared.loop_done.store(true, Ordering::Release);
                let _ = publisher.join();
                return Err(anyhow::Error::new(e).context("spawning the loop thread"));
            }
        };
        // Err: the thread ended without sending (it panicked); join reports that below.
        let _ = done_rx.await;
        let counts = match publisher.join() {
            Ok(c) => c,
            Err(_) => bail!("the publisher thread panicked"),
        };
        Ok::<_, anyhow::Error>((handle, counts))
    })?;
    let (handle, counts) = published;
    let summary = match handle.join() {
        Ok(s) => s,
        Err(_) => bail!("the control loop panicked (motor disabled by its drop guard)"),
    };
    // Each queue end is used by one thread, so this is 0 unless something misuses the loop's.
    let busy = shared.loop_busy();
    if busy > 0 {
        tracing::warn!(
            busy,
            "the loop found its queue ends held by another thread: those inputs waited a \
             tick, those outputs were dropped (and counted)"
        );
    }
    Ok(RunReport {
        summary,
        published: counts,
        signalled: shared.stop.load(Ordering::Acquire),
    })
}

// --- The hardware driver set (drivers.set = "hardware") ---------------------------------

/// Environment variable naming the rig's calibration file (written by `hsc-calibrate`); it
/// overrides `drivers.hardware.calibration`.
pub const CALIBRATION_ENV: &str = "HSC_CALIBRATION";

/// Logs the bridge's link statistics every 10 s while they change (HSC_STATUS carries them at
/// its own rate; the log keeps a record in hscd's output).
/// `--rt-spin-us`: only with `--rt-cpu` (a spinning SCHED_FIFO thread on a shared CPU starves
/// everything else there), at most half a period (RT throttling and the tick's own work need
/// the rest), and only on the real-time clock (the manual one never sleeps).
fn check_spin(
    spin_us: u32,
    rt_cpu: Option<usize>,
    rate_hz: u32,
    manual: bool,
) -> Result<(), OptionsError> {
    if spin_us == 0 {
        return Ok(());
    }
    if manual {
        return Err(OptionsError(format!(
            "--rt-spin-us {spin_us}: the manual clock never sleeps, so there is nothing to spin"
        )));
    }
    if rt_cpu.is_none() {
        return Err(OptionsError(format!(
            "--rt-spin-us {spin_us} needs --rt-cpu: the loop must have its CPU to itself"
        )));
    }
    let half_period_us = 500_000 / rate_hz.max(1);
    if spin_us > half_period_us {
        return Err(OptionsError(format!(
            "--rt-spin-us {spin_us}: at most half a period ({half_period_us} µs at {rate_hz} Hz)"
        )));
    }
    Ok(())
}

fn spawn_link_log(
    link: hsc_drivers::hardware::LinkStatsHandle,
    stop: Arc<std::sync::atomic::AtomicBool>,
) -> Option<std::thread::JoinHandle<()>> {
    std::thread::Builder::new()
        .name("hscd-link-log".into())
        .spawn(move || {
            let mut last = None;
            let mut waited_ms = 0u32;
            while !stop.load(Ordering::Acquire) {
                std::thread::sleep(std::time::Duration::from_millis(100));
                waited_ms += 100;
                if waited_ms < 10_000 {
                    continue;
                }
                waited_ms = 0;
                let s = link.snapshot();
                if last != Some((s.frames_rx, s.fault_events)) {
                    last = Some((s.frames_rx, s.fault_events));
                    tracing::info!(link = %s, "bridge link");
                }
            }
        })
        .ok()
}

/// Opens the serial bridge from the config and waits (up to 5 s) until the device has
/// answered the handshake, taken its configuration and streams samples, so that the loop's
/// first tick already has a healthy link.
fn open_hardware(cfg: &Config) -> anyhow::Result<hsc_drivers::hardware::HardwareSet> {
    use hsc_drivers::hardware::{HardwareCalibration, HardwareConfig, HardwareSet};
    let env = std::env::var(CALIBRATION_ENV).ok();
    let path = cfg
        .calibration_path(env.as_deref())?
        .context("drivers.hardware.calibration: no calibration file")?;
    let calibration = HardwareCalibration::load(&path)
        .with_context(|| format!("calibration file {}", path.display()))?;
    let hw = &cfg.drivers().hardware;
    let wd = cfg.watchdog();
    if cfg.limits().torque_max_nm > calibration.wheel_torque_limit_nm() {
        // Not unsafe (the device clamps the current), but the hard clip would never act.
        tracing::warn!(
            torque_max_nm = cfg.limits().torque_max_nm,
            amplifier_limit_nm = calibration.wheel_torque_limit_nm(),
            "limits.torque_max_nm is above what the calibrated current limit can deliver"
        );
    }
    let mut hc = HardwareConfig::new(&hw.device, calibration);
    hc.baud = hw.baud;
    hc.watchdog_ms = (wd.motor_command_timeout_s * 1000.0)
        .round()
        .clamp(1.0, 1000.0) as u16;
    hc.link.sample_timeout_us = (wd.bridge_heartbeat_timeout_s * 1e6).round() as u64;
    hc.sample_period_us = (1e6 / f64::from(cfg.loop_().rate_hz)).round() as u32;
    let mut set = HardwareSet::start(hc).context("starting the serial bridge")?;
    set.wait_ready(std::time::Duration::from_secs(5))
        .with_context(|| format!("serial bridge on {}", hw.device))?;
    Ok(set)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aliases_name_the_paper_runs_with_the_daemon_controller() {
        let cfg = Config::default();
        let coop = sim_scenario("paper-coop", &cfg).unwrap_or_else(|| panic!("coop"));
        assert_eq!(coop.name, "fig3_eps0.1");
        assert_eq!(coop.controller, controller_config(&cfg));
        let non = sim_scenario("paper-noncoop", &cfg).unwrap_or_else(|| panic!("noncoop"));
        assert_eq!(non.name, "fig4");
        assert!(sim_scenario("fig6_khconst_fixed", &cfg).is_some());
        assert!(sim_scenario("nope", &cfg).is_none());
    }
}
