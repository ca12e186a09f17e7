//! hscd: the rig daemon. Thin main: flags → effective config → `hsc_daemon::app::run`.

use std::process::ExitCode;

use anyhow::{Context, bail};
use clap::Parser as _;
use hsc_daemon::app::{self, Options};
use hsc_daemon::cli::{Cli, ClockArg};
use hsc_daemon::config::{ClockKind, Config};
use hsc_drivers::{Fault, FaultPlan};

fn parse_fault(spec: &str) -> anyhow::Result<(Fault, u64, Option<u64>)> {
    let (kind, rest) = spec
        .split_once('@')
        .with_context(|| format!("--sim-fault {spec}: expected KIND@TICK[+TICKS]"))?;
    let fault = match kind {
        "encoder_dropout" => Fault::EncoderDropout,
        "encoder_stuck" => Fault::EncoderStuck,
        "motor_fault" => Fault::MotorFault,
        "grip_out_of_range" => Fault::GripOutOfRange,
        other => bail!("--sim-fault {spec}: unknown fault `{other}`"),
    };
    let (at, dur) = match rest.split_once('+') {
        Some((a, d)) => (a, Some(d)),
        None => (rest, None),
    };
    let at: u64 = at
        .parse()
        .with_context(|| format!("--sim-fault {spec}: bad tick `{at}`"))?;
    let dur = dur
        .map(|d| d.parse::<u64>())
        .transpose()
        .with_context(|| format!("--sim-fault {spec}: bad duration"))?;
    Ok((fault, at, dur))
}

fn effective_config(cli: &Cli) -> anyhow::Result<Config> {
    let cfg = match &cli.config {
        Some(p) => Config::load(p)?,
        None => Config::default(),
    };
    let mut raw = cfg.into_raw();
    if let Some(url) = &cli.lcm_url {
        raw.lcm.url = Some(url.clone());
    }
    if let Some(c) = cli.clock {
        raw.loop_.clock = match c {
            ClockArg::Realtime => ClockKind::Realtime,
            ClockArg::Manual => ClockKind::Manual,
        };
    }
    let cfg = Config::from_raw(raw)?;
    let env = std::env::var("LCM_DEFAULT_URL").ok();
    Ok(cfg.with_effective_lcm_url(env.as_deref())?)
}

/// `--doctor`. Reads only the `[lcm]` section, unvalidated: validation applies the ttl policy,
/// and a URL hscd would refuse is exactly what the doctor must be able to report.
fn doctor(cli: &Cli) -> anyhow::Result<ExitCode> {
    let lcm = match &cli.config {
        Some(p) => {
            let text =
                std::fs::read_to_string(p).with_context(|| format!("reading {}", p.display()))?;
            toml::from_str::<hsc_daemon::config::RawConfig>(&text)
                .with_context(|| format!("{}", p.display()))?
                .lcm
        }
        None => Config::default().into_raw().lcm,
    };
    let url = cli.lcm_url.as_deref().or(lcm.url.as_deref());
    let env = std::env::var("LCM_DEFAULT_URL").ok();
    let d = hsc_daemon::doctor::run(url, lcm.allow_ttl_above_zero, env.as_deref());
    print!("{}", d.text);
    Ok(ExitCode::from(d.verdict.exit_code()))
}

fn run() -> anyhow::Result<ExitCode> {
    let cli = Cli::parse();
    if cli.doctor {
        return doctor(&cli);
    }
    let cfg = effective_config(&cli)?;
    if cli.print_config {
        print!("{}", cfg.to_toml_string());
        return Ok(ExitCode::SUCCESS);
    }
    tracing_subscriber::fmt()
        .with_env_filter(
            tracing_subscriber::EnvFilter::try_from_default_env()
                .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("info")),
        )
        .with_writer(std::io::stderr)
        .init();
    if let Some(d) = cli.duration
        && !(d.is_finite() && d > 0.0)
    {
        bail!("--duration must be a positive number of seconds, got {d}");
    }
    let scenario = match &cli.sim_scenario {
        Some(name) => Some(app::sim_scenario(name, &cfg).with_context(|| {
            format!(
                "--sim-scenario {name}: unknown (paper-coop, paper-noncoop, or one of {})",
                hsc_control::scenario::PAPER_RUN_NAMES.join(", ")
            )
        })?),
        None => None,
    };
    let lockstep = if cli.lockstep {
        if cfg.loop_().clock != ClockKind::Manual {
            bail!("--lockstep needs the manual clock (--clock manual or loop.clock = \"manual\")");
        }
        let t = cli.lockstep_timeout;
        if !(t.is_finite() && t > 0.0 && t <= 3600.0) {
            bail!("--lockstep-timeout must be in (0, 3600] seconds, got {t}");
        }
        Some(std::time::Duration::from_secs_f64(t))
    } else {
        None
    };
    if let Some(e) = cli.epoch_utime {
        if cfg.loop_().clock != ClockKind::Manual {
            bail!(
                "--epoch-utime needs the manual clock: the real-time clock's stamps are the wall clock"
            );
        }
        if e < 0 {
            bail!("--epoch-utime must be >= 0, got {e}");
        }
    }
    let mut faults = FaultPlan::new();
    for spec in &cli.sim_fault {
        let (f, at, dur) = parse_fault(spec)?;
        faults = faults.with(f, at, dur);
    }
    let report = app::run(Options {
        config: cfg,
        duration_s: cli.duration,
        realtime: cli.realtime,
        scenario,
        faults,
        journal: cli.input_journal,
        lockstep,
        lockstep_hold: cli.lockstep_hold,
        epoch_utime: cli.epoch_utime,
        rt_cpu: cli.rt_cpu,
        rt_spin_us: cli.rt_spin_us.unwrap_or(0),
    })?;
    let s = &report.summary;
    // One machine-readable line for scripts (scripts/bench-hscd).
    println!(
        "{}",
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
                    "wheel_state": report.published.wheel,
                    "authority": report.published.authority,
                    "event": report.published.events,
                    "status": report.published.status,
                    "errors": report.published.errors,
                },
                "signalled": report.signalled,
            }
        })
    );
    tracing::info!("{}; shut down cleanly", s.realtime.describe());
    Ok(ExitCode::SUCCESS)
}

fn main() -> ExitCode {
    match run() {
        Ok(code) => code,
        Err(e) => {
            eprintln!("hscd: {e:#}");
            ExitCode::FAILURE
        }
    }
}
