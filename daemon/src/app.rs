//! Wiring and lifecycle of hscd: build the drivers, controller and loop from the config; open
//! the bus; start the loop thread, the publisher thread and the tokio input tasks (one
//! current-thread runtime); stop on SIGINT/SIGTERM or after `--duration`; flush; report.
//!
//! Shutdown order: the stop flag (signal) or the tick budget ends the loop, which writes zero
//! torque and disables the motor itself (and its drop guard does so again, also on a panic);
//! the publisher then drains every queue (the last status and events reach the bus) and the
//! journal is flushed; only then does `run` return.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::Ordering;

use anyhow::{Context, bail};
use hsc_control::{Condition, Controller, Scenario, paper_run_or_alias};
use hsc_drivers::{FaultPlan, SimRig};

use crate::bus::inputs::{InputSubscriptions, WorldOptions};
use crate::bus::publish::{self, PublishCounts, PublisherInfo};
use crate::bus::validate::CommandLimits;
use crate::config::{ClockKind, Config, DriverSet};
use crate::runtime::params::sim_config;
use crate::runtime::{
    LoopCore, LoopParams, LoopSummary, ManualClock, MonotonicClock, Shared, controller_config,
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

/// Everything `run` needs, resolved by the binary from flags and config.
#[derive(Debug, Clone)]
pub struct Options {
    /// The effective config (CLI overrides applied, `lcm.url` resolved).
    pub config: Config,
    pub duration_s: Option<f64>,
    pub realtime: bool,
    pub scenario: Option<Scenario>,
    /// Faults injected into the simulated set (test-only `--sim-fault`).
    pub faults: FaultPlan,
    /// Replay journal: one JSON line per consumed input with its tick.
    pub journal: Option<PathBuf>,
    /// `--lockstep` (manual clock only): the wall-clock wait for a covering intent before
    /// the loop faults (`runtime::lockstep`).
    pub lockstep: Option<std::time::Duration>,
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

/// What a run produced.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RunReport {
    pub summary: LoopSummary,
    pub published: PublishCounts,
    /// A signal (not the duration) ended the run.
    pub signalled: bool,
}

/// Runs the daemon to completion.
pub fn run(opts: Options) -> anyhow::Result<RunReport> {
    let cfg = &opts.config;
    check_spin(
        opts.rt_spin_us,
        opts.rt_cpu,
        cfg.loop_().rate_hz,
        cfg.loop_().clock == ClockKind::Manual,
    )?;
    // Before any thread exists: every thread spawned from here on inherits "off the loop's
    // CPU"; the loop thread then pins itself to it.
    if let Some(cpu) = opts.rt_cpu {
        crate::runtime::affinity::keep_off(cpu).map_err(anyhow::Error::msg)?;
    }
    match cfg.drivers().set {
        DriverSet::Sim => {
            let rig =
                SimRig::new(&sim_config(cfg, opts.faults.clone())).context("simulated rig")?;
            run_on(opts, rig, None)
        }
        DriverSet::Hardware => {
            let set = open_hardware(cfg)?;
            let link = set.stats();
            let stop = Arc::new(std::sync::atomic::AtomicBool::new(false));
            let logger = spawn_link_log(link.clone(), stop.clone());
            let report = run_on(opts, set, Some(link.clone()));
            stop.store(true, Ordering::Release);
            let _ = logger.map(|h| h.join());
            tracing::info!(link = %link.snapshot(), "bridge link statistics");
            report
        }
    }
}

/// The daemon on a given driver set (the loop is monomorphised over it); `link`: the hardware
/// bridge's statistics for HSC_STATUS.
fn run_on<S: hsc_drivers::DriverSet + 'static>(
    opts: Options,
    rig: S,
    link: Option<hsc_drivers::hardware::LinkStatsHandle>,
) -> anyhow::Result<RunReport> {
    let cfg = &opts.config;
    let driver = hsc_drivers::DriverSet::name(&rig);
    let url = cfg
        .lcm()
        .url
        .clone()
        .context("lcm.url must be resolved before run")?;
    let params = LoopParams::from_config(cfg, opts.duration_s);
    let controller =
        Controller::new(controller_config(cfg)).context("controller config rejected")?;

    // Half a second of wheel states buffered, at least.
    let shared = Arc::new(Shared::new(
        usize::try_from(cfg.loop_().rate_hz).unwrap_or(1000) / 2,
    ));
    let lcm = lcm::Lcm::new(&url).with_context(|| format!("opening the bus at {url}"))?;
    // Lockstep: the world inputs are handed to the loop on the receive thread (`inputs.rs`).
    let lockstep_on = opts.lockstep.is_some() && cfg.loop_().clock == ClockKind::Manual;
    let lockstep_world = lockstep_on.then(|| (shared.clone(), WorldOptions::from_config(cfg)));
    let subs = InputSubscriptions::with_world(&lcm, lockstep_world).context("subscribing")?;

    // A second signal while shutting down exits at once; the first only sets the flag.
    for sig in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register_conditional_shutdown(sig, 130, shared.stop.clone())
            .context("installing signal handlers")?;
        signal_hook::flag::register(sig, shared.stop.clone())
            .context("installing signal handlers")?;
    }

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
    core.set_lockstep(opts.lockstep.filter(|_| manual));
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
) -> anyhow::Result<()> {
    if spin_us == 0 {
        return Ok(());
    }
    if manual {
        bail!("--rt-spin-us {spin_us}: the manual clock never sleeps, so there is nothing to spin");
    }
    if rt_cpu.is_none() {
        bail!("--rt-spin-us {spin_us} needs --rt-cpu: the loop must have its CPU to itself");
    }
    let half_period_us = 500_000 / rate_hz.max(1);
    if spin_us > half_period_us {
        bail!(
            "--rt-spin-us {spin_us}: at most half a period ({half_period_us} µs at {rate_hz} Hz)"
        );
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
