//! The protocol TOML: participants, conditions, scenarios, repetitions, order, rest and the
//! safety envelope. Parsed strictly (unknown keys are errors) and validated into [`Protocol`];
//! errors are [`Located`] (`file:line:col: key: message`), the workspace's one located error.

use std::ops::Range;
use std::path::Path;

use serde::Deserialize;
use toml::Spanned;

use hsc_control::{Impedance, Solver};
use hsc_drive::participant::{ParticipantParams, ParticipantSpread};

use hsc_control::located::{Located, Locator};

/// How the cells (condition × scenario) are ordered for each participant.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum OrderKind {
    /// Cyclic Latin square: participant p gets row p mod n.
    LatinSquare,
    /// Williams design: also balances first-order carry-over (2n rows for odd n).
    BalancedLatinSquare,
    /// A seeded shuffle per participant (reproducible from `seed`).
    Random,
    /// The cells in the order written, for everyone.
    Fixed,
}

/// The paper's fixed Z_A = [0.01, 1].
pub const PAPER_Z_A: Impedance = Impedance::new(0.01, 1.0);

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawProtocol {
    name: Option<String>,
    session: Option<String>,
    participants: Spanned<Vec<String>>,
    conditions: Spanned<Vec<RawCondition>>,
    scenarios: Spanned<Vec<RawScenario>>,
    repetitions: Option<Spanned<u32>>,
    order: OrderKind,
    seed: Option<u64>,
    rest_s: Option<Spanned<f64>>,
    trial_s: Option<Spanned<f64>>,
    rehearse_trial_s: Option<Spanned<f64>>,
    envelope: RawEnvelope,
    #[serde(default)]
    simulated_participants: Option<Spanned<RawSimulated>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSimulated {
    #[serde(default)]
    nominal: Option<ParticipantParams>,
    #[serde(default)]
    spread: ParticipantSpread,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawCondition {
    name: Spanned<String>,
    kind: hsc_control::Condition,
    eps_nm: Option<Spanned<f64>>,
    solver: Option<Solver>,
    z_a: Option<Spanned<Impedance>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: Spanned<String>,
    #[serde(default)]
    script: Option<Spanned<String>>,
    #[serde(default)]
    drive: Option<Spanned<String>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEnvelope {
    torque_max_nm: Spanned<f64>,
    k_a_max_nm_per_rad: Spanned<f64>,
    b_a_max_nms_per_rad: Spanned<f64>,
}

/// One experimental condition.
#[derive(Debug, Clone, PartialEq)]
pub struct Condition {
    /// The condition's name (its results column and trial folder part).
    pub name: String,
    /// Fixed or adaptive Z_A.
    pub kind: hsc_control::Condition,
    /// Safety floor eps, N·m.
    pub eps_nm: f64,
    /// The controller's solver.
    pub solver: Solver,
    /// Fixed Z_A (fixed condition) or Z_A(0) (adaptive).
    pub z_a: Impedance,
}

/// One scenario: an intent script (file path resolved against the protocol, or a paper name),
/// or a drive scenario that `hsc-drive` runs (a vehicle on a road; both intents from it).
#[derive(Debug, Clone, PartialEq)]
pub struct Scenario {
    /// The scenario's name (its results column and trial folder part).
    pub name: String,
    /// What drives its intents.
    pub source: ScenarioSource,
}

/// What drives a scenario's intents.
#[derive(Debug, Clone, PartialEq)]
pub enum ScenarioSource {
    /// An hsc-intent script (path or paper name).
    Script(String),
    /// A drive scenario TOML (path), run by `hsc-drive`; its length is the trial's.
    Drive {
        /// The scenario file, resolved against the protocol's folder.
        path: String,
        /// The scenario's `duration_s`, s.
        duration_s: f64,
    },
}

impl Scenario {
    /// The drive scenario's file, if this is one.
    pub fn drive(&self) -> Option<&str> {
        match &self.source {
            ScenarioSource::Drive { path, .. } => Some(path),
            ScenarioSource::Script(_) => None,
        }
    }
}

/// The simulated participants of a driving protocol: participant i (in the order of
/// `participants`) is `spread.draw(nominal, seed, i)` — the same draw, so the same person, in
/// every scenario — where `nominal` is this one or, without it, the scenario's own
/// `[participant]` (which keeps a scenario's K_H profile, e.g. stiffening before an obstacle).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct SimulatedParticipants {
    /// The nominal participant (None: each scenario's own).
    pub nominal: Option<ParticipantParams>,
    /// How participants vary around it.
    pub spread: ParticipantSpread,
}

/// What the ethics approval allows; the daemon's limits must lie within it.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Envelope {
    /// Largest wheel torque allowed, N·m.
    pub torque_max_nm: f64,
    /// Largest automation stiffness K_A allowed, N·m/rad.
    pub k_a_max_nm_per_rad: f64,
    /// Largest automation damping B_A allowed, N·m·s/rad.
    pub b_a_max_nms_per_rad: f64,
}

/// A validated protocol (tools/docs/hsc-trial.md, "Protocol format").
#[derive(Debug, Clone, PartialEq)]
pub struct Protocol {
    /// The protocol's name.
    pub name: String,
    /// `trial_cmd_t.session_id` of every trial.
    pub session: String,
    /// Participant codes, in running order (letters, digits, `-`, `_`: they name folders).
    pub participants: Vec<String>,
    /// The conditions, as written (condition-major cells).
    pub conditions: Vec<Condition>,
    /// The scenarios, as written.
    pub scenarios: Vec<Scenario>,
    /// How often each participant runs every cell (≥ 1).
    pub repetitions: u32,
    /// How the cells are ordered per participant and repetition.
    pub order: OrderKind,
    /// Seed of the `random` order and of the simulated participants (their draw and motor
    /// noise).
    pub seed: u64,
    /// Rest between trials, s (skipped under `--rehearse`).
    pub rest_s: f64,
    /// Cap on each trial's length, s (None: the script's length).
    pub trial_s: Option<f64>,
    /// Each trial's length under `--rehearse`, s.
    pub rehearse_trial_s: f64,
    /// What the ethics approval allows.
    pub envelope: Envelope,
    /// FNV-1a of the protocol text: a resume refuses a changed protocol.
    pub text_hash: String,
    /// Who the simulated participants of drive scenarios are (None: each drive scenario's
    /// own `[participant]` and `[participant_spread]`).
    pub simulated: Option<SimulatedParticipants>,
}

/// Most condition × scenario cells in one protocol.
pub const MAX_CELLS: usize = 64;
/// Most trials in one protocol.
pub const MAX_TRIALS: u64 = 10_000;

/// Default trial length under `--rehearse`.
pub const DEFAULT_REHEARSE_TRIAL_S: f64 = 5.0;

/// Reads and validates a protocol file.
pub fn load(path: &Path) -> Result<Protocol, Located> {
    let text = std::fs::read_to_string(path)
        .map_err(|e| Located::in_file(&path.display().to_string(), format!("reading it: {e}")))?;
    let base = path.parent().unwrap_or(Path::new("."));
    parse(&text, &path.display().to_string(), base)
}

/// FNV-1a 64 of `bytes`, hex.
pub fn fnv1a_hex(bytes: &[u8]) -> String {
    let mut h: u64 = 0xcbf2_9ce4_8422_2325;
    for b in bytes {
        h ^= u64::from(*b);
        h = h.wrapping_mul(0x0100_0000_01b3);
    }
    format!("{h:016x}")
}

/// Parses protocol text; `shown` names the file in errors, `base` resolves script paths.
pub fn parse(text: &str, shown: &str, base: &Path) -> Result<Protocol, Located> {
    let locator = Locator::new(shown, text);
    let at = |span: Range<usize>, msg: &str| locator.spanned(span, msg);
    let raw: RawProtocol = toml::from_str(text).map_err(|e| Located::from_toml(shown, text, &e))?;
    let positive = |v: &Spanned<f64>, what: &str| {
        let x = *v.get_ref();
        if x.is_finite() && x > 0.0 {
            Ok(x)
        } else {
            Err(at(
                v.span(),
                &format!("{what} must be finite and > 0, got {x}"),
            ))
        }
    };
    let participants = raw.participants.get_ref().clone();
    if participants.is_empty() {
        return Err(at(raw.participants.span(), "at least one participant"));
    }
    if let Some(p) = participants.iter().find(|p| {
        p.is_empty()
            || !p
                .chars()
                .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_')
    }) {
        return Err(at(
            raw.participants.span(),
            &format!("participant code {p:?}: use letters, digits, '-' or '_' (it names a folder)"),
        ));
    }
    if has_duplicates(participants.iter()) {
        return Err(at(
            raw.participants.span(),
            "participant codes must be unique",
        ));
    }
    if raw.conditions.get_ref().is_empty() {
        return Err(at(raw.conditions.span(), "at least one condition"));
    }
    let mut conditions = Vec::new();
    for c in raw.conditions.into_inner() {
        let eps_nm = match &c.eps_nm {
            Some(v) if !(v.get_ref().is_finite() && *v.get_ref() >= 0.0) => {
                return Err(at(
                    v.span(),
                    &format!("must be finite and >= 0, got {}", v.get_ref()),
                ));
            }
            Some(v) => *v.get_ref(),
            None => 0.1,
        };
        let z_a = match &c.z_a {
            Some(z) => {
                let v = z.get_ref();
                if ![v.b_nms_per_rad, v.k_nm_per_rad]
                    .iter()
                    .all(|x| x.is_finite() && *x >= 0.0)
                {
                    return Err(at(z.span(), "B and K must be finite and >= 0"));
                }
                *v
            }
            None => PAPER_Z_A,
        };
        if let Some(m) = name_problem(c.name.get_ref()) {
            return Err(at(c.name.span(), &m));
        }
        conditions.push(Condition {
            name: c.name.into_inner(),
            kind: c.kind,
            eps_nm,
            solver: c.solver.unwrap_or(Solver::Clamp),
            z_a,
        });
    }
    if has_duplicates(conditions.iter().map(|c| &c.name)) {
        return Err(Located::in_file(shown, "condition names must be unique"));
    }
    if raw.scenarios.get_ref().is_empty() {
        return Err(at(raw.scenarios.span(), "at least one scenario"));
    }
    let mut scenarios = Vec::new();
    for s in raw.scenarios.into_inner() {
        if let Some(m) = name_problem(s.name.get_ref()) {
            return Err(at(s.name.span(), &m));
        }
        let source = match (&s.script, &s.drive) {
            (Some(script), None) => {
                let written = script.get_ref();
                let as_path = base.join(written);
                // A relative file is found next to the protocol; otherwise a paper name.
                let resolved = if Path::new(written).is_absolute() || !as_path.is_file() {
                    written.clone()
                } else {
                    as_path.display().to_string()
                };
                crate::intent::script::load(&resolved)
                    .map_err(|e| at(script.span(), &format!("{e:#}")))?;
                ScenarioSource::Script(resolved)
            }
            (None, Some(drive)) => {
                let path = base.join(drive.get_ref());
                let shown_path = path.display().to_string();
                let text = std::fs::read_to_string(&path)
                    .map_err(|e| at(drive.span(), &format!("reading {shown_path}: {e}")))?;
                let dir = path.parent().unwrap_or(Path::new(".")).to_path_buf();
                let scn = hsc_drive::Scenario::from_toml(&text, &shown_path, |f| {
                    std::fs::read_to_string(dir.join(f))
                })
                .map_err(|e| at(drive.span(), &e.to_string()))?;
                ScenarioSource::Drive {
                    path: shown_path,
                    duration_s: scn.duration_s,
                }
            }
            _ => {
                return Err(at(
                    s.name.span(),
                    "a scenario needs exactly one of script (an intent script) and drive (a \
                     drive scenario for hsc-drive)",
                ));
            }
        };
        scenarios.push(Scenario {
            name: s.name.into_inner(),
            source,
        });
    }
    let simulated = match raw.simulated_participants {
        Some(sp) => {
            let span = sp.span();
            let sp = sp.into_inner();
            if let Some(n) = &sp.nominal {
                n.validate().map_err(|e| {
                    at(
                        span.clone(),
                        &format!("simulated_participants.nominal: {e}"),
                    )
                })?;
            }
            if let Some(key) = sp.spread.invalid_key() {
                return Err(at(
                    span,
                    &format!("simulated_participants.spread.{key}: must be finite and >= 0"),
                ));
            }
            Some(SimulatedParticipants {
                nominal: sp.nominal,
                spread: sp.spread,
            })
        }
        None => None,
    };
    if has_duplicates(scenarios.iter().map(|s| &s.name)) {
        return Err(Located::in_file(shown, "scenario names must be unique"));
    }
    let repetitions = match &raw.repetitions {
        Some(r) if *r.get_ref() == 0 => return Err(at(r.span(), "must be >= 1")),
        Some(r) => *r.get_ref(),
        None => 1,
    };
    let cells = conditions.len() * scenarios.len();
    if cells > MAX_CELLS {
        return Err(Located::in_file(
            shown,
            format!(
                "{cells} condition x scenario cells; at most {MAX_CELLS} (a Latin square over \
                 them is cells x cells)"
            ),
        ));
    }
    let total = cells as u64 * participants.len() as u64 * u64::from(repetitions);
    if total > MAX_TRIALS {
        return Err(Located::in_file(
            shown,
            format!("{total} trials (cells x participants x repetitions); at most {MAX_TRIALS}"),
        ));
    }
    let rest_s = match &raw.rest_s {
        Some(v) if !(v.get_ref().is_finite() && *v.get_ref() >= 0.0) => {
            return Err(at(
                v.span(),
                &format!("must be finite and >= 0, got {}", v.get_ref()),
            ));
        }
        Some(v) => *v.get_ref(),
        None => 0.0,
    };
    let trial_s = raw
        .trial_s
        .as_ref()
        .map(|v| positive(v, "trial_s"))
        .transpose()?;
    let rehearse_trial_s = raw
        .rehearse_trial_s
        .as_ref()
        .map(|v| positive(v, "rehearse_trial_s"))
        .transpose()?
        .unwrap_or(DEFAULT_REHEARSE_TRIAL_S);
    let envelope = Envelope {
        torque_max_nm: positive(&raw.envelope.torque_max_nm, "torque_max_nm")?,
        k_a_max_nm_per_rad: positive(&raw.envelope.k_a_max_nm_per_rad, "k_a_max_nm_per_rad")?,
        b_a_max_nms_per_rad: positive(&raw.envelope.b_a_max_nms_per_rad, "b_a_max_nms_per_rad")?,
    };
    Ok(Protocol {
        name: raw.name.unwrap_or_else(|| "protocol".to_string()),
        session: raw.session.unwrap_or_else(|| "session".to_string()),
        participants,
        conditions,
        scenarios,
        repetitions,
        order: raw.order,
        seed: raw.seed.unwrap_or(0),
        rest_s,
        trial_s,
        rehearse_trial_s,
        envelope,
        text_hash: fnv1a_hex(text.as_bytes()),
        simulated,
    })
}

/// What is wrong with a condition or scenario name, if anything (it names folders).
fn name_problem(name: &str) -> Option<String> {
    let ok = !name.is_empty()
        && name
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
    (!ok).then(|| format!("name {name:?}: use letters, digits, '-' or '_' (it names folders)"))
}

fn has_duplicates<'a>(items: impl Iterator<Item = &'a String>) -> bool {
    let mut seen = std::collections::HashSet::new();
    items.into_iter().any(|i| !seen.insert(i))
}
