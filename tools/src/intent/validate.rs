//! Script validation: raw structs (`super::raw`) → [`Script`], each problem located at the
//! key that caused it (`file:line:col: field: message`). Shapes are checked by hsc-control's own
//! `Intent::check` and `Profile::check`; this adds the script's kinds (`csv`, `scaled_human`),
//! K_H/B_H forms and the daemon's ranges.

use std::ops::Range;
use std::path::Path;

use hsc_control::located::{Located, Locator};
use hsc_control::scenario::{AutomationIntent, Intent, Profile, ProfileEntry, Switch};
use toml::Spanned;

use super::raw::{RawPath, RawProfile, RawScript};
use super::script::{
    HumanScript, MAX_B_H_NMS_PER_RAD, MAX_K_H_NM_PER_RAD, MAX_NP, MAX_TS_S, Script,
};
use super::table;

pub(super) struct Ctx<'a> {
    pub locator: Locator<'a>,
    pub base: &'a Path,
}

impl Ctx<'_> {
    pub fn at(&self, span: Range<usize>, field: &str, message: &str) -> Located {
        self.locator.at(span, field, message)
    }

    pub fn script(&self, raw: RawScript, stem: &str) -> Result<Script, Located> {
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
                "",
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
    ) -> Result<AutomationIntent, Located> {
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
                .map_err(|e| self.at(file.span(), &format!("{field}.file"), &e.to_string()))?;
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
        // hsc-control names the offending parameter: point at that key.
        intent
            .check()
            .map_err(|e| match present.iter().find(|(n, _)| *n == e.param) {
                Some((n, s)) => self.at(s.clone(), &format!("{field}.{n}"), &e.problem),
                None => self.at(raw.span(), field, &e.to_string()),
            })?;
        Ok(AutomationIntent::Own { intent })
    }

    /// K_H or B_H: a constant, switch points (`from_s` or `from_step`), or a CSV time table.
    fn profile(
        &self,
        raw: &Spanned<RawProfile>,
        field: &str,
        max: f64,
    ) -> Result<Profile, Located> {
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
                    p.check().map_err(|e| at(&e.to_string()))?;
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
                .map_err(|e| self.at(raw.span(), &format!("{field}.file"), &e.to_string()))?;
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
