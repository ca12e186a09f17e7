//! Field-by-field comparison of recorded and replayed daemon messages: each message decoded
//! with the generated type of its channel (fingerprint checked) and walked field by field with
//! the schema decoder ([`hsc_tools::schema`]), floats compared bit for bit.
//!
//! Left out ([`Policy::Host`], always): what the host's timing or the bus side decides, not
//! the loop — lateness, overruns, late ticks, solver time, the realtime grants, the bus
//! counters of HSC_STATUS (received, rejected, dropped, ignored, clipped, intent ages), queue
//! drops, the link statistics and the daemon's version string (a new build is the point of a
//! replay). [`Policy::Aligned`] also leaves out the bookkeeping that differs between two
//! sessions of the same inputs (ticks, stamps, seqs, trial id): for comparing a counterfactual
//! with another real session.

use std::collections::BTreeMap;

use hsc_lcmtypes::channels::names;
use hsc_lcmtypes::hsc::{authority_t, event_t, status_t, wheel_state_t};
use hsc_tools::schema::{Registry, Value};
use lcm::Message;

/// Which fields take part.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Policy {
    /// Everything the loop decides (verify).
    Host,
    /// ... minus ticks, stamps, seqs and trial ids (two sessions aligned message by message).
    Aligned,
}

/// Whether `field` of `channel` is left out under `policy`.
pub fn ignored(channel: &str, field: &str, policy: Policy) -> bool {
    let host = match channel {
        names::AUTHORITY => field == "solver_time_us",
        names::STATUS => {
            field.starts_with("lateness_")
                || field.starts_with("link_")
                || matches!(
                    field,
                    "overruns"
                        | "late_ticks"
                        | "realtime_flags"
                        | "version"
                        | "human_intent_age_ms"
                        | "automation_intent_age_ms"
                        | "trial_cmd_age_ms"
                        | "telemetry_dropped"
                )
                || field.ends_with("_received")
                || field.ends_with("_rejected")
                || field.ends_with("_dropped")
                || field.ends_with("_ignored")
                || field.ends_with("_clipped")
        }
        _ => false,
    };
    let bookkeeping = policy == Policy::Aligned
        && matches!(
            field,
            "utime" | "tick" | "scheduled_ns" | "actual_ns" | "seq" | "trial_id" | "cmd_seq"
        );
    host || bookkeeping
}

/// One differing field.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FieldDiff {
    /// The field's path in the message (`a.b[2]`: nested fields by `.`, array elements by `[i]`).
    pub field: String,
    /// Its value in the recording (first stream), as displayed.
    pub recorded: String,
    /// Its value in the replay (second stream), as displayed.
    pub replayed: String,
}

/// How two message streams first differ.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum DiffKind {
    /// Both decode; these compared fields differ (never empty).
    Fields(Vec<FieldDiff>),
    /// The recording has a message the replay did not publish.
    Missing,
    /// The replay published a message the recording does not have.
    Extra,
    /// A message that does not decode as its channel's type (the decoder's words).
    Undecodable(String),
}

/// The first difference on one channel.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Difference {
    /// The loop tick the message was published on (the recording's, for a missing one).
    pub tick: i64,
    /// The LCM channel.
    pub channel: &'static str,
    /// Index of the message within the channel's compared range.
    pub index: usize,
    /// What differs.
    pub kind: DiffKind,
    /// The message's fields as recorded (or replayed, for an extra one), for the report.
    pub message: String,
}

/// The outcome of comparing two sets of streams.
#[derive(Debug, Clone, PartialEq, Eq, Default)]
pub struct Comparison {
    /// Messages identical (in the compared fields) before the first difference, all channels.
    pub identical: u64,
    /// The earliest difference (lowest tick, then channel order); `None`: identical.
    pub first: Option<Difference>,
    /// The other channels' first differences on the same tick.
    pub also: Vec<Difference>,
}

/// A message stream: (tick, payload) in publishing order.
pub type Stream = Vec<(i64, Vec<u8>)>;

/// Compares channel by channel; the reported difference is the one at the earliest tick.
pub fn compare(
    recorded: &BTreeMap<&'static str, Stream>,
    replayed: &BTreeMap<&'static str, Stream>,
    policy: Policy,
) -> Comparison {
    let reg = match Registry::hsc() {
        Ok(r) => r,
        Err(e) => {
            return Comparison {
                identical: 0,
                also: Vec::new(),
                first: Some(Difference {
                    tick: 0,
                    channel: names::STATUS,
                    index: 0,
                    kind: DiffKind::Undecodable(format!("the hsc schemas: {e}")),
                    message: String::new(),
                }),
            };
        }
    };
    let empty = Vec::new();
    let mut channels: Vec<&'static str> = recorded.keys().chain(replayed.keys()).copied().collect();
    channels.sort_unstable();
    channels.dedup();
    let mut out = Comparison::default();
    let mut per_channel: Vec<(u64, Option<Difference>)> = Vec::new();
    for ch in channels {
        let a = recorded.get(ch).unwrap_or(&empty);
        let b = replayed.get(ch).unwrap_or(&empty);
        per_channel.push(compare_channel(&reg, ch, a, b, policy));
    }
    let first = per_channel
        .iter()
        .filter_map(|(_, d)| d.as_ref())
        .min_by_key(|d| d.tick)
        .cloned();
    out.also = per_channel
        .iter()
        .filter_map(|(_, d)| d.as_ref())
        .filter(|d| {
            first
                .as_ref()
                .is_some_and(|f| f.tick == d.tick && f.channel != d.channel)
        })
        .cloned()
        .collect();
    // Identical messages: on each channel, those before its own first difference.
    for (n, d) in &per_channel {
        out.identical += d.as_ref().map_or(*n, |d| d.index as u64);
    }
    out.first = first;
    out
}

fn compare_channel(
    reg: &Registry,
    channel: &'static str,
    recorded: &Stream,
    replayed: &Stream,
    policy: Policy,
) -> (u64, Option<Difference>) {
    let n = recorded.len().max(replayed.len());
    for i in 0..n {
        let d = match (recorded.get(i), replayed.get(i)) {
            (Some(a), Some(b)) => match diff_message(reg, channel, &a.1, &b.1, policy) {
                Ok(f) if f.is_empty() => continue,
                Ok(f) => Difference {
                    tick: a.0.min(b.0),
                    channel,
                    index: i,
                    kind: DiffKind::Fields(f),
                    message: describe(reg, &a.1),
                },
                Err(why) => Difference {
                    tick: a.0.min(b.0),
                    channel,
                    index: i,
                    kind: DiffKind::Undecodable(why.to_string()),
                    message: String::new(),
                },
            },
            (Some(a), None) => Difference {
                tick: a.0,
                channel,
                index: i,
                kind: DiffKind::Missing,
                message: describe(reg, &a.1),
            },
            (None, Some(b)) => Difference {
                tick: b.0,
                channel,
                index: i,
                kind: DiffKind::Extra,
                message: describe(reg, &b.1),
            },
            (None, None) => break,
        };
        return (i as u64, Some(d));
    }
    (n as u64, None)
}

/// A payload that is not its channel's generated type.
#[derive(Debug, thiserror::Error)]
#[error("{channel}: {source}")]
pub struct TypeError {
    /// The channel.
    pub channel: String,
    /// Why the generated type refused it.
    pub source: lcm::DecodeError,
}

/// Why two messages could not be compared.
#[derive(Debug, thiserror::Error)]
pub enum DiffError {
    /// The recorded message is not its channel's type.
    #[error("recorded {0}")]
    Recorded(TypeError),
    /// The replayed message is not its channel's type.
    #[error("replayed {0}")]
    Replayed(TypeError),
    /// The schema registry could not decode one of them.
    #[error(transparent)]
    Decode(#[from] hsc_tools::schema::DecodeError),
}

/// Checks the payload is its channel's generated type (fingerprint and size).
fn check_type(channel: &str, data: &[u8]) -> Result<(), TypeError> {
    let ok = match channel {
        names::WHEEL_STATE => wheel_state_t::decode(data).map(|_| ()),
        names::AUTHORITY => authority_t::decode(data).map(|_| ()),
        names::EVENT => event_t::decode(data).map(|_| ()),
        names::STATUS => status_t::decode(data).map(|_| ()),
        _ => Ok(()),
    };
    ok.map_err(|source| TypeError {
        channel: channel.to_string(),
        source,
    })
}

/// The differing fields of two messages of `channel` (empty: identical where compared).
pub fn diff_message(
    reg: &Registry,
    channel: &str,
    recorded: &[u8],
    replayed: &[u8],
    policy: Policy,
) -> Result<Vec<FieldDiff>, DiffError> {
    check_type(channel, recorded).map_err(DiffError::Recorded)?;
    check_type(channel, replayed).map_err(DiffError::Replayed)?;
    let (_, a) = reg.decode(recorded)?;
    let (_, b) = reg.decode(replayed)?;
    let mut out = Vec::new();
    walk(channel, "", &a, &b, policy, &mut out);
    Ok(out)
}

fn walk(channel: &str, path: &str, a: &Value, b: &Value, policy: Policy, out: &mut Vec<FieldDiff>) {
    match (a, b) {
        (Value::Struct(x), Value::Struct(y)) => {
            for ((name, va), (_, vb)) in x.fields.iter().zip(y.fields.iter()) {
                let p = if path.is_empty() {
                    name.to_string()
                } else {
                    format!("{path}.{name}")
                };
                if path.is_empty() && ignored(channel, name, policy) {
                    continue;
                }
                walk(channel, &p, va, vb, policy, out);
            }
        }
        (Value::Array(x), Value::Array(y)) if x.len() == y.len() => {
            for (i, (va, vb)) in x.iter().zip(y).enumerate() {
                walk(channel, &format!("{path}[{i}]"), va, vb, policy, out);
            }
        }
        _ => {
            let same = match (a, b) {
                (Value::F64(x), Value::F64(y)) => x.to_bits() == y.to_bits(),
                (Value::F32(x), Value::F32(y)) => x.to_bits() == y.to_bits(),
                _ => a == b,
            };
            if !same {
                out.push(FieldDiff {
                    field: path.to_string(),
                    recorded: scalar(a),
                    replayed: scalar(b),
                });
            }
        }
    }
}

/// A value as printed in reports: floats in shortest round-trip form.
pub fn scalar(v: &Value) -> String {
    match v {
        Value::F64(x) => format!("{x:?}"),
        Value::F32(x) => format!("{x:?}"),
        Value::I8(x) => x.to_string(),
        Value::I16(x) => x.to_string(),
        Value::I32(x) => x.to_string(),
        Value::I64(x) => x.to_string(),
        Value::Byte(x) => x.to_string(),
        Value::Bool(x) => x.to_string(),
        Value::Str(s) => format!("{s:?}"),
        Value::Array(a) => format!("[{} values]", a.len()),
        Value::Struct(s) => s.type_name.to_string(),
    }
}

/// `name=value` of every top-level field, for the report of a missing or extra message.
pub fn describe(reg: &Registry, data: &[u8]) -> String {
    match reg.decode(data) {
        Ok((_, Value::Struct(s))) => s
            .fields
            .iter()
            .map(|(n, v)| format!("{n}={}", scalar(v)))
            .collect::<Vec<_>>()
            .join(" "),
        Ok(_) => String::new(),
        Err(e) => format!("(undecodable: {e})"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn wheel(tick: i64, angle_rad: f64) -> Vec<u8> {
        wheel_state_t {
            tick,
            angle_rad,
            ..Default::default()
        }
        .encode()
        .unwrap_or_else(|e| panic!("{e}"))
    }

    #[test]
    fn the_first_difference_names_tick_channel_and_field() {
        let rec: Stream = (0..5).map(|t| (t, wheel(t, t as f64))).collect();
        let mut rep = rec.clone();
        rep[3] = (3, wheel(3, 3.5));
        let a = BTreeMap::from([("HSC_WHEEL_STATE", rec.clone())]);
        let b = BTreeMap::from([("HSC_WHEEL_STATE", rep)]);
        let c = compare(&a, &b, Policy::Host);
        assert_eq!(c.identical, 3);
        let d = c.first.unwrap_or_else(|| panic!("no difference"));
        assert_eq!((d.tick, d.channel), (3, "HSC_WHEEL_STATE"));
        assert_eq!(
            d.kind,
            DiffKind::Fields(vec![FieldDiff {
                field: "angle_rad".into(),
                recorded: "3.0".into(),
                replayed: "3.5".into()
            }])
        );
        let same = compare(&a, &a, Policy::Host);
        assert_eq!((same.identical, same.first), (5, None));
        assert!(same.also.is_empty());
        let mut short = rec.clone();
        short.pop();
        let c = compare(
            &a,
            &BTreeMap::from([("HSC_WHEEL_STATE", short)]),
            Policy::Host,
        );
        assert_eq!(
            c.first.map(|d| (d.tick, d.kind)),
            Some((4, DiffKind::Missing))
        );
    }

    #[test]
    fn host_timing_and_bus_counters_are_left_out() {
        assert!(ignored("HSC_STATUS", "lateness_p99_us", Policy::Host));
        assert!(ignored("HSC_STATUS", "human_intent_received", Policy::Host));
        assert!(ignored("HSC_AUTHORITY", "solver_time_us", Policy::Host));
        assert!(!ignored("HSC_STATUS", "config_hash", Policy::Host));
        assert!(!ignored("HSC_STATUS", "road_torque_age_ms", Policy::Host));
        assert!(!ignored("HSC_STATUS", "tick", Policy::Host));
        assert!(ignored("HSC_STATUS", "tick", Policy::Aligned));
        assert!(!ignored("HSC_WHEEL_STATE", "grip_force_n", Policy::Aligned));
    }
}
