//! `hscd`'s command line: the clap definition, in the library so that `hsc-pkg` can generate
//! the man page and shell completions from it and tests can parse flags without a process.

use std::path::PathBuf;

use clap::{Parser, ValueEnum};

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
#[command(version, about)]
pub struct Cli {
    /// Config file (TOML); absent: the built-in defaults (daemon/config/hscd.default.toml).
    #[arg(long, value_name = "FILE")]
    pub config: Option<PathBuf>,
    /// Print the effective config (flags and LCM_DEFAULT_URL applied) and exit.
    #[arg(long)]
    pub print_config: bool,
    /// Report the LCM URL, group, port, ttl, the interface and route the bus would use, and
    /// exit: 0 fine, 1 the bus would not work here, 2 it would leave the machine unallowed.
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
}
