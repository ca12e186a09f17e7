//! The validated script: the human's path with K_H and B_H over time, the automation's path,
//! and the script's own Ts, Np and length. Loaded from an hsc-intent script TOML (format in
//! tools/docs/hsc-intent.md), from any scenario TOML `hsc-control` accepts, or from a paper
//! scenario by name. The shapes and profiles are `hsc-control`'s own ([`Intent`], [`Profile`],
//! [`AutomationIntent`]); this file only reads and checks them.

use std::path::Path;

use hsc_control::located::{Located, Locator};
use hsc_control::scenario::{
    AutomationIntent, Intent, PAPER_RUN_NAMES, Profile, paper_run_or_alias,
};
use hsc_control::{Scenario, ScenarioError};

use super::raw::RawScript;
use super::validate::Ctx;
use crate::cli::InvalidInput;

/// Largest Np and Ts (s) accepted, and largest scripted K_H, N·m/rad, and B_H, N·m·s/rad: the
/// daemon's own limits (`controller.np`, `controller.ts_s`, its intent intake), taken from its
/// config crate so the two cannot drift.
pub use hsc_daemon_config::limits::{MAX_B_H_NMS_PER_RAD, MAX_K_H_NM_PER_RAD, MAX_NP, MAX_TS_S};

/// The human side: the path theta_H(t) and the impedance the simulated human acts through.
#[derive(Debug, Clone, PartialEq)]
pub struct HumanScript {
    /// θ_H(t), rad.
    pub path: Intent,
    /// K_H(t), N·m/rad.
    pub k_h: Profile,
    /// B_H(t), N·m·s/rad.
    pub b_h: Profile,
}

/// A validated script: what to send on each side, as functions of script time.
#[derive(Debug, Clone, PartialEq)]
pub struct Script {
    /// The script's `name`, else its file stem (or the paper scenario's name); part of the
    /// messages' default `source` (`hsc-intent NAME`).
    pub name: String,
    /// The script's Ts and Np, if it names them (`--ts`/`--np` override; else 0.1 / 20).
    pub ts_s: Option<f64>,
    /// The script's Np, if it names it.
    pub np: Option<usize>,
    /// Script length, s: where `--loop` wraps and past which the path holds its end value.
    pub length_s: Option<f64>,
    /// The human side (None: no HSC_HUMAN_INTENT is sent).
    pub human: Option<HumanScript>,
    /// The automation's θ_A(t) (None: no HSC_AUTOMATION_INTENT is sent).
    pub automation: Option<AutomationIntent>,
}

impl Script {
    /// theta_H at script time `t_s` (None without a human part).
    pub fn human_angle_rad(&self, t_s: f64) -> Option<f64> {
        self.human.as_ref().map(|h| h.path.angle_rad(t_s))
    }

    /// theta_A at script time `t_s` (None without an automation part).
    pub fn automation_angle_rad(&self, t_s: f64) -> Option<f64> {
        match self.automation.as_ref()? {
            AutomationIntent::ScaledHuman { c } => self.human_angle_rad(t_s).map(|a| c * a),
            AutomationIntent::Own { intent } => Some(intent.angle_rad(t_s)),
        }
    }

    /// (K_H, B_H) at controller sample `k` of spacing `ts_s`.
    pub fn z_h_at(&self, k: usize, ts_s: f64) -> Option<(f64, f64)> {
        self.human
            .as_ref()
            .map(|h| (h.k_h.value_at(k, ts_s), h.b_h.value_at(k, ts_s)))
    }

    /// A scenario as a script: its intents and profiles, its Ts and Np, steps·Ts long.
    pub fn from_scenario(sc: &Scenario) -> Self {
        Self {
            name: sc.name.clone(),
            ts_s: Some(sc.controller.ts_s),
            np: Some(sc.controller.np),
            length_s: Some(sc.steps as f64 * sc.controller.ts_s),
            human: Some(HumanScript {
                path: sc.human_intent.clone(),
                k_h: sc.k_h.clone(),
                b_h: sc.b_h.clone(),
            }),
            automation: Some(sc.automation_intent.clone()),
        }
    }
}

/// Loads `arg`: an existing file (script or scenario TOML), else a paper scenario name.
pub fn load(arg: &str) -> anyhow::Result<Script> {
    let path = Path::new(arg);
    if path.is_file() {
        let text = std::fs::read_to_string(path)
            .map_err(|e| anyhow::anyhow!("reading {}: {e}", path.display()))?;
        let base = path.parent().unwrap_or(Path::new("."));
        let stem = path
            .file_stem()
            .map_or_else(|| arg.to_string(), |s| s.to_string_lossy().into_owned());
        return parse(&text, arg, &stem, base).map_err(|e| InvalidInput(e.to_string()).into());
    }
    // The paper's run names and hscd's `--sim-scenario` aliases.
    match paper_run_or_alias(arg) {
        Some(sc) => {
            let mut s = Script::from_scenario(&sc);
            s.name = arg.to_string();
            Ok(s)
        }
        None => Err(InvalidInput(format!(
            "{arg}: no such file, and not a scenario name (paper-coop, paper-noncoop, {})",
            PAPER_RUN_NAMES.join(", ")
        ))
        .into()),
    }
}

/// Parses script or scenario TOML text; `shown` names it in errors, `stem` is the default
/// name, CSV files are relative to `base`. Errors read `shown:line:col: field: message`.
pub fn parse(text: &str, shown: &str, stem: &str, base: &Path) -> Result<Script, Located> {
    // A scenario file has top-level human_intent/automation_intent; a script has tables.
    if let Ok(table) = text.parse::<toml::Table>()
        && (table.contains_key("human_intent") || table.contains_key("automation_intent"))
    {
        return Scenario::from_toml_str(text, shown)
            .map(|sc| Script::from_scenario(&sc))
            .map_err(|e| match e {
                ScenarioError::At(located) => located,
                other => Located::in_file(shown, other.to_string()),
            });
    }
    let cx = Ctx {
        locator: Locator::new(shown, text),
        base,
    };
    let raw: RawScript = toml::from_str(text).map_err(|e| cx.locator.from_toml(&e))?;
    cx.script(raw, stem)
}
