//! The script file as written: strict raw structs (`deny_unknown_fields`, spans kept) that
//! [`super::script`] validates. Nothing here judges values; it only keeps where they were.

use serde::Deserialize;
use toml::Spanned;

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawScript {
    pub name: Option<Spanned<String>>,
    pub ts_s: Option<Spanned<f64>>,
    pub np: Option<Spanned<i64>>,
    pub duration_s: Option<Spanned<f64>>,
    pub human: Option<Spanned<RawHuman>>,
    pub automation: Option<Spanned<RawAutomation>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawHuman {
    pub path: Spanned<RawPath>,
    pub k_h: Spanned<RawProfile>,
    pub b_h: Option<Spanned<RawProfile>>,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawAutomation {
    pub path: Spanned<RawPath>,
}

/// One path table: `kind` picks the shape, the other keys are its parameters.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawPath {
    pub kind: Spanned<String>,
    pub amplitude_rad: Option<Spanned<f64>>,
    pub period_s: Option<Spanned<f64>>,
    pub phase_rad: Option<Spanned<f64>>,
    pub offset_rad: Option<Spanned<f64>>,
    pub time_s: Option<Spanned<f64>>,
    pub before_rad: Option<Spanned<f64>>,
    pub after_rad: Option<Spanned<f64>>,
    pub start_s: Option<Spanned<f64>>,
    pub end_s: Option<Spanned<f64>>,
    pub from_rad: Option<Spanned<f64>>,
    pub to_rad: Option<Spanned<f64>>,
    pub points: Option<Spanned<Vec<[f64; 2]>>>,
    pub duration_s: Option<Spanned<f64>>,
    pub c: Option<Spanned<f64>>,
    pub file: Option<Spanned<String>>,
    pub time_column: Option<Spanned<String>>,
    pub angle_column: Option<Spanned<String>>,
}

/// K_H or B_H: a constant, a list of switch points, or a CSV time table.
#[derive(Debug, Deserialize)]
#[serde(untagged)]
pub enum RawProfile {
    Constant(f64),
    Entries(Vec<Spanned<RawEntry>>),
    Csv(RawProfileCsv),
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawEntry {
    pub from_s: Option<f64>,
    pub from_step: Option<i64>,
    pub value: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RawProfileCsv {
    pub file: String,
    pub time_column: Option<String>,
    pub value_column: String,
}
