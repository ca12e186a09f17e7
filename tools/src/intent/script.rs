//! The validated script: the human's path with K_H and B_H over time, the automation's path,
//! and the script's own Ts, Np and length. Loaded from an hsc-intent script TOML (format in
//! tools/docs/hsc-intent.md), from any scenario TOML `hsc-control` accepts, or from a paper
//! scenario by name. The shapes and profiles are `hsc-control`'s own ([`Intent`], [`Profile`],
//! [`AutomationIntent`]); this file only reads and checks them.

use std::ops::Range;
use std::path::Path;

use hsc_control::Scenario;
use hsc_control::scenario::{
    AutomationIntent, Intent, PAPER_RUN_NAMES, Profile, ProfileEntry, Switch, paper_run,
};
use toml::Spanned;

use super::raw::{RawPath, RawProfile, RawScript};
use super::table;
use crate::cli::InvalidInput;

/// Names accepted besides the paper's run names, as `hscd --sim-scenario` spells them.
pub const PAPER_ALIASES: [(&str, &str); 2] =
    [("paper-coop", "fig3_eps0.1"), ("paper-noncoop", "fig4")];

/// Largest Np accepted (the daemon's `controller.np` range).
pub const MAX_NP: usize = 500;
/// Largest Ts accepted, s (the daemon refuses a coarser preview spacing).
pub const MAX_TS_S: f64 = 10.0;
/// Largest scripted K_H, N·m/rad, and B_H, N·m·s/rad (what the daemon accepts).
pub const MAX_K_H_NM_PER_RAD: f64 = 1000.0;
pub const MAX_B_H_NMS_PER_RAD: f64 = 100.0;

/// The human side: the path theta_H(t) and the impedance the simulated human acts through.
#[derive(Debug, Clone, PartialEq)]
pub struct HumanScript {
    pub path: Intent,
    pub k_h: Profile,
    pub b_h: Profile,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Script {
    pub name: String,
    /// The script's Ts and Np, if it names them (`--ts`/`--np` override; else 0.1 / 20).
    pub ts_s: Option<f64>,
    pub np: Option<usize>,
    /// Script length, s: where `--loop` wraps and past which the path holds its end value.
    pub length_s: Option<f64>,
    pub human: Option<HumanScript>,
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
        return parse(&text, arg, &stem, base).map_err(|m| InvalidInput(m).into());
    }
    let run = PAPER_ALIASES
        .iter()
        .find(|(alias, _)| *alias == arg)
        .map_or(arg, |(_, run)| run);
    match paper_run(run) {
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
pub fn parse(text: &str, shown: &str, stem: &str, base: &Path) -> Result<Script, String> {
    // A scenario file has top-level human_intent/automation_intent; a script has tables.
    if let Ok(table) = text.parse::<toml::Table>()
        && (table.contains_key("human_intent") || table.contains_key("automation_intent"))
    {
        return Scenario::from_toml_str(text, shown)
            .map(|sc| Script::from_scenario(&sc))
            .map_err(|e| match e {
                // Name the field as script errors do (hsc-control's message has no field).
                hsc_control::ScenarioError::At {
                    line, col, message, ..
                } => {
                    let field = key_path_at(text, offset_of(text, line, col));
                    format!("{shown}:{line}:{col}: {field}: {message}")
                }
                other => other.to_string(),
            });
    }
    let cx = Ctx { text, shown, base };
    let raw: RawScript = toml::from_str(text).map_err(|e| {
        let span = e.span().unwrap_or(0..0);
        let field = key_path_at(text, span.start);
        cx.at(span, &field, e.message().trim_end())
    })?;
    cx.script(raw, stem)
}

struct Ctx<'a> {
    text: &'a str,
    shown: &'a str,
    base: &'a Path,
}

impl Ctx<'_> {
    fn at(&self, span: Range<usize>, field: &str, message: &str) -> String {
        let (line, col) = line_col(self.text, span.start);
        format!("{}:{line}:{col}: {field}: {message}", self.shown)
    }

    fn script(&self, raw: RawScript, stem: &str) -> Result<Script, String> {
        let name = raw
            .name
            .map_or_else(|| stem.to_string(), Spanned::into_inner);
        let ts_s = match &raw.ts_s {
            Some(s) => {
                let v = *s.get_ref();
                if !(v.is_finite() && v > 0.0 && v <= MAX_TS_S) {
                    return Err(self.at(
                        s.span(),
                        "ts_s",
                        &format!("must be in (0, {MAX_TS_S}] s, got {v}"),
                    ));
                }
                Some(v)
            }
            None => None,
        };
        let np = match &raw.np {
            Some(s) => {
                let v = *s.get_ref();
                match usize::try_from(v) {
                    Ok(n) if (1..=MAX_NP).contains(&n) => Some(n),
                    _ => {
                        return Err(self.at(
                            s.span(),
                            "np",
                            &format!("must be in 1..={MAX_NP}, got {v}"),
                        ));
                    }
                }
            }
            None => None,
        };
        let length_s = match &raw.duration_s {
            Some(s) => {
                let v = *s.get_ref();
                if !(v.is_finite() && v > 0.0) {
                    return Err(self.at(
                        s.span(),
                        "duration_s",
                        &format!("must be finite and > 0, got {v}"),
                    ));
                }
                Some(v)
            }
            None => None,
        };
        if raw.human.is_none() && raw.automation.is_none() {
            return Err(self.at(
                0..0,
                "(top level)",
                "a script needs a [human] table, an [automation] table, or both",
            ));
        }
        let human = match &raw.human {
            Some(h) => {
                let h = h.get_ref();
                let AutomationIntent::Own { intent: path } =
                    self.path(&h.path, "human.path", false)?
                else {
                    return Err(self.at(
                        h.path.span(),
                        "human.path",
                        "a human path cannot be scaled",
                    ));
                };
                let k_h = self.profile(&h.k_h, "human.k_h", MAX_K_H_NM_PER_RAD)?;
                let b_h = match &h.b_h {
                    Some(b) => self.profile(b, "human.b_h", MAX_B_H_NMS_PER_RAD)?,
                    None => Profile::constant(0.01),
                };
                Some(HumanScript { path, k_h, b_h })
            }
            None => None,
        };
        let automation = match &raw.automation {
            Some(a) => {
                let a = a.get_ref();
                let path = self.path(&a.path, "automation.path", true)?;
                if matches!(path, AutomationIntent::ScaledHuman { .. }) && human.is_none() {
                    return Err(self.at(
                        a.path.get_ref().kind.span(),
                        "automation.path.kind",
                        "`scaled_human` needs a [human] path to scale",
                    ));
                }
                Some(path)
            }
            None => None,
        };
        Ok(Script {
            name,
            ts_s,
            np,
            length_s,
            human,
            automation,
        })
    }

    /// One path table → an intent shape (`Own`), or `ScaledHuman` for the automation.
    fn path(
        &self,
        raw: &Spanned<RawPath>,
        field: &str,
        automation: bool,
    ) -> Result<AutomationIntent, String> {
        let r = raw.get_ref();
        let span = |s: &Option<Spanned<f64>>| s.as_ref().map(Spanned::span);
        let present: Vec<(&str, Range<usize>)> = [
            ("amplitude_rad", span(&r.amplitude_rad)),
            ("period_s", span(&r.period_s)),
            ("phase_rad", span(&r.phase_rad)),
            ("offset_rad", span(&r.offset_rad)),
            ("time_s", span(&r.time_s)),
            ("before_rad", span(&r.before_rad)),
            ("after_rad", span(&r.after_rad)),
            ("start_s", span(&r.start_s)),
            ("end_s", span(&r.end_s)),
            ("from_rad", span(&r.from_rad)),
            ("to_rad", span(&r.to_rad)),
            ("points", r.points.as_ref().map(Spanned::span)),
            ("duration_s", span(&r.duration_s)),
            ("c", span(&r.c)),
            ("file", r.file.as_ref().map(Spanned::span)),
            ("time_column", r.time_column.as_ref().map(Spanned::span)),
            ("angle_column", r.angle_column.as_ref().map(Spanned::span)),
        ]
        .into_iter()
        .filter_map(|(n, s)| s.map(|s| (n, s)))
        .collect();
        let kind = r.kind.get_ref().as_str();
        let allowed: &[&str] = match kind {
            "sine" => &["amplitude_rad", "period_s", "phase_rad", "offset_rad"],
            "step" => &["time_s", "before_rad", "after_rad"],
            "ramp" => &["start_s", "end_s", "from_rad", "to_rad"],
            "table" => &["points"],
            "csv" => &["file", "time_column", "angle_column"],
            "lane_change" => &["start_s", "duration_s", "amplitude_rad"],
            "scaled_human" if automation => &["c"],
            _ => {
                let kinds = if automation {
                    "sine, step, ramp, table, csv, lane_change, scaled_human"
                } else {
                    "sine, step, ramp, table, csv, lane_change"
                };
                return Err(self.at(
                    r.kind.span(),
                    &format!("{field}.kind"),
                    &format!("unknown kind `{kind}` (expected one of {kinds})"),
                ));
            }
        };
        if let Some((name, s)) = present.iter().find(|(n, _)| !allowed.contains(n)) {
            return Err(self.at(
                s.clone(),
                &format!("{field}.{name}"),
                &format!(
                    "does not apply to kind `{kind}` (allowed: {})",
                    allowed.join(", ")
                ),
            ));
        }
        let get = |s: &Option<Spanned<f64>>| s.as_ref().map(|v| *v.get_ref());
        let need = |name: &str, v: &Option<Spanned<f64>>| {
            get(v).ok_or_else(|| {
                self.at(
                    raw.span(),
                    &format!("{field}.{name}"),
                    &format!("kind `{kind}` needs `{name}`"),
                )
            })
        };
        let intent = match kind {
            "sine" => Intent::Sine {
                amplitude_rad: need("amplitude_rad", &r.amplitude_rad)?,
                period_s: need("period_s", &r.period_s)?,
                phase_rad: get(&r.phase_rad).unwrap_or(0.0),
                offset_rad: get(&r.offset_rad).unwrap_or(0.0),
            },
            "step" => Intent::Step {
                time_s: need("time_s", &r.time_s)?,
                before_rad: get(&r.before_rad).unwrap_or(0.0),
                after_rad: need("after_rad", &r.after_rad)?,
            },
            "ramp" => Intent::Ramp {
                start_s: need("start_s", &r.start_s)?,
                end_s: need("end_s", &r.end_s)?,
                from_rad: get(&r.from_rad).unwrap_or(0.0),
                to_rad: need("to_rad", &r.to_rad)?,
            },
            "table" => Intent::Table {
                points: r
                    .points
                    .as_ref()
                    .ok_or_else(|| {
                        self.at(
                            raw.span(),
                            &format!("{field}.points"),
                            "kind `table` needs `points`",
                        )
                    })?
                    .get_ref()
                    .iter()
                    .map(|[t, a]| (*t, *a))
                    .collect(),
            },
            "csv" => {
                let file = r.file.as_ref().ok_or_else(|| {
                    self.at(
                        raw.span(),
                        &format!("{field}.file"),
                        "kind `csv` needs `file`",
                    )
                })?;
                let time_column = r
                    .time_column
                    .as_ref()
                    .map_or("t_s", |s| s.get_ref().as_str());
                let angle_column = r
                    .angle_column
                    .as_ref()
                    .map_or("angle_rad", |s| s.get_ref().as_str());
                let points = table::read_pairs(
                    &self.base.join(file.get_ref()),
                    file.get_ref(),
                    time_column,
                    angle_column,
                )
                .map_err(|m| self.at(file.span(), &format!("{field}.file"), &m))?;
                Intent::Table { points }
            }
            "lane_change" => Intent::LaneChange {
                start_s: need("start_s", &r.start_s)?,
                duration_s: need("duration_s", &r.duration_s)?,
                amplitude_rad: need("amplitude_rad", &r.amplitude_rad)?,
            },
            _ => {
                let c = need("c", &r.c)?;
                if !c.is_finite() {
                    let s = r.c.as_ref().map_or(raw.span(), Spanned::span);
                    return Err(self.at(
                        s,
                        &format!("{field}.c"),
                        &format!("must be finite, got {c}"),
                    ));
                }
                return Ok(AutomationIntent::ScaledHuman { c });
            }
        };
        // hsc-control names the offending parameter in backticks: point at that key.
        intent.check().map_err(|m| {
            let named = m.split('`').nth(1).unwrap_or("");
            match present.iter().find(|(n, _)| *n == named) {
                Some((n, s)) => {
                    let rest = m.split_once("` ").map_or(m.as_str(), |(_, r)| r);
                    self.at(s.clone(), &format!("{field}.{n}"), rest)
                }
                None => self.at(raw.span(), field, &m),
            }
        })?;
        Ok(AutomationIntent::Own { intent })
    }

    /// K_H or B_H: a constant, switch points (`from_s` or `from_step`), or a CSV time table.
    fn profile(&self, raw: &Spanned<RawProfile>, field: &str, max: f64) -> Result<Profile, String> {
        let in_range = |v: f64| v.is_finite() && (0.0..=max).contains(&v);
        let range_msg =
            |v: f64| format!("must be finite and in [0, {max}] (what the daemon accepts), got {v}");
        match raw.get_ref() {
            RawProfile::Constant(v) => {
                if !in_range(*v) {
                    return Err(self.at(raw.span(), field, &range_msg(*v)));
                }
                Ok(Profile::constant(*v))
            }
            RawProfile::Entries(list) => {
                let mut entries = Vec::new();
                for (i, e) in list.iter().enumerate() {
                    let r = e.get_ref();
                    let at = |m: &str| self.at(e.span(), &format!("{field}[{i}]"), m);
                    let from = match (r.from_s, r.from_step) {
                        (Some(t), None) => Switch::Time(t),
                        (None, Some(k)) => Switch::Step(
                            usize::try_from(k).map_err(|_| at("`from_step` must be >= 0"))?,
                        ),
                        _ => {
                            return Err(at(
                                "each entry needs exactly one of `from_s`, `from_step`",
                            ));
                        }
                    };
                    if !in_range(r.value) {
                        return Err(at(&format!("value {}", range_msg(r.value))));
                    }
                    entries.push(ProfileEntry {
                        from,
                        value: r.value,
                    });
                    // Check the prefix so the error points at the first bad entry.
                    let p = Profile {
                        entries: entries.clone(),
                    };
                    p.check().map_err(|m| at(&m))?;
                }
                if entries.is_empty() {
                    return Err(self.at(raw.span(), field, "needs at least one entry"));
                }
                Ok(Profile { entries })
            }
            RawProfile::Csv(c) => {
                let time_column = c.time_column.as_deref().unwrap_or("t_s");
                let pairs = table::read_pairs(
                    &self.base.join(&c.file),
                    &c.file,
                    time_column,
                    &c.value_column,
                )
                .map_err(|m| self.at(raw.span(), &format!("{field}.file"), &m))?;
                let mut entries = Vec::with_capacity(pairs.len());
                for (i, (t, v)) in pairs.iter().enumerate() {
                    if !in_range(*v) {
                        return Err(self.at(
                            raw.span(),
                            &format!("{field}.file"),
                            &format!(
                                "{}: {}: at t = {t} s: {}",
                                c.file,
                                c.value_column,
                                range_msg(*v)
                            ),
                        ));
                    }
                    // The first row's value also holds before it (profiles start at time 0).
                    let from = if i == 0 {
                        Switch::Time(t.min(0.0))
                    } else {
                        Switch::Time(*t)
                    };
                    entries.push(ProfileEntry { from, value: *v });
                }
                Ok(Profile { entries })
            }
        }
    }
}

/// Byte offset → 1-based line and column (in characters).
pub fn line_col(text: &str, offset: usize) -> (usize, usize) {
    let before = text.get(..offset.min(text.len())).unwrap_or(text);
    let line = before.matches('\n').count() + 1;
    let col = before.rsplit('\n').next().map_or(0, |l| l.chars().count()) + 1;
    (line, col)
}

/// The dotted key at `offset` as far as the text shows it, for naming the field in TOML
/// errors: the last `[table]` header above, the key that opens the line, and the bare key
/// that starts at `offset` (for a key inside an inline table on that line).
pub fn key_path_at(text: &str, offset: usize) -> String {
    let offset = offset.min(text.len());
    let before = text.get(..offset).unwrap_or(text);
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    let line = text
        .get(line_start..)
        .and_then(|l| l.lines().next())
        .unwrap_or("");
    let ident = |s: &str| -> String {
        s.chars()
            .take_while(|c| c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.'))
            .collect()
    };
    let header_of = |l: &str| {
        let l = l.trim();
        l.starts_with('[').then(|| {
            l.trim_start_matches('[')
                .split(']')
                .next()
                .unwrap_or("")
                .trim()
                .to_string()
        })
    };
    if let Some(h) = header_of(line) {
        return h;
    }
    let mut parts: Vec<String> = Vec::new();
    if let Some(h) = text
        .get(..line_start)
        .unwrap_or("")
        .lines()
        .rev()
        .find_map(header_of)
    {
        parts.push(h);
    }
    let line_key = ident(line.trim_start());
    let here = ident(text.get(offset..).unwrap_or(""));
    if !line_key.is_empty() {
        parts.push(line_key.clone());
    }
    if !here.is_empty() && here != line_key {
        parts.push(here);
    }
    if parts.is_empty() {
        "(top level)".to_string()
    } else {
        parts.join(".")
    }
}

/// Byte offset of a 1-based line and column (in characters).
fn offset_of(text: &str, line: usize, col: usize) -> usize {
    let start: usize = text
        .split_inclusive('\n')
        .take(line.saturating_sub(1))
        .map(str::len)
        .sum();
    let rest = text.get(start..).unwrap_or("");
    start
        + rest
            .char_indices()
            .nth(col.saturating_sub(1))
            .map_or(rest.len(), |(i, _)| i)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_paths_name_tables_lines_and_inline_keys() {
        let t = "ts_s = 1\n[human]\npath = { kind = \"sine\", colour = 3 }\n[[x.y]]\n";
        assert_eq!(key_path_at(t, 0), "ts_s");
        let colour = t.find("colour").unwrap_or(0);
        assert_eq!(key_path_at(t, colour), "human.path.colour");
        assert_eq!(key_path_at(t, t.find("path").unwrap_or(0)), "human.path");
        assert_eq!(key_path_at(t, t.find("human").unwrap_or(0)), "human");
        assert_eq!(key_path_at(t, t.find("x.y").unwrap_or(0)), "x.y");
        assert_eq!(offset_of(t, 3, 1), t.find("path").unwrap_or(0));
        assert_eq!(line_col(t, colour), (3, 25));
        assert_eq!(offset_of(t, 3, 25), colour);
    }
}
