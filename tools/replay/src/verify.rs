//! `hsc-replay verify`: re-execute a bundle and compare every published message with the
//! recording, field by field ([`crate::compare`]); the first difference with the tick, the
//! channel, each differing field with both values, and that tick's inputs.

use std::collections::BTreeMap;
use std::fmt;

use hsc_tools::schema::Registry;

use crate::compare::{Comparison, DiffKind, Policy, Stream, compare, describe};
use crate::exec::{CommandChanges, ExecError, execute, published};
use crate::session::{Session, SessionError};

/// What to replay and compare.
#[derive(Debug, Clone, Default)]
pub struct VerifyOptions {
    /// Compare from this tick (default: the session's first).
    pub from: Option<u64>,
    /// ... up to this one (default: its last).
    pub to: Option<u64>,
    /// Replay with this seed instead of the bundle's.
    pub seed: Option<u64>,
    /// Replay with this config text instead of the bundle's.
    pub config_text: Option<String>,
}

/// The verdict.
#[derive(Debug, Clone)]
pub struct VerifyReport {
    /// The first tick compared.
    pub from: u64,
    /// The last tick compared, inclusive.
    pub to: u64,
    /// The outcome, message by message.
    pub comparison: Comparison,
    /// The inputs fed at the differing tick, described field by field.
    pub inputs_at: Vec<String>,
    /// Ticks the replay ran in all (those before the first input included).
    pub ticks_run: u64,
}

impl VerifyReport {
    /// Every compared message was identical.
    pub fn identical(&self) -> bool {
        self.comparison.first.is_none()
    }

    /// Ticks compared.
    pub fn ticks(&self) -> u64 {
        (self.to + 1).saturating_sub(self.from)
    }
}

/// Why verify could not run.
#[derive(Debug, thiserror::Error)]
pub enum VerifyError {
    /// The bundle could not be loaded as a session.
    #[error(transparent)]
    Session(#[from] SessionError),
    /// The re-execution failed.
    #[error(transparent)]
    Exec(#[from] ExecError),
}

/// Replays `s` and compares (see the module docs).
pub fn verify(s: &Session, o: &VerifyOptions) -> Result<VerifyReport, VerifyError> {
    let seed = o.seed.unwrap_or(s.bundle.seed);
    let cfg = match &o.config_text {
        Some(text) => {
            let mut other = s.clone();
            other.config_text = text.clone();
            other.config(seed)?
        }
        None => s.config(seed)?,
    };
    let ex = execute(s, &cfg, &CommandChanges::default())?;
    let from = o.from.unwrap_or(ex.first_tick).max(ex.first_tick);
    let to = o.to.unwrap_or(ex.last_tick).min(ex.last_tick);
    let (f, t) = (
        i64::try_from(from).unwrap_or(i64::MAX),
        i64::try_from(to).unwrap_or(i64::MAX),
    );
    let mut recorded: BTreeMap<&'static str, Stream> = BTreeMap::new();
    for (ch, v) in &s.outputs {
        recorded.insert(
            ch,
            v.iter()
                .filter(|m| (f..=t).contains(&m.tick))
                .map(|m| (m.tick, m.data.clone()))
                .collect(),
        );
    }
    let mut replayed: BTreeMap<&'static str, Stream> = BTreeMap::new();
    for (ch, tick, data) in published(&ex.outputs, f, t) {
        replayed.entry(ch).or_default().push((tick, data));
    }
    let comparison = compare(&recorded, &replayed, Policy::Host);
    let inputs_at = match (&comparison.first, Registry::hsc()) {
        (Some(d), Ok(reg)) => ex
            .fed
            .iter()
            .filter(|i| i64::try_from(i.line.tick).ok() == Some(d.tick))
            .map(|i| {
                format!(
                    "{} seq {} recv_utime {}: {}",
                    i.line.channel,
                    i.line.seq,
                    i.line.recv_utime,
                    if i.line.channel == crate::session::ESTOP_FLAG {
                        "the E-stop flag of that CMD_ESTOP".to_string()
                    } else {
                        describe(&reg, &i.data)
                    }
                )
            })
            .collect(),
        _ => Vec::new(),
    };
    Ok(VerifyReport {
        from,
        to,
        comparison,
        inputs_at,
        ticks_run: ex.ticks,
    })
}

fn write_kind(f: &mut fmt::Formatter<'_>, d: &crate::compare::Difference) -> fmt::Result {
    match &d.kind {
        DiffKind::Fields(fields) => {
            for x in fields {
                writeln!(
                    f,
                    "  {}: recorded {}, replayed {}",
                    x.field, x.recorded, x.replayed
                )?;
            }
            Ok(())
        }
        DiffKind::Missing => writeln!(f, "  recorded but not replayed: {}", d.message),
        DiffKind::Extra => writeln!(f, "  replayed but not recorded: {}", d.message),
        DiffKind::Undecodable(why) => writeln!(f, "  {why}"),
    }
}

impl fmt::Display for VerifyReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let Some(d) = &self.comparison.first else {
            return writeln!(
                f,
                "identical: {} ticks ({}..={}), {} messages identical",
                self.ticks(),
                self.from,
                self.to,
                self.comparison.identical
            );
        };
        writeln!(
            f,
            "DIFFERENT at tick {} on {} (message {} of the channel in the range; {} messages \
             identical before)",
            d.tick, d.channel, d.index, self.comparison.identical
        )?;
        write_kind(f, d)?;
        for other in &self.comparison.also {
            writeln!(
                f,
                "DIFFERENT at tick {} on {} too (message {} of the channel in the range)",
                other.tick, other.channel, other.index
            )?;
            write_kind(f, other)?;
        }
        if self.inputs_at.is_empty() {
            writeln!(f, "inputs at tick {}: none", d.tick)
        } else {
            writeln!(f, "inputs at tick {}:", d.tick)?;
            for i in &self.inputs_at {
                writeln!(f, "  {i}")?;
            }
            Ok(())
        }
    }
}
