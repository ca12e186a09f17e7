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

/// K_H or B_H: a constant, a list of switch points, or a CSV time table. Deserialized by
/// hand rather than `untagged`, which would buffer the input and lose the entries' spans and
/// the unknown-field messages.
#[derive(Debug)]
pub enum RawProfile {
    Constant(f64),
    Entries(Vec<Spanned<RawEntry>>),
    Csv(RawProfileCsv),
}

impl<'de> Deserialize<'de> for RawProfile {
    fn deserialize<D: serde::Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        struct V;
        impl<'de> serde::de::Visitor<'de> for V {
            type Value = RawProfile;
            fn expecting(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
                f.write_str(
                    "a number, a list of { from_s | from_step, value } entries, or \
                     { file, value_column, [time_column] }",
                )
            }
            fn visit_f64<E: serde::de::Error>(self, v: f64) -> Result<RawProfile, E> {
                Ok(RawProfile::Constant(v))
            }
            fn visit_i64<E: serde::de::Error>(self, v: i64) -> Result<RawProfile, E> {
                Ok(RawProfile::Constant(v as f64))
            }
            fn visit_u64<E: serde::de::Error>(self, v: u64) -> Result<RawProfile, E> {
                Ok(RawProfile::Constant(v as f64))
            }
            fn visit_seq<A: serde::de::SeqAccess<'de>>(
                self,
                mut seq: A,
            ) -> Result<RawProfile, A::Error> {
                let mut out = Vec::new();
                while let Some(e) = seq.next_element()? {
                    out.push(e);
                }
                Ok(RawProfile::Entries(out))
            }
            fn visit_map<A: serde::de::MapAccess<'de>>(
                self,
                map: A,
            ) -> Result<RawProfile, A::Error> {
                RawProfileCsv::deserialize(serde::de::value::MapAccessDeserializer::new(map))
                    .map(RawProfile::Csv)
            }
        }
        d.deserialize_any(V)
    }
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
