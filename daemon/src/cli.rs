//! `hscd`'s command line: the clap definition (in the library, so that `hsc-pkg` generates the
//! man page and shell completions from it and tests parse flags without a process), where the
//! config comes from ([`ConfigSource`]: `--config`, `$HSCD_CONFIG`, `/etc/hsc/hscd.toml`, the
//! built-in defaults), and the flags turned into [`Options`] for [`crate::app::run`]. Every
//! check of the flags' values is [`Options::validate`]'s; this module only parses.

use std::fmt;
use std::path::{Path, PathBuf};

use clap::{Parser, ValueEnum};
use hsc_cli::UsageError;
use hsc_drivers::{Fault, FaultPlan};

use crate::app::{Options, sim_scenario};
use crate::config::{ClockKind, Config, ConfigError};

/// The environment variable naming the config file when `--config` is not given.
pub const CONFIG_ENV: &str = "HSCD_CONFIG";
/// The system-wide config, used when neither `--config` nor `$HSCD_CONFIG` names one and the
/// file exists.
pub const SYSTEM_CONFIG: &str = "/etc/hsc/hscd.toml";
/// `hscd --doctor`'s exit code for "the bus would leave the machine and that is not allowed"
/// (1 is "the bus would not work here"; 2 stays clap's usage error).
pub const EXIT_DOCTOR_WOULD_LEAVE: u8 = 4;

/// Appended to `hscd --help`.
pub const AFTER_HELP: &str = "\
Config: --config FILE, else $HSCD_CONFIG, else /etc/hsc/hscd.toml if it exists, else the
built-in defaults; the choice is logged at start-up and printed by --doctor.

Exit codes: 0 success, 1 runtime failure (bus, drivers, loop), 2 usage error (a flag or its
value), 3 invalid input (the config: file:line:col and key in the message), 130 interrupted
by a second SIGINT/SIGTERM (the first stops hscd cleanly, exit 0). --doctor: 0 the bus is
fine, 1 it would not work here, 4 it would leave the machine unallowed.";

/// `--clock`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum ClockArg {
    /// Sleep to absolute deadlines.
    Realtime,
    /// Step tick by tick as fast as possible.
    Manual,
}

/// The hsc-rig daemon: 1 kHz haptic shared-control loop on the LCM bus.
#[derive(Debug, Parser)]
#[command(version, about, after_help = AFTER_HELP)]
pub struct Cli {
    /// Config file (TOML). Absent: $HSCD_CONFIG, else /etc/hsc/hscd.toml if it exists, else
    /// the built-in defaults (daemon/config/hscd.default.toml); hscd logs which it used.
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Print the effective config (flags and LCM_DEFAULT_URL applied) and exit.
    #[arg(long)]
    pub print_config: bool,
    /// Report the config used, the LCM URL, group, port, ttl, the interface and route the bus
    /// would use, and exit: 0 fine, 1 the bus would not work here, 4 it would leave the
    /// machine unallowed.
    #[arg(long)]
    pub doctor: bool,
    /// LCM URL (overrides lcm.url and LCM_DEFAULT_URL); ttl > 0 needs lcm.allow_ttl_above_zero.
    #[arg(long, value_name = "URL")]
    pub lcm_url: Option<String>,
    /// Run for this many seconds of loop time, then shut down cleanly.
    #[arg(long, value_name = "S")]
    pub duration: Option<f64>,
    /// realtime: sleep to absolute deadlines; manual: step tick by tick as fast as possible.
    #[arg(long, value_enum)]
    pub clock: Option<ClockArg>,
    /// Ask for SCHED_FIFO, mlockall, a prefaulted stack and 1 ns timer slack (reported).
    #[arg(long)]
    pub realtime: bool,
    /// Run the loop thread alone on CPU N and every other hscd thread on the other CPUs
    /// (reported in status_t.realtime_flags, RT_CPU_PINNED). Pairs with --realtime.
    #[arg(long, value_name = "N")]
    pub rt_cpu: Option<usize>,
    /// With --rt-cpu: sleep only to S µs before each deadline and spin the rest, so the tick
    /// starts within a clock read of its deadline instead of after the OS's wake-up latency.
    /// Costs S µs of that CPU per tick; at most half a period (RT_SPIN in realtime_flags).
    #[arg(long, value_name = "S", requires = "rt_cpu")]
    pub rt_spin_us: Option<u32>,
    /// With the manual clock: before each controller sample of a trial, wait (up to
    /// --lockstep-timeout of wall time, then FAULT_WATCHDOG) for intents made for that sample.
    #[arg(long)]
    pub lockstep: bool,
    /// --lockstep: seconds of wall time to wait for an intent before faulting.
    #[arg(long, value_name = "S", default_value_t = 5.0, requires = "lockstep")]
    pub lockstep_timeout: f64,
    /// With --lockstep: between trials the loop does not tick by itself; each trial command
    /// runs one tick, and a CMD_PING whose utime lies ahead on the loop's timeline runs the
    /// loop to that time (answered there). hsc-trial --rehearse uses it.
    #[arg(long, requires = "lockstep")]
    pub lockstep_hold: bool,
    /// With the manual clock: the wall-clock µs of loop time 0 (every published utime is this
    /// plus loop time), instead of the wall clock at start-up; a fixed value makes the stamps
    /// of a simulated run reproducible.
    #[arg(long, value_name = "US")]
    pub epoch_utime: Option<i64>,
    /// Drive the simulated human and the automation intent from a paper scenario:
    /// paper-coop, paper-noncoop, or a run name (fig3_eps0.1, fig4, ...). Arms and starts a
    /// trial at tick 0.
    #[arg(long, value_name = "NAME")]
    pub sim_scenario: Option<String>,
    /// Test only: inject a fault into the simulated set, KIND@TICK[+TICKS] with KIND one of
    /// encoder_dropout, encoder_stuck, motor_fault, grip_out_of_range. Repeatable.
    #[arg(long, value_name = "SPEC")]
    pub sim_fault: Vec<String>,
    /// Write the replay journal (one JSON line per consumed input and the tick it took
    /// effect at) to FILE.
    #[arg(long, value_name = "FILE")]
    pub input_journal: Option<PathBuf>,
    /// Log verbosity.
    #[command(flatten)]
    pub verbosity: hsc_cli::Verbosity,
}

/// Where hscd's config comes from, in the order it is looked for.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum ConfigSource {
    /// `--config FILE`.
    Flag(PathBuf),
    /// `$HSCD_CONFIG` (not empty).
    Env(PathBuf),
    /// [`SYSTEM_CONFIG`], which exists.
    System(PathBuf),
    /// None of them: [`Config::default`], the shipped `hscd.default.toml`.
    BuiltIn,
}

impl ConfigSource {
    /// The search, pure: `flag` (`--config`), then `env` (`$HSCD_CONFIG`, empty = unset), then
    /// `system` if `exists(system)`, else the built-in defaults. A file named by the flag or
    /// the variable is used even if it is missing (loading it then fails and says so): only
    /// the system file is optional.
    pub fn find(
        flag: Option<&Path>,
        env: Option<&str>,
        system: &Path,
        exists: impl Fn(&Path) -> bool,
    ) -> ConfigSource {
        if let Some(p) = flag {
            ConfigSource::Flag(p.to_owned())
        } else if let Some(e) = env.filter(|e| !e.is_empty()) {
            ConfigSource::Env(PathBuf::from(e))
        } else if exists(system) {
            ConfigSource::System(system.to_owned())
        } else {
            ConfigSource::BuiltIn
        }
    }

    /// The file, unless the built-in defaults.
    pub fn path(&self) -> Option<&Path> {
        match self {
            ConfigSource::Flag(p) | ConfigSource::Env(p) | ConfigSource::System(p) => Some(p),
            ConfigSource::BuiltIn => None,
        }
    }

    /// The config it names, as read from disk (no flag applied).
    pub fn load(&self) -> Result<Config, ConfigError> {
        match self.path() {
            Some(p) => Config::load(p),
            None => Ok(Config::default()),
        }
    }
}

impl fmt::Display for ConfigSource {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        match self {
            ConfigSource::Flag(p) => write!(f, "{} (--config)", p.display()),
            ConfigSource::Env(p) => write!(f, "{} (${CONFIG_ENV})", p.display()),
            ConfigSource::System(p) => write!(f, "{} (system config)", p.display()),
            ConfigSource::BuiltIn => {
                f.write_str("built-in defaults (no --config, $HSCD_CONFIG or /etc/hsc/hscd.toml)")
            }
        }
    }
}

impl Cli {
    /// Where the config comes from on this machine (reads `$HSCD_CONFIG` and looks for
    /// [`SYSTEM_CONFIG`]).
    pub fn config_source(&self) -> ConfigSource {
        let env = std::env::var(CONFIG_ENV).ok();
        ConfigSource::find(
            self.config.as_deref(),
            env.as_deref(),
            Path::new(SYSTEM_CONFIG),
            Path::is_file,
        )
    }

    /// The effective config: `source`'s, with `--lcm-url` and `--clock` applied and the bus
    /// URL resolved (`lcm.url`, else `$LCM_DEFAULT_URL`, else the default; ttl policy checked).
    pub fn effective_config(&self, source: &ConfigSource) -> Result<Config, ConfigError> {
        let mut raw = source.load()?.into_raw();
        if let Some(url) = &self.lcm_url {
            raw.lcm.url = Some(url.clone());
        }
        if let Some(c) = self.clock {
            raw.loop_.clock = match c {
                ClockArg::Realtime => ClockKind::Realtime,
                ClockArg::Manual => ClockKind::Manual,
            };
        }
        let cfg = Config::from_raw(raw)?;
        let env = std::env::var("LCM_DEFAULT_URL").ok();
        cfg.with_effective_lcm_url(env.as_deref())
    }

    /// The run's [`Options`] under `config` (the `--sim-scenario` and `--sim-fault` names
    /// resolved; unknown ones are a [`UsageError`]). Their values are checked by
    /// [`Options::validate`], which [`crate::app::run`] calls again.
    pub fn options(&self, config: Config) -> Result<Options, UsageError> {
        let scenario = match &self.sim_scenario {
            Some(name) => Some(sim_scenario(name, &config).ok_or_else(|| {
                UsageError(format!(
                    "--sim-scenario {name}: unknown (paper-coop, paper-noncoop, or one of {})",
                    hsc_control::scenario::PAPER_RUN_NAMES.join(", ")
                ))
            })?),
            None => None,
        };
        let mut faults = FaultPlan::new();
        for spec in &self.sim_fault {
            let (f, at, dur) = parse_fault(spec).map_err(|e| UsageError(e.to_string()))?;
            faults = faults.with(f, at, dur);
        }
        Ok(Options {
            config,
            duration_s: self.duration,
            realtime: self.realtime,
            scenario,
            faults,
            journal: self.input_journal.clone(),
            lockstep_timeout_s: self.lockstep.then_some(self.lockstep_timeout),
            lockstep_hold: self.lockstep_hold,
            epoch_utime: self.epoch_utime,
            rt_cpu: self.rt_cpu,
            rt_spin_us: self.rt_spin_us.unwrap_or(0),
        })
    }
}

/// A `--sim-fault` that does not parse: shown as `--sim-fault SPEC: PROBLEM`.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[error("--sim-fault {spec}: {problem}")]
pub struct FaultSpecError {
    /// The argument as given.
    pub spec: String,
    /// What is wrong with it.
    pub problem: String,
}

/// `--sim-fault KIND@TICK[+TICKS]`.
pub fn parse_fault(spec: &str) -> Result<(Fault, u64, Option<u64>), FaultSpecError> {
    let bad = |problem: String| FaultSpecError {
        spec: spec.to_string(),
        problem,
    };
    let (kind, rest) = spec
        .split_once('@')
        .ok_or_else(|| bad("expected KIND@TICK[+TICKS]".into()))?;
    let fault = match kind {
        "encoder_dropout" => Fault::EncoderDropout,
        "encoder_stuck" => Fault::EncoderStuck,
        "motor_fault" => Fault::MotorFault,
        "grip_out_of_range" => Fault::GripOutOfRange,
        other => return Err(bad(format!("unknown fault `{other}`"))),
    };
    let (at, dur) = match rest.split_once('+') {
        Some((a, d)) => (a, Some(d)),
        None => (rest, None),
    };
    let at: u64 = at.parse().map_err(|_| bad(format!("bad tick `{at}`")))?;
    let dur = dur
        .map(|d| d.parse::<u64>())
        .transpose()
        .map_err(|_| bad("bad duration".into()))?;
    Ok((fault, at, dur))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn config_search_order() {
        let sys = Path::new("/etc/hsc/hscd.toml");
        let yes = |_: &Path| true;
        let no = |_: &Path| false;
        let flag = Path::new("/a.toml");
        assert_eq!(
            ConfigSource::find(Some(flag), Some("/b.toml"), sys, yes),
            ConfigSource::Flag(flag.into())
        );
        assert_eq!(
            ConfigSource::find(None, Some("/b.toml"), sys, yes),
            ConfigSource::Env("/b.toml".into())
        );
        assert_eq!(
            ConfigSource::find(None, Some(""), sys, yes),
            ConfigSource::System(sys.into())
        );
        assert_eq!(
            ConfigSource::find(None, None, sys, no),
            ConfigSource::BuiltIn
        );
        assert_eq!(ConfigSource::BuiltIn.path(), None);
        assert!(
            ConfigSource::BuiltIn
                .to_string()
                .starts_with("built-in defaults")
        );
    }

    #[test]
    fn flags_become_options() {
        let cli = Cli::parse_from([
            "hscd",
            "--lcm-url",
            "memq://",
            "--clock",
            "manual",
            "--lockstep",
            "--sim-scenario",
            "paper-coop",
            "--sim-fault",
            "motor_fault@5+3",
            "-q",
        ]);
        let cfg = cli
            .effective_config(&ConfigSource::BuiltIn)
            .unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(cfg.loop_().clock, ClockKind::Manual);
        assert_eq!(cfg.lcm().url.as_deref(), Some("memq://"));
        let o = cli.options(cfg).unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(o.lockstep_timeout_s, Some(5.0));
        assert_eq!(
            o.scenario.as_ref().map(|s| s.name.as_str()),
            Some("fig3_eps0.1")
        );
        assert!(o.validate().is_ok());
        assert_eq!(cli.verbosity.level(), "warn");
        let bad = Cli::parse_from(["hscd", "--sim-fault", "melt@5"]);
        let e = bad.options(Config::default()).err().map(|e| e.to_string());
        assert!(e.is_some_and(|e| e.contains("unknown fault `melt`")));
    }

    #[test]
    fn fault_specs() {
        assert_eq!(
            parse_fault("encoder_stuck@10"),
            Ok((Fault::EncoderStuck, 10, None))
        );
        assert!(parse_fault("encoder_stuck").is_err());
        assert!(parse_fault("encoder_stuck@x").is_err());
        assert!(parse_fault("encoder_stuck@1+y").is_err());
    }
}
