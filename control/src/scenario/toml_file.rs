//! TOML scenarios: strict raw structs (`deny_unknown_fields`, spans kept), then validation into
//! a [`Scenario`] with `file:line:col` errors.
//!
//! ```toml
//! name = "my_run"
//! ts_s = 0.1            # optional; defaults are the paper's (spec §5)
//! steps = 300
//! np = 20
//! eps_nm = 0.1
//! lambda = 1e-6
//! solver = "clamp"      # or "bounded" (needs z_max)
//! sign_rule = "human_torque"  # or "human_else_automation" (README: spec alternatives)
//! z_max = { b_nms_per_rad = 1.0, k_nm_per_rad = 5.0 }
//! condition = "adaptive" # or "fixed" (Z_A stays at z_a0)
//! z_a0 = { b_nms_per_rad = 0.01, k_nm_per_rad = 1.0 }
//! human_intent = { kind = "sine", amplitude_rad = 0.3, period_s = 14.0 }
//! automation_intent = { kind = "scaled_human", c = -1.0 }
//! k_h = [ { from_step = 0, value = 1.0 }, { from_s = 8.0, value = 0.05 } ]   # one style per profile
//! b_h = [ { from_step = 0, value = 0.01 } ]
//! windows = [ { name = "P1", start_s = 0.0, end_s = 8.0 } ]   # end_inclusive = false default
//! [wheel]               # optional, any subset of WheelParams
//! j_sw_kgm2 = 0.1
//! ```
//! Intent kinds: `sine` (amplitude_rad, period_s, [phase_rad, offset_rad]), `step` (time_s,
//! after_rad, [before_rad]), `ramp` (start_s, end_s, to_rad, [from_rad]), `table` (points =
//! [[t_s, angle_rad], …]), `lane_change` (start_s, duration_s, amplitude_rad); the automation
//! may also use `scaled_human` (c).

use serde::Deserialize;
use std::ops::Range;
use toml::Spanned;

use super::{AutomationIntent, Intent, Profile, ProfileEntry, Scenario, ScenarioError, Switch};
use crate::located::Locator;
use crate::metrics::Window;
use crate::plant::WheelParams;
use crate::{Condition, ConfigError, Controller, ControllerConfig, Impedance, SignRule, Solver};

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    name: Option<String>,
    ts_s: Option<Spanned<f64>>,
    steps: Option<Spanned<usize>>,
    np: Option<Spanned<usize>>,
    eps_nm: Option<Spanned<f64>>,
    lambda: Option<Spanned<f64>>,
    alpha: Option<Spanned<f64>>,
    beta: Option<Spanned<f64>>,
    solver: Option<Spanned<Solver>>,
    z_max: Option<Spanned<Impedance>>,
    max_active_set_iterations: Option<Spanned<usize>>,
    max_bounded_iterations: Option<Spanned<usize>>,
    sign_rule: Option<SignRule>,
    condition: Option<Spanned<Condition>>,
    z_a0: Option<Spanned<Impedance>>,
    wheel: Option<Spanned<WheelParams>>,
    human_intent: Spanned<RawIntent>,
    automation_intent: Spanned<RawIntent>,
    k_h: Spanned<Vec<Spanned<RawEntry>>>,
    b_h: Option<Spanned<Vec<Spanned<RawEntry>>>>,
    windows: Option<Vec<Spanned<RawWindow>>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawIntent {
    kind: Spanned<String>,
    amplitude_rad: Option<f64>,
    period_s: Option<f64>,
    phase_rad: Option<f64>,
    offset_rad: Option<f64>,
    time_s: Option<f64>,
    before_rad: Option<f64>,
    after_rad: Option<f64>,
    start_s: Option<f64>,
    end_s: Option<f64>,
    from_rad: Option<f64>,
    to_rad: Option<f64>,
    points: Option<Vec<[f64; 2]>>,
    duration_s: Option<f64>,
    c: Option<f64>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawEntry {
    from_step: Option<usize>,
    from_s: Option<f64>,
    value: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawWindow {
    name: String,
    start_s: f64,
    end_s: f64,
    #[serde(default)]
    end_inclusive: bool,
}

/// Byte offset → 1-based line and column (columns count characters, not bytes). Shared by
/// every TOML reader in the workspace (daemon config, intent scripts, trial protocols) so
/// their `file:line:col` errors agree.
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let offset = offset.min(text.len());
    let before = text.get(..offset).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

/// Errors are keyed by the key their span lies in (the document's own spans).
struct Ctx<'a> {
    locator: Locator<'a>,
}

impl Ctx<'_> {
    fn err(&self, span: Range<usize>, message: impl Into<String>) -> ScenarioError {
        ScenarioError::At(self.locator.spanned(span, message))
    }
}

pub(super) fn parse(text: &str, source: &str) -> Result<Scenario, ScenarioError> {
    let cx = Ctx {
        locator: Locator::new(source, text),
    };
    let raw: RawScenario = toml::from_str(text).map_err(|e| cx.locator.from_toml(&e))?;
    let d = ControllerConfig::default();
    let get = |v: &Option<Spanned<f64>>, default: f64| v.as_ref().map_or(default, |s| *s.get_ref());
    let span_of = |v: &Option<Spanned<f64>>| v.as_ref().map_or(0..0, |s| s.span());
    let cfg = ControllerConfig {
        ts_s: get(&raw.ts_s, d.ts_s),
        np: raw.np.as_ref().map_or(d.np, |s| *s.get_ref()),
        eps_nm: get(&raw.eps_nm, d.eps_nm),
        lambda: get(&raw.lambda, d.lambda),
        alpha: get(&raw.alpha, d.alpha),
        beta: get(&raw.beta, d.beta),
        solver: raw.solver.as_ref().map_or(d.solver, |s| *s.get_ref()),
        z_max: raw.z_max.as_ref().map(|s| *s.get_ref()),
        max_active_set_iterations: raw
            .max_active_set_iterations
            .as_ref()
            .map_or(d.max_active_set_iterations, |s| *s.get_ref()),
        max_bounded_iterations: raw
            .max_bounded_iterations
            .as_ref()
            .map_or(d.max_bounded_iterations, |s| *s.get_ref()),
        compare_solvers: false,
        sign_rule: raw.sign_rule.unwrap_or_default(),
    };
    // Locate every controller-config problem at the key that caused it.
    if let Err(e) = Controller::new(cfg) {
        let span = match &e {
            ConfigError::Ts(_) => span_of(&raw.ts_s),
            ConfigError::Np => raw.np.as_ref().map_or(0..0, |s| s.span()),
            ConfigError::Eps(_) => span_of(&raw.eps_nm),
            ConfigError::Lambda(_) => span_of(&raw.lambda),
            ConfigError::Dynamics { .. } => raw
                .alpha
                .as_ref()
                .or(raw.beta.as_ref())
                .or(raw.ts_s.as_ref())
                .map_or(0..0, |s| s.span()),
            ConfigError::BoundedNeedsZMax => raw.solver.as_ref().map_or(0..0, |s| s.span()),
            ConfigError::ZMax(_) => raw.z_max.as_ref().map_or(0..0, |s| s.span()),
            ConfigError::Iterations => raw
                .max_active_set_iterations
                .as_ref()
                .or(raw.max_bounded_iterations.as_ref())
                .map_or(0..0, |s| s.span()),
        };
        return Err(cx.err(span, e.to_string()));
    }
    let steps = raw.steps.as_ref().map_or(300, |s| *s.get_ref());
    if steps == 0 {
        return Err(cx.err(
            raw.steps.as_ref().map_or(0..0, |s| s.span()),
            "steps must be >= 1",
        ));
    }
    let human = intent(&cx, &raw.human_intent, false)?;
    let automation = match intent(&cx, &raw.automation_intent, true)? {
        Kind::Scaled(c) => AutomationIntent::ScaledHuman { c },
        Kind::Plain(i) => AutomationIntent::Own { intent: i },
    };
    let Kind::Plain(human) = human else {
        return Err(cx.err(raw.human_intent.span(), "unreachable: scaled human intent"));
    };
    let k_h = profile(&cx, &raw.k_h)?;
    let b_h = match &raw.b_h {
        Some(p) => profile(&cx, p)?,
        None => Profile::constant(0.01),
    };
    let z_a0 = raw
        .z_a0
        .as_ref()
        .map_or(Impedance::new(0.01, 1.0), |s| *s.get_ref());
    if let Some(s) = &raw.z_a0 {
        if !(z_a0.is_finite() && z_a0.b_nms_per_rad >= 0.0 && z_a0.k_nm_per_rad >= 0.0) {
            return Err(cx.err(s.span(), "z_a0 entries must be finite and >= 0"));
        }
    }
    let mut windows = Vec::new();
    for w in raw.windows.iter().flatten() {
        let r = w.get_ref();
        let win = Window {
            name: r.name.clone(),
            start_s: r.start_s,
            end_s: r.end_s,
            end_inclusive: r.end_inclusive,
        };
        win.check()
            .map_err(|m| cx.err(w.span(), format!("window `{}`: {m}", r.name)))?;
        windows.push(win);
    }
    let scenario = Scenario {
        name: raw.name.unwrap_or_else(|| source.to_string()),
        controller: cfg,
        steps,
        wheel: raw
            .wheel
            .as_ref()
            .map_or_else(WheelParams::default, |w| *w.get_ref()),
        human_intent: human,
        automation_intent: automation,
        k_h,
        b_h,
        condition: raw
            .condition
            .as_ref()
            .map_or(Condition::Adaptive, |c| *c.get_ref()),
        z_a0,
        windows,
    };
    // Anything left (wheel parameters) is reported at the table that holds it.
    scenario.validate().map_err(|e| {
        let span = raw.wheel.as_ref().map_or(0..0, |w| w.span());
        cx.err(span, e.to_string())
    })?;
    Ok(scenario)
}

enum Kind {
    Plain(Intent),
    Scaled(f64),
}

fn intent(cx: &Ctx<'_>, raw: &Spanned<RawIntent>, automation: bool) -> Result<Kind, ScenarioError> {
    let r = raw.get_ref();
    let kind = r.kind.get_ref().as_str();
    let at = || raw.span();
    let fields: [(&str, bool); 14] = [
        ("amplitude_rad", r.amplitude_rad.is_some()),
        ("period_s", r.period_s.is_some()),
        ("phase_rad", r.phase_rad.is_some()),
        ("offset_rad", r.offset_rad.is_some()),
        ("time_s", r.time_s.is_some()),
        ("before_rad", r.before_rad.is_some()),
        ("after_rad", r.after_rad.is_some()),
        ("start_s", r.start_s.is_some()),
        ("end_s", r.end_s.is_some()),
        ("from_rad", r.from_rad.is_some()),
        ("to_rad", r.to_rad.is_some()),
        ("points", r.points.is_some()),
        ("duration_s", r.duration_s.is_some()),
        ("c", r.c.is_some()),
    ];
    let allowed: &[&str] = match kind {
        "sine" => &["amplitude_rad", "period_s", "phase_rad", "offset_rad"],
        "step" => &["time_s", "before_rad", "after_rad"],
        "ramp" => &["start_s", "end_s", "from_rad", "to_rad"],
        "table" => &["points"],
        "lane_change" => &["start_s", "duration_s", "amplitude_rad"],
        "scaled_human" if automation => &["c"],
        _ => {
            let kinds = if automation {
                "sine, step, ramp, table, lane_change, scaled_human"
            } else {
                "sine, step, ramp, table, lane_change"
            };
            return Err(cx.err(
                r.kind.span(),
                format!("unknown intent kind `{kind}` (expected one of {kinds})"),
            ));
        }
    };
    if let Some((f, _)) = fields.iter().find(|(f, set)| *set && !allowed.contains(f)) {
        return Err(cx.err(
            at(),
            format!(
                "field `{f}` does not apply to intent kind `{kind}` (allowed: {})",
                allowed.join(", ")
            ),
        ));
    }
    let need = |name: &str, v: Option<f64>| {
        v.ok_or_else(|| cx.err(at(), format!("intent kind `{kind}` needs `{name}`")))
    };
    let i = match kind {
        "sine" => Intent::Sine {
            amplitude_rad: need("amplitude_rad", r.amplitude_rad)?,
            period_s: need("period_s", r.period_s)?,
            phase_rad: r.phase_rad.unwrap_or(0.0),
            offset_rad: r.offset_rad.unwrap_or(0.0),
        },
        "step" => Intent::Step {
            time_s: need("time_s", r.time_s)?,
            before_rad: r.before_rad.unwrap_or(0.0),
            after_rad: need("after_rad", r.after_rad)?,
        },
        "ramp" => Intent::Ramp {
            start_s: need("start_s", r.start_s)?,
            end_s: need("end_s", r.end_s)?,
            from_rad: r.from_rad.unwrap_or(0.0),
            to_rad: need("to_rad", r.to_rad)?,
        },
        "table" => Intent::Table {
            points: r
                .points
                .as_ref()
                .ok_or_else(|| cx.err(at(), "intent kind `table` needs `points`"))?
                .iter()
                .map(|[t, a]| (*t, *a))
                .collect(),
        },
        "lane_change" => Intent::LaneChange {
            start_s: need("start_s", r.start_s)?,
            duration_s: need("duration_s", r.duration_s)?,
            amplitude_rad: need("amplitude_rad", r.amplitude_rad)?,
        },
        _ => {
            let c = need("c", r.c)?;
            if !c.is_finite() {
                return Err(cx.err(at(), "`c` must be finite"));
            }
            return Ok(Kind::Scaled(c));
        }
    };
    i.check().map_err(|m| cx.err(at(), m.to_string()))?;
    Ok(Kind::Plain(i))
}

fn profile(cx: &Ctx<'_>, raw: &Spanned<Vec<Spanned<RawEntry>>>) -> Result<Profile, ScenarioError> {
    let mut entries = Vec::new();
    for e in raw.get_ref() {
        let r = e.get_ref();
        let from = match (r.from_step, r.from_s) {
            (Some(k), None) => Switch::Step(k),
            (None, Some(t)) => Switch::Time(t),
            _ => {
                return Err(cx.err(
                    e.span(),
                    "each entry needs exactly one of `from_step`, `from_s`",
                ));
            }
        };
        entries.push(ProfileEntry {
            from,
            value: r.value,
        });
        // Check the prefix so the error points at the first bad entry.
        let p = Profile {
            entries: entries.clone(),
        };
        if let Err(m) = p.check() {
            return Err(cx.err(e.span(), m.to_string()));
        }
    }
    if entries.is_empty() {
        return Err(cx.err(raw.span(), "profile must have at least one entry"));
    }
    Ok(Profile { entries })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn line_col_counts_from_one() {
        let t = "a = 1\nbb = 2\n";
        assert_eq!(line_col(t, 0), (1, 1));
        assert_eq!(line_col(t, 6), (2, 1));
        assert_eq!(line_col(t, 11), (2, 6));
    }
}
