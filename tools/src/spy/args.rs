//! The `hsc-spy` command line.

use std::path::PathBuf;

use clap::Parser;

use crate::cli::{BusArgs, Verbosity};

const AFTER_HELP: &str = "\
Examples:
  hsc-spy                                   # live terminal UI of every channel on the bus
  hsc-spy --types ~/my_lcmtypes             # also decode your own lcm-gen schemas
  hsc-spy --once --json | jq '.channels[] | {channel, type, rate_hz}'
  hsc-spy --once --json --seconds 5 --lcm-url 'udpm://239.255.76.67:7667?ttl=0'
  hsc-spy --official                        # the official lcm-spy (Java) with the hsc types
  hsc-spy --official-build-only out/        # just build out/hsc_types.jar for lcm-spy

Keys: up/down select a channel, p pause/resume the display, q (or Esc, Ctrl-C) quit.
Types are found by fingerprint among the built-in hsc schemas and --types DIR.
See tools/docs/hsc-spy.md.

Exit codes: 0 success, 1 runtime failure (bus, terminal, official tools missing or failing),
2 usage error, 3 invalid input (a schema file under --types: file:line:col in the message).";

/// The whole `hsc-spy` command line.
#[derive(Debug, Parser)]
#[command(
    name = "hsc-spy",
    version,
    about = "lcm-spy style live monitoring of the LCM bus: channels, types, rates, jitter, \
             bandwidth, decoded fields and the daemon's status",
    after_help = AFTER_HELP
)]
pub struct SpyCli {
    /// `--lcm-url` (and the shared bus options).
    #[command(flatten)]
    pub bus: BusArgs,
    /// `-v`/`-q` → tracing level.
    #[command(flatten)]
    pub verbosity: Verbosity,
    /// Extra .lcm schemas (searched recursively) besides the built-in hsc types; a type with
    /// the same full name as a built-in one replaces it.
    #[arg(long, value_name = "DIR")]
    pub types: Option<PathBuf>,
    /// Listen for --seconds, print one snapshot and exit (needs --json).
    #[arg(long, requires = "json", conflicts_with_all = ["official", "official_build_only"])]
    pub once: bool,
    /// With --once: print the snapshot as one JSON object.
    #[arg(long, requires = "once")]
    pub json: bool,
    /// How long --once listens, seconds.
    #[arg(long, value_name = "S", default_value_t = 2.0, value_parser = positive_seconds)]
    pub seconds: f64,
    /// Sliding window of the live rate, jitter and bandwidth, seconds.
    #[arg(long, value_name = "S", default_value_t = 2.0, value_parser = positive_seconds)]
    pub window: f64,
    /// Generate Java types with the official lcm-gen, build a jar and run the official lcm-spy
    /// with it (lcm-gen from $HSC_LCM_BIN or PATH; lcm.jar from $HSC_LCM_JAR or the Python lcm
    /// package).
    #[arg(long, conflicts_with = "official_build_only")]
    pub official: bool,
    /// Build DIR/hsc_types.jar as --official would, and exit.
    #[arg(long, value_name = "DIR")]
    pub official_build_only: Option<PathBuf>,
}

fn positive_seconds(s: &str) -> Result<f64, String> {
    let v: f64 = s.parse().map_err(|e| format!("{e}"))?;
    if v.is_finite() && v > 0.0 && v <= 86_400.0 {
        Ok(v)
    } else {
        Err("must be a number of seconds in (0, 86400]".to_owned())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shapes() {
        let p = SpyCli::try_parse_from(["hsc-spy", "--once", "--json", "--seconds", "0.5"]);
        let Ok(p) = p else { panic!("{p:?}") };
        assert!(p.once && p.json);
        assert_eq!(p.seconds, 0.5);
        assert_eq!(p.window, 2.0);
        assert!(
            SpyCli::try_parse_from(["hsc-spy", "--once"]).is_err(),
            "--once needs --json"
        );
        assert!(SpyCli::try_parse_from(["hsc-spy", "--json"]).is_err());
        assert!(SpyCli::try_parse_from(["hsc-spy", "--seconds", "0"]).is_err());
        assert!(SpyCli::try_parse_from(["hsc-spy", "--seconds", "NaN"]).is_err());
        assert!(SpyCli::try_parse_from(["hsc-spy", "--once", "--json", "--official"]).is_err());
        let p = SpyCli::try_parse_from(["hsc-spy", "--official-build-only", "d", "-q"]);
        assert!(p.is_ok_and(|p| p.official_build_only.is_some() && p.verbosity.is_quiet()));
    }
}
