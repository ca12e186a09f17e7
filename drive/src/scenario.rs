//! A drive scenario: the TOML file `hsc-drive run` and `hsc-trial` load.
//!
//! ```toml
//! name = "curvy-coop"
//! duration_s = 60.0
//!
//! [track]                         # see track::build: segments, or file = "x.csv" / JOAN
//! closed = false
//! lanes = { count = 2, width_m = 3.5 }
//! [[track.segment]]
//! straight = { length_m = 100.0 }
//!
//! [speed]                         # constant_m_s, or [[speed.knot]] s_m/speed_m_s, or
//! constant_m_s = 20.0             # from_track = true (the trajectory's speed column)
//!
//! [automation]                    # its path: lane kept, [[automation.offset]] changes
//! lane = 0
//! [human]                         # the participant's pre-designed path (θ_H's estimate)
//! lane = 0
//! [[human.offset]]
//! s_m = 300.0
//! length_m = 40.0
//! offset_m = 3.5
//!
//! [participant]                   # the nominal simulated participant (participant.rs)
//! [participant_spread]            # how simulated participants differ
//! [vehicle]                       # vehicle.rs
//! [road_feel]                     # road_feel.rs
//! [planner]                       # planner.rs
//! [[obstacle]]                    # events.rs
//! [start]                         # s_m (default 0); the vehicle starts on the human path
//! [metrics]                       # reference = "human" | "automation"; reversal_gap_deg
//! ```
//!
//! Parsing is strict (unknown keys are errors) and every error names the file, the line and
//! column where known, and the key.

use serde::Deserialize;

use crate::events::Obstacle;
use crate::participant::{ParticipantParams, ParticipantSpread};
use crate::path::Path;
use crate::planner::PlannerParams;
use crate::profile::Profile;
use crate::road_feel::RoadFeelParams;
use crate::track::Track;
use crate::track::build::{BuildError, Location, TomlSource, TrackReport, TrackSpec, toml_error};
use crate::vehicle::VehicleParams;

/// Which agent's path the lane metrics (assigned lane, departures, TLC) refer to.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, serde::Serialize)]
#[serde(rename_all = "lowercase")]
pub enum Agent {
    /// The human's path (the default: the study measures how the driver keeps their lane).
    #[default]
    Human,
    /// The automation's path.
    Automation,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawScenario {
    #[serde(default)]
    name: Option<String>,
    #[serde(default)]
    description: Option<String>,
    duration_s: f64,
    track: TrackSpec,
    #[serde(default)]
    speed: RawSpeed,
    #[serde(default)]
    vehicle: VehicleParams,
    #[serde(default)]
    road_feel: RoadFeelParams,
    #[serde(default)]
    planner: PlannerParams,
    #[serde(default)]
    automation: Path,
    #[serde(default)]
    human: Path,
    #[serde(default)]
    participant: ParticipantParams,
    #[serde(default)]
    participant_spread: ParticipantSpread,
    #[serde(default, rename = "obstacle")]
    obstacles: Vec<Obstacle>,
    #[serde(default)]
    start: RawStart,
    #[serde(default)]
    metrics: RawMetrics,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawSpeed {
    #[serde(default)]
    constant_m_s: Option<f64>,
    #[serde(default, rename = "knot")]
    knots: Vec<SpeedKnot>,
    #[serde(default)]
    from_track: bool,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct SpeedKnot {
    s_m: f64,
    speed_m_s: f64,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
struct RawStart {
    #[serde(default)]
    s_m: f64,
}

#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
struct RawMetrics {
    reference: Agent,
    reversal_gap_deg: f64,
}

impl Default for RawMetrics {
    fn default() -> Self {
        Self {
            reference: Agent::Human,
            reversal_gap_deg: 2.0,
        }
    }
}

/// A validated scenario with its track built.
#[derive(Debug, Clone)]
pub struct Scenario {
    /// `name`, or the file's display name when the file gives none.
    pub name: String,
    /// `description` (empty when absent), for reports.
    pub description: String,
    /// Length of one trial, s.
    pub duration_s: f64,
    /// The built road.
    pub track: Track,
    /// What the track was built from and what it came out as, for the trial's record.
    pub track_report: TrackReport,
    /// Longitudinal speed along the track, m/s.
    pub speed: Profile,
    /// The vehicle model.
    pub vehicle: VehicleParams,
    /// The road-feel torque on the wheel.
    pub road_feel: RoadFeelParams,
    /// The lane-keeping planner both agents' intents come from.
    pub planner: PlannerParams,
    /// The automation's pre-designed path.
    pub automation: Path,
    /// The human's pre-designed path (θ_H's source, and the simulated participant's).
    pub human: Path,
    /// The nominal simulated participant.
    pub participant: ParticipantParams,
    /// How protocol participants differ from the nominal one.
    pub participant_spread: ParticipantSpread,
    /// Static obstacles.
    pub obstacles: Vec<Obstacle>,
    /// Arc length the vehicle starts at, m.
    pub start_s_m: f64,
    /// Whose path the lane metrics refer to.
    pub metrics_reference: Agent,
    /// The steering-reversal gap, rad (`reversal_gap_deg` in the file).
    pub reversal_gap_rad: f64,
}

/// A scenario that could not be loaded: where, and why.
#[derive(Debug, thiserror::Error)]
pub enum ScenarioError {
    /// The TOML or the track it describes is wrong.
    #[error(transparent)]
    Track(#[from] BuildError),
    /// A value fails the scenario's own checks.
    #[error("{at}: {reason}")]
    Invalid {
        /// Where in the scenario file.
        at: Location,
        /// What is wrong.
        reason: String,
    },
}

impl Scenario {
    /// Parses and validates a scenario. `file`: its display name; `read(name)`: the text of a
    /// track file it names (the caller resolves the name, e.g. beside the scenario).
    pub fn from_toml(
        text: &str,
        file: &str,
        read: impl Fn(&str) -> Result<String, std::io::Error>,
    ) -> Result<Self, ScenarioError> {
        let raw: RawScenario = toml::from_str(text).map_err(|e| toml_error(file, text, &e))?;
        let invalid = |key: &str, reason: String| ScenarioError::Invalid {
            at: locate(file, text, key),
            reason,
        };
        let built = raw.track.build(TomlSource { file, text }, read)?;
        let track = built.track;
        if !(raw.duration_s.is_finite() && raw.duration_s > 0.0 && raw.duration_s <= 86_400.0) {
            return Err(invalid(
                "duration_s",
                format!("must be in (0, 86400] s, got {}", raw.duration_s),
            ));
        }
        let speed = match (
            raw.speed.constant_m_s,
            raw.speed.knots.is_empty(),
            raw.speed.from_track,
        ) {
            (Some(v), true, false) => Profile::Constant(v),
            (None, false, false) => Profile::AlongTrack(
                raw.speed
                    .knots
                    .iter()
                    .map(|k| (k.s_m, k.speed_m_s))
                    .collect(),
            ),
            (None, true, true) => match built.speed {
                Some(p) => Profile::AlongTrack(p.points),
                None => {
                    return Err(invalid(
                        "speed.from_track",
                        "the track has no speed column".to_owned(),
                    ));
                }
            },
            (None, true, false) => {
                return Err(invalid(
                    "speed",
                    "give constant_m_s, [[speed.knot]] entries or from_track = true".to_owned(),
                ));
            }
            _ => {
                return Err(invalid(
                    "speed",
                    "give only one of constant_m_s, [[speed.knot]] and from_track".to_owned(),
                ));
            }
        };
        speed
            .validate()
            .map_err(|e| invalid("speed", e.to_string()))?;
        raw.vehicle
            .validate()
            .map_err(|e| invalid(&format!("vehicle.{}", e.key), e.reason))?;
        if let Some(key) = raw.road_feel.invalid_key() {
            return Err(invalid(
                &format!("road_feel.{key}"),
                "must be a finite, non-negative number".to_owned(),
            ));
        }
        if let Some(key) = raw.planner.invalid_key() {
            return Err(invalid(
                &format!("planner.{key}"),
                "must be a finite, positive number".to_owned(),
            ));
        }
        let lanes = track.lanes();
        for (agent, path) in [("automation", &raw.automation), ("human", &raw.human)] {
            path.validate(lanes.count)
                .map_err(|e| invalid(agent, e.to_string()))?;
        }
        raw.participant
            .validate()
            .map_err(|e| invalid(&format!("participant.{}", e.key), e.reason))?;
        if let Some(key) = raw.participant_spread.invalid_key() {
            return Err(invalid(
                &format!("participant_spread.{key}"),
                "a standard deviation must be finite and >= 0".to_owned(),
            ));
        }
        for (i, o) in raw.obstacles.iter().enumerate() {
            let ok = o.s_m.is_finite()
                && o.lateral_m.is_finite()
                && o.length_m.is_finite()
                && o.length_m > 0.0
                && o.width_m.is_finite()
                && o.width_m > 0.0;
            if !ok {
                return Err(invalid(
                    "obstacle",
                    format!("obstacle {i}: s_m, lateral_m finite; length_m, width_m positive"),
                ));
            }
        }
        if !raw.start.s_m.is_finite() {
            return Err(invalid("start.s_m", "must be finite".to_owned()));
        }
        let gap = raw.metrics.reversal_gap_deg;
        if !(gap.is_finite() && gap > 0.0 && gap < 90.0) {
            return Err(invalid(
                "metrics.reversal_gap_deg",
                format!("must be in (0, 90) degrees, got {gap}"),
            ));
        }
        Ok(Self {
            name: raw.name.unwrap_or_else(|| file.to_owned()),
            description: raw.description.unwrap_or_default(),
            duration_s: raw.duration_s,
            track,
            track_report: built.report,
            speed,
            vehicle: raw.vehicle,
            road_feel: raw.road_feel,
            planner: raw.planner,
            automation: raw.automation,
            human: raw.human,
            participant: raw.participant,
            participant_spread: raw.participant_spread,
            obstacles: raw.obstacles,
            start_s_m: raw.start.s_m,
            metrics_reference: raw.metrics.reference,
            reversal_gap_rad: gap.to_radians(),
        })
    }
}

impl std::fmt::Display for Scenario {
    /// What `hsc-drive check` prints.
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        writeln!(f, "scenario {}: {} s", self.name, self.duration_s)?;
        if !self.description.is_empty() {
            writeln!(f, "  {}", self.description)?;
        }
        write!(f, "{}", self.track_report)?;
        match &self.speed {
            Profile::Constant(v) => writeln!(f, "speed: {v} m/s")?,
            Profile::AlongTrack(k) => {
                let (lo, hi) = k.iter().fold((f64::MAX, f64::MIN), |(lo, hi), p| {
                    (lo.min(p.1), hi.max(p.1))
                });
                writeln!(f, "speed: profile of {} knots, {lo}..{hi} m/s", k.len())?;
            }
        }
        for (agent, path) in [("automation", &self.automation), ("human", &self.human)] {
            write!(f, "{agent} path: lane {}", path.lane)?;
            for c in &path.offsets {
                write!(
                    f,
                    "; at s = {} m over {} m to offset {} m",
                    c.s_m, c.length_m, c.offset_m
                )?;
            }
            writeln!(f)?;
        }
        writeln!(f, "obstacles: {}", self.obstacles.len())?;
        for o in &self.obstacles {
            writeln!(
                f,
                "  at s = {} m, lateral {} m, {} x {} m, seen by {:?}",
                o.s_m, o.lateral_m, o.length_m, o.width_m, o.seen_by
            )?;
        }
        Ok(())
    }
}

/// The location of a dotted key (`vehicle.mass_kg`, `speed`, `obstacle`) in the scenario's
/// text: the line of `key =` under its `[table]` header, or the header itself. A text search,
/// for error messages only (the value was parsed already; only its place is looked up).
fn locate(file: &str, text: &str, key: &str) -> Location {
    let (table, leaf) = match key.rsplit_once('.') {
        Some((t, l)) => (Some(t), l),
        None => (None, key),
    };
    let mut current: Option<String> = None;
    let mut header_line = None;
    for (i, line) in text.lines().enumerate() {
        let t = line.trim();
        if let Some(h) = t.strip_prefix('[') {
            let name = h
                .trim_start_matches('[')
                .split(']')
                .next()
                .unwrap_or("")
                .trim();
            current = Some(name.to_owned());
            if table.is_none() && name == leaf && header_line.is_none() {
                header_line = Some(i + 1);
            }
            if table == Some(name) && header_line.is_none() {
                header_line = Some(i + 1);
            }
            continue;
        }
        let here = current.as_deref();
        if here == table
            && let Some(rest) = t.strip_prefix(leaf)
            && rest.trim_start().starts_with('=')
        {
            let col = line.len() - line.trim_start().len() + 1;
            return Location::at(file, i + 1, Some(col), Some(key.to_owned()));
        }
    }
    match header_line {
        Some(l) => Location::at(file, l, Some(1), Some(key.to_owned())),
        None => Location::file(file).with_key(key),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const GOOD: &str = r#"
name = "t"
duration_s = 30.0
[track]
[[track.segment]]
straight = { length_m = 500.0 }
[speed]
constant_m_s = 15.0
[human]
lane = 0
[[human.offset]]
s_m = 100.0
length_m = 40.0
offset_m = 3.5
[vehicle]
mass_kg = 1400.0
"#;

    fn no_files(_: &str) -> Result<String, std::io::Error> {
        Err(std::io::Error::new(
            std::io::ErrorKind::NotFound,
            "no files here",
        ))
    }

    #[test]
    fn parses_and_validates() {
        let s = Scenario::from_toml(GOOD, "t.toml", no_files).expect("valid");
        assert_eq!(s.speed, Profile::Constant(15.0));
        assert_eq!(s.human.offsets.len(), 1);
        assert_eq!(s.vehicle.mass_kg, 1400.0);
        assert!((s.track.length_m() - 500.0).abs() < 1e-9);
        assert!(s.to_string().contains("human path: lane 0; at s = 100 m"));
    }

    #[test]
    fn a_bad_value_names_file_line_and_key() {
        let text = GOOD.replace("mass_kg = 1400.0", "mass_kg = -3.0");
        let e = Scenario::from_toml(&text, "t.toml", no_files).unwrap_err();
        let msg = e.to_string();
        assert!(msg.starts_with("t.toml:16:1 (vehicle.mass_kg)"), "{msg}");
        let text = GOOD.replace("[speed]", "[speed]\nfrom_track = true");
        let msg = Scenario::from_toml(&text, "t.toml", no_files)
            .unwrap_err()
            .to_string();
        assert!(msg.contains("only one of"), "{msg}");
    }

    #[test]
    fn an_unknown_key_names_its_line() {
        let text = GOOD.replace("mass_kg = 1400.0", "mass_kgg = 1400.0");
        let msg = Scenario::from_toml(&text, "t.toml", no_files)
            .unwrap_err()
            .to_string();
        assert!(msg.starts_with("t.toml:16:1 (vehicle.mass_kgg)"), "{msg}");
        assert!(msg.contains("mass_kgg"), "{msg}");
    }
}
