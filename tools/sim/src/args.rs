//! The `hsc-sim` command line.

use std::path::PathBuf;

use clap::builder::{PossibleValue, PossibleValuesParser, TypedValueParser};
use clap::{Args, Parser, Subcommand};
use hsc_control::{Impedance, Solver};

use crate::sweep::SweepAxis;
use hsc_cli::Verbosity;

const AFTER_HELP: &str = "\
Examples:
  hsc-sim paper --out out/paper                 # 12 CSVs, metrics.json, fig3..fig6 (.png, .svg)
  hsc-sim paper --out out/b --solver bounded --z-max 2,5
  hsc-sim run my.toml --out out/my              # a user scenario (TOML, see tools/README.md)
  hsc-sim run my.toml --out out/s --sweep eps=0,0.05,0.1 --sweep np=10,20
  hsc-sim compare --solver clamp --solver bounded

Exit codes: 0 success, 1 runtime failure, 2 usage error, 3 invalid input (scenario or sweep;
the message names file:line:col or the parameter).";

/// The whole command line: verbosity and one subcommand.
#[derive(Debug, Parser)]
#[command(
    name = "hsc-sim",
    version,
    about = "Offline reproduction of the paper's experiments: CSV, metrics.json and figures",
    after_help = AFTER_HELP
)]
pub struct SimCli {
    /// `-v`/`-q`: the tracing level, and `-q` hides the progress bar.
    #[command(flatten)]
    pub verbosity: Verbosity,
    /// What to run.
    #[command(subcommand)]
    pub command: Command,
}

/// The subcommands (their `--help` text is on each variant).
#[derive(Debug, Subcommand)]
pub enum Command {
    /// Run all 12 paper runs; write RUN.csv for each, metrics.json and fig3..fig6 (.png and .svg).
    #[command(after_help = "Example: hsc-sim paper --out out/paper")]
    Paper(PaperArgs),
    /// Run user scenarios (TOML), optionally swept over parameters.
    #[command(after_help = "\
Examples:
  hsc-sim run my.toml --out out/my
  hsc-sim run my.toml --out out/s --sweep eps=0,0.05,0.1      # my_eps=0.csv, my_eps=0.05.csv, ...
  hsc-sim run my.toml --out out/g --sweep eps=0,0.1 --sweep c=1,-1   # 2x2 grid

Sweepable parameters: eps, ts, np, lambda, alpha, beta, c, steps, b_a0, k_a0, z_max_b, z_max_k.")]
    Run(RunArgs),
    /// Run every paper run under two solvers; print cost ratio and impedance ranges side by side.
    #[command(after_help = "Example: hsc-sim compare --solver clamp --solver bounded --z-max 2,5")]
    Compare(CompareArgs),
}

/// `--solver`: [`Solver`]'s own spellings (`Solver::from_str`), with a description of each for
/// `--help` and the shell completions (clap's `ValueEnum` cannot be derived on a control type
/// without a clap dependency in `hsc-control`).
fn solver_parser() -> impl TypedValueParser<Value = Solver> {
    PossibleValuesParser::new([
        PossibleValue::new(Solver::Clamp.name())
            .help("The paper's modified least squares (solve, then clamp negatives to 0)"),
        PossibleValue::new(Solver::Bounded.name()).help(
            "The exact optimum with 0 <= Z_A <= Z_max (uses --z-max unless the scenario sets z_max)",
        ),
    ])
    .try_map(|name| name.parse::<Solver>())
}

/// Options every simulating subcommand shares.
#[derive(Debug, Clone, Args)]
pub struct SimArgs {
    /// RK4 substep in seconds (the spec's 1 ms).
    #[arg(long, default_value_t = 1e-3, value_name = "S")]
    pub substep_s: f64,
    /// Upper impedance bounds B_max,K_max [N·m·s/rad, N·m/rad] for the bounded solver, used when
    /// the scenario does not set z_max.
    #[arg(long, value_name = "B,K", default_value = "2,5", value_parser = parse_z_max)]
    pub z_max: Impedance,
}

/// `hsc-sim paper`: the 12 paper runs.
#[derive(Debug, Clone, Args)]
pub struct PaperArgs {
    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Solver for every adaptive run.
    #[arg(long, value_parser = solver_parser(), default_value_t = Solver::Clamp)]
    pub solver: Solver,
    /// Skip the figures (CSV and metrics.json only).
    #[arg(long)]
    pub no_figures: bool,
    /// Substep and bounded-solver bounds.
    #[command(flatten)]
    pub sim: SimArgs,
}

/// `hsc-sim run`: user scenarios, optionally swept.
#[derive(Debug, Clone, Args)]
pub struct RunArgs {
    /// Scenario TOML files.
    #[arg(required = true, value_name = "SCENARIO.toml")]
    pub scenarios: Vec<PathBuf>,
    /// Output directory (created if missing).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Solver; overrides the scenario's `solver` when given.
    #[arg(long, value_parser = solver_parser())]
    pub solver: Option<Solver>,
    /// Sweep a parameter: name=v1,v2,… ; repeat for a grid (every combination is run).
    #[arg(long, value_name = "NAME=V1,V2,...", value_parser = SweepAxis::parse)]
    pub sweep: Vec<SweepAxis>,
    /// Skip the figures (CSV and metrics.json only).
    #[arg(long)]
    pub no_figures: bool,
    /// Substep and bounded-solver bounds.
    #[command(flatten)]
    pub sim: SimArgs,
}

/// `hsc-sim compare`: every paper run under two solvers.
#[derive(Debug, Clone, Args)]
pub struct CompareArgs {
    /// The two solvers to compare, in order: the ratio is second / first.
    #[arg(long, value_parser = solver_parser(), num_args = 1, default_values_t = Solver::ALL)]
    pub solver: Vec<Solver>,
    /// Substep and bounded-solver bounds.
    #[command(flatten)]
    pub sim: SimArgs,
}

/// `B,K` → Impedance, both finite and > 0. A clap `value_parser` (`--z-max`), hence the
/// `String` error clap shows as is.
pub fn parse_z_max(text: &str) -> Result<Impedance, String> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    let [b, k] = parts.as_slice() else {
        return Err(format!("expected B,K (two numbers), got `{text}`"));
    };
    let num = |s: &str| {
        s.parse::<f64>()
            .ok()
            .filter(|v| v.is_finite() && *v > 0.0)
            .ok_or_else(|| format!("`{s}` is not a finite number > 0"))
    };
    Ok(Impedance::new(num(b)?, num(k)?))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn z_max_parses_and_rejects() {
        assert_eq!(parse_z_max("1, 5").ok(), Some(Impedance::new(1.0, 5.0)));
        assert!(parse_z_max("1").is_err());
        assert!(parse_z_max("1,0").is_err());
        assert!(parse_z_max("1,nan").is_err());
        assert!(parse_z_max("1,2,3").is_err());
    }

    #[test]
    fn cli_is_well_formed() {
        use clap::CommandFactory;
        SimCli::command().debug_assert();
    }
}
