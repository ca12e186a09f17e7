//! The command line of `hsc-replay` (clap derive, the shared shape of `hsc-cli`). Exit codes:
//! 0 identical / done, 1 different (verify) or a failure, 2 usage, 3 an incomplete or invalid
//! bundle.

use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use clap::{Parser, Subcommand};
use hsc_cli::{Exit, InvalidInput, Verbosity};

use crate::counterfactual::{Variant, run_all, table, variants};
use crate::session::{self, Session, SessionError};
use crate::verify::{VerifyOptions, verify};

#[derive(Debug, Parser)]
#[command(
    name = "hsc-replay",
    version,
    about = "Re-execute session bundles offline: verify a build, run counterfactuals"
)]
/// `hsc-replay`'s command line (the shared shape of `hsc-cli`).
pub struct ReplayCli {
    /// `-v`/`-q`: the tracing level.
    #[command(flatten)]
    pub verbosity: Verbosity,
    /// What to do.
    #[command(subcommand)]
    pub command: ReplayCommand,
}

/// `hsc-replay`'s subcommands.
#[derive(Debug, Subcommand)]
pub enum ReplayCommand {
    /// Re-execute the loop on the recorded inputs and compare every published message.
    Verify {
        /// The bundle folder (a trial folder of hsc-trial, a `hsc-log record --bundle` folder).
        bundle: PathBuf,
        /// Compare from this tick on.
        #[arg(long)]
        from: Option<u64>,
        /// Compare up to this tick.
        #[arg(long)]
        to: Option<u64>,
        /// Replay with this simulated-set seed instead of the bundle's.
        #[arg(long)]
        seed: Option<u64>,
        /// Replay with this hscd config instead of the bundle's.
        #[arg(long)]
        config: Option<PathBuf>,
        /// The session is an `hscd --sim-scenario NAME` run: its built-in scenario (the bundle
        /// does not record the name).
        #[arg(long, value_name = "NAME")]
        sim_scenario: Option<String>,
    },
    /// Replay recorded input under another condition or setting; write bundles and a table.
    Counterfactual {
        /// Bundle folders.
        #[arg(required = true)]
        bundles: Vec<PathBuf>,
        /// The condition to replay under.
        #[arg(long, value_parser = ["fixed", "adaptive"])]
        condition: Option<String>,
        /// A setting: eps=N·m, z_a=B,K, solver=clamp|bounded, condition=…, seed=N.
        #[arg(long = "set", value_name = "NAME=VALUE")]
        sets: Vec<String>,
        /// One run per value: NAME=V1,V2,… (z_a values separated by ';').
        #[arg(long = "sweep", value_name = "NAME=V1,V2,...")]
        sweeps: Vec<String>,
        /// Output folder (one bundle, or one sub-folder per bundle and setting).
        #[arg(long)]
        out: PathBuf,
        /// Parallel jobs (default: the cores).
        #[arg(long)]
        jobs: Option<usize>,
    },
    /// Check a bundle is complete (every file there with its SHA-256).
    Check {
        /// The bundle folder.
        bundle: PathBuf,
    },
    /// Compare two bundles' outputs message by message (ticks, stamps, seqs, trial ids aside).
    Compare {
        /// The first bundle folder (its outputs are "recorded" in the report).
        a: PathBuf,
        /// The second (its outputs are "replayed").
        b: PathBuf,
    },
}

fn load(dir: &std::path::Path) -> anyhow::Result<Session> {
    session::load(dir).map_err(|e| match e {
        SessionError::Bundle(_) | SessionError::Invalid { .. } => {
            anyhow::Error::new(InvalidInput(e.to_string()))
        }
    })
}

/// `hsc-replay`'s `run()`.
pub fn run() -> anyhow::Result<ExitCode> {
    let cli = ReplayCli::parse();
    cli.verbosity.init_tracing();
    let quiet = cli.verbosity.is_quiet();
    match cli.command {
        ReplayCommand::Check { bundle } => {
            load(&bundle)?;
            println!("{}: complete", bundle.display());
            Ok(ExitCode::SUCCESS)
        }
        ReplayCommand::Verify {
            bundle,
            from,
            to,
            seed,
            config,
            sim_scenario,
        } => {
            let mut s = load(&bundle)?;
            s.sim_scenario_name = sim_scenario;
            let config_text = match config {
                Some(p) => Some(
                    std::fs::read_to_string(&p)
                        .with_context(|| format!("reading {}", p.display()))?,
                ),
                None => None,
            };
            let o = VerifyOptions {
                from,
                to,
                seed,
                config_text,
            };
            let r = verify(&s, &o).map_err(|e| anyhow::Error::new(InvalidInput(e.to_string())))?;
            print!("{r}");
            Ok(if r.identical() {
                ExitCode::SUCCESS
            } else {
                Exit::Failure.into()
            })
        }
        ReplayCommand::Counterfactual {
            bundles,
            condition,
            mut sets,
            sweeps,
            out,
            jobs,
        } => {
            if let Some(c) = condition {
                sets.insert(0, format!("condition={c}"));
            }
            let vars: Vec<Variant> =
                variants(&sets, &sweeps).map_err(|e| InvalidInput(e.to_string()))?;
            let sessions = bundles
                .iter()
                .map(|b| load(b))
                .collect::<anyhow::Result<Vec<_>>>()?;
            if let Some(why) = sessions.iter().find_map(crate::counterfactual::refusal) {
                return Err(InvalidInput(why).into());
            }
            let jobs = jobs.unwrap_or_else(|| {
                std::thread::available_parallelism().map_or(1, std::num::NonZeroUsize::get)
            });
            let total = sessions.len() * vars.len();
            let bar = if quiet {
                indicatif::ProgressBar::hidden()
            } else {
                let b = indicatif::ProgressBar::new(total as u64);
                if let Ok(style) = indicatif::ProgressStyle::with_template(
                    "{bar:40} {pos}/{len} counterfactuals, {elapsed} (eta {eta})",
                ) {
                    b.set_style(style);
                }
                b
            };
            let made = run_all(&sessions, &vars, &out, jobs, &|done, _| {
                bar.set_position(done as u64)
            })?;
            bar.finish_and_clear();
            for m in &made {
                print!("{}", table(m));
            }
            println!(
                "{} counterfactual bundle(s) under {}",
                made.len(),
                out.display()
            );
            Ok(ExitCode::SUCCESS)
        }
        ReplayCommand::Compare { a, b } => {
            let (sa, sb) = (load(&a)?, load(&b)?);
            let c = crate::compare_sessions(&sa, &sb);
            match &c.first {
                None => {
                    println!("identical: {} messages", c.identical);
                    Ok(ExitCode::SUCCESS)
                }
                Some(d) => {
                    print!("{}", compare_report(d, &a, &b));
                    Ok(Exit::Failure.into())
                }
            }
        }
    }
}

/// `compare`'s report of the first difference, each value named by its bundle (the
/// comparison's own words, "recorded" and "replayed", are verify's: here both are recordings).
fn compare_report(
    d: &crate::compare::Difference,
    a: &std::path::Path,
    b: &std::path::Path,
) -> String {
    use crate::compare::DiffKind;
    let (a, b) = (a.display(), b.display());
    let mut out = format!(
        "DIFFERENT: {} message {} (tick {} of {a})\n",
        d.channel, d.index, d.tick
    );
    match &d.kind {
        DiffKind::Fields(fields) => {
            for x in fields {
                out += &format!(
                    "  {}: {} in {a}, {} in {b}\n",
                    x.field, x.recorded, x.replayed
                );
            }
        }
        DiffKind::Missing => out += &format!("  in {a} only: {}\n", d.message),
        DiffKind::Extra => out += &format!("  in {b} only: {}\n", d.message),
        DiffKind::Undecodable(why) => out += &format!("  does not decode: {why}\n"),
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::compare::{DiffKind, Difference, FieldDiff};

    #[test]
    fn compare_names_each_value_by_its_bundle() {
        let d = Difference {
            tick: 202,
            channel: "HSC_STATUS",
            index: 0,
            kind: DiffKind::Fields(vec![FieldDiff {
                field: "clip_peak_nm".into(),
                recorded: "0.25".into(),
                replayed: "0.0".into(),
            }]),
            message: String::new(),
        };
        let r = compare_report(
            &d,
            std::path::Path::new("cf"),
            std::path::Path::new("fixed"),
        );
        assert_eq!(
            r,
            "DIFFERENT: HSC_STATUS message 0 (tick 202 of cf)\n  clip_peak_nm: 0.25 in cf, 0.0 in fixed\n"
        );
        let d = Difference {
            kind: DiffKind::Extra,
            message: "{..}".into(),
            ..d
        };
        assert!(
            compare_report(&d, "cf".as_ref(), "fixed".as_ref())
                .ends_with("  in fixed only: {..}\n")
        );
    }
}
