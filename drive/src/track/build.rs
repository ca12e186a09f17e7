//! Track builders: a `[track]` TOML table of segments (straight, arc, clothoid, lane change) or
//! a trajectory file (our CSV, or JOAN's), to a [`Track`], an optional speed profile and a
//! [`TrackReport`].
//!
//! Pure: the caller reads files and hands over their text with a display name for errors; a
//! spec that names a file gets it through a `read` closure. Every error is a [`BuildError`]:
//! file, line, column, key path or column name where known, then what is wrong.
//!
//! ```toml
//! [track]
//! closed = true
//! spacing_m = 0.5
//! start = { x_m = 0.0, y_m = 0.0, heading_deg = 0.0 }
//! lanes = { count = 2, width_m = 3.5 }
//!
//! [[track.segment]]
//! straight = { length_m = 200.0 }
//! [[track.segment]]
//! arc = { radius_m = 100.0, angle_deg = 180.0 }   # positive: a left turn
//! [[track.segment]]
//! straight = { length_m = 200.0 }
//! [[track.segment]]
//! arc = { radius_m = 100.0, angle_deg = 180.0 }
//! ```
//!
//! or `file = "lap.csv"`, `format = "csv"` (or `"joan"` with `heading_unit = "auto"|"deg"|"rad"`),
//! `smooth_m = 5.0`.

mod error;
mod import;
mod segments;

use std::fmt;

use serde::Deserialize;

pub use error::{BuildError, ErrorKind, Location, line_col, toml_error, toml_key_path};
pub use import::ImportOptions;

use segments::{Pose, Shape};

use super::{Lanes, Track, wrap_angle};

/// Default sample spacing, m.
pub const DEFAULT_SPACING_M: f64 = 0.5;
/// Default curvature smoothing window of imports, m.
pub const DEFAULT_SMOOTH_M: f64 = 5.0;
/// Most points a track may have (a bound on what outside input can make us allocate).
pub const MAX_POINTS: usize = 5_000_000;
/// A closed segment track must end within this fraction of a lane width of its start.
pub const CLOSE_TOLERANCE_LANE_FRACTION: f64 = 0.01;
/// ... and with its heading within this of the start heading, rad.
pub const CLOSE_TOLERANCE_RAD: f64 = 1e-3;

/// The `[track]` table. Either `[[track.segment]]` entries or `file` + `format`.
#[derive(Debug, Clone, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct TrackSpec {
    /// The end joins the start (a lap).
    #[serde(default)]
    pub closed: bool,
    /// Where segments start (segments only; default the origin, heading east).
    #[serde(default)]
    pub start: Option<StartSpec>,
    /// The lane layout.
    #[serde(default)]
    pub lanes: LanesSpec,
    /// Sample spacing, m (default [`DEFAULT_SPACING_M`]).
    #[serde(default)]
    pub spacing_m: Option<f64>,
    /// Curvature smoothing window for imports, m (default [`DEFAULT_SMOOTH_M`]; 0: none).
    #[serde(default)]
    pub smooth_m: Option<f64>,
    /// The `[[track.segment]]` entries, in driving order (empty with `file`).
    #[serde(default, rename = "segment")]
    pub segments: Vec<SegmentSpec>,
    /// A trajectory file, read through the caller's `read` closure.
    #[serde(default)]
    pub file: Option<String>,
    /// The file's format (required with `file`).
    #[serde(default)]
    pub format: Option<FileFormat>,
    /// JOAN only (default `auto`).
    #[serde(default)]
    pub heading_unit: Option<HeadingUnit>,
}

/// Start pose of a segment track.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StartSpec {
    /// World x, m.
    #[serde(default)]
    pub x_m: f64,
    /// World y, m.
    #[serde(default)]
    pub y_m: f64,
    /// Counter-clockwise from east.
    #[serde(default)]
    pub heading_deg: f64,
}

/// `lanes = { count, width_m }` (default 2 × 3.5 m).
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LanesSpec {
    /// Number of lanes (default 2).
    #[serde(default = "default_lane_count")]
    pub count: u32,
    /// Width of each lane, m (default 3.5).
    #[serde(default = "default_lane_width")]
    pub width_m: f64,
}

fn default_lane_count() -> u32 {
    Lanes::default().count
}

fn default_lane_width() -> f64 {
    Lanes::default().width_m
}

impl Default for LanesSpec {
    fn default() -> Self {
        let l = Lanes::default();
        Self {
            count: l.count,
            width_m: l.width_m,
        }
    }
}

/// One `[[track.segment]]`: exactly one of the four kinds.
#[derive(Debug, Clone, Copy, PartialEq, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SegmentSpec {
    /// A straight line.
    #[serde(default)]
    pub straight: Option<StraightSpec>,
    /// A circular arc.
    #[serde(default)]
    pub arc: Option<ArcSpec>,
    /// A curvature ramp.
    #[serde(default)]
    pub clothoid: Option<ClothoidSpec>,
    /// A sideways shift of the line.
    #[serde(default)]
    pub lane_change: Option<LaneChangeSpec>,
}

/// `straight = { length_m }`.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct StraightSpec {
    /// Length, m, > 0.
    pub length_m: f64,
}

/// `arc = { radius_m, angle_deg }`: a positive angle turns left.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ArcSpec {
    /// Radius, m, > 0.
    pub radius_m: f64,
    /// Heading change, degrees, left positive.
    pub angle_deg: f64,
}

/// `clothoid = { length_m, curvature_from_1_m, curvature_to_1_m }`: curvature linear in s.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ClothoidSpec {
    /// Length, m, > 0.
    pub length_m: f64,
    /// Curvature at its start, 1/m, left positive.
    pub curvature_from_1_m: f64,
    /// Curvature at its end, 1/m.
    pub curvature_to_1_m: f64,
}

/// `lane_change = { length_m, offset_m }`: the line moves `offset_m` to the left (negative:
/// right) over `length_m` measured along the original heading, and ends on that heading.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LaneChangeSpec {
    /// Length along the original heading, m, > 0.
    pub length_m: f64,
    /// Sideways shift, m, left positive.
    pub offset_m: f64,
}

/// The format of a trajectory file.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum FileFormat {
    /// Ours: a header with `x_m,y_m[,heading_rad][,speed_m_s]`.
    Csv,
    /// JOAN's: `index, x, y, steering, throttle, brake, heading[, speed[, extra]]`, no header,
    /// CARLA's left-handed frame.
    Joan,
}

/// The unit of JOAN's heading column.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum HeadingUnit {
    /// Detect it (see [`from_joan`]).
    #[default]
    Auto,
    /// Degrees.
    Deg,
    /// Radians.
    Rad,
}

/// Where a track came from.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SourceFormat {
    /// `[[track.segment]]` entries.
    Segments,
    /// Our CSV trajectory ([`FileFormat::Csv`]).
    Csv,
    /// A JOAN trajectory ([`FileFormat::Joan`]).
    Joan,
}

impl fmt::Display for SourceFormat {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(match self {
            Self::Segments => "segments",
            Self::Csv => "csv",
            Self::Joan => "joan",
        })
    }
}

/// Speed along the track from an import, resampled onto the track's points.
#[derive(Debug, Clone, PartialEq)]
pub struct SpeedProfile {
    /// (s_m, speed_m_s), one per track point, s increasing.
    pub points: Vec<(f64, f64)>,
}

/// A built track and what came with it.
#[derive(Debug, Clone)]
pub struct BuiltTrack {
    /// The centreline and its lanes.
    pub track: Track,
    /// From a trajectory's speed column, if it had one.
    pub speed: Option<SpeedProfile>,
    /// What was built and what was decided on the way.
    pub report: TrackReport,
}

/// What `hsc-drive check` prints about a track.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackReport {
    /// The display name of the source.
    pub name: String,
    /// Segments, CSV or JOAN.
    pub format: SourceFormat,
    /// Centreline length, m (a closed track's includes the seam).
    pub length_m: f64,
    /// Whether the track is a loop.
    pub closed: bool,
    /// Number of centreline points.
    pub points: usize,
    /// Mean distance between consecutive points, m.
    pub spacing_m: f64,
    /// Largest minus smallest distance between consecutive points, m.
    pub spacing_spread_m: f64,
    /// Smallest (most rightward) curvature, 1/m.
    pub curvature_min_1_m: f64,
    /// Largest (most leftward) curvature, 1/m.
    pub curvature_max_1_m: f64,
    /// The lane layout.
    pub lanes: Lanes,
    /// Slowest and fastest speed of the speed profile.
    pub speed_range_m_s: Option<(f64, f64)>,
    /// What the builder decided or dropped on the way.
    pub notes: Vec<String>,
}

impl TrackReport {
    fn new(
        name: &str,
        format: SourceFormat,
        track: &Track,
        speed: Option<&SpeedProfile>,
        notes: Vec<String>,
    ) -> Self {
        let pts = track.points();
        let n = pts.len();
        let segs = if track.is_closed() { n } else { n - 1 };
        let (mut lo, mut hi) = (f64::INFINITY, 0.0f64);
        for i in 0..segs {
            let (a, b) = (&pts[i], &pts[(i + 1) % n]);
            let d = (b.x_m - a.x_m).hypot(b.y_m - a.y_m);
            lo = lo.min(d);
            hi = hi.max(d);
        }
        let (kmin, kmax) = pts
            .iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| {
                (a.min(p.curvature_1_m), b.max(p.curvature_1_m))
            });
        let speed_range_m_s = speed.map(|s| {
            s.points
                .iter()
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &(_, v)| {
                    (a.min(v), b.max(v))
                })
        });
        Self {
            name: name.to_owned(),
            format,
            length_m: track.length_m(),
            closed: track.is_closed(),
            points: n,
            spacing_m: track.length_m() / segs as f64,
            spacing_spread_m: hi - lo,
            curvature_min_1_m: kmin,
            curvature_max_1_m: kmax,
            lanes: track.lanes(),
            speed_range_m_s,
            notes,
        }
    }
}

impl fmt::Display for TrackReport {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        writeln!(f, "track      {} ({})", self.name, self.format)?;
        writeln!(
            f,
            "length     {:.2} m, {}",
            self.length_m,
            if self.closed { "closed" } else { "open" }
        )?;
        writeln!(
            f,
            "points     {} at {:.4} m spacing (spread {:.2e} m)",
            self.points, self.spacing_m, self.spacing_spread_m
        )?;
        let kabs = self
            .curvature_min_1_m
            .abs()
            .max(self.curvature_max_1_m.abs());
        let radius = if kabs > 0.0 {
            format!("tightest radius {:.1} m", 1.0 / kabs)
        } else {
            "straight".to_owned()
        };
        writeln!(
            f,
            "curvature  {:+.5} .. {:+.5} 1/m ({radius})",
            self.curvature_min_1_m, self.curvature_max_1_m
        )?;
        writeln!(
            f,
            "lanes      {} × {:.2} m (numbered from the right)",
            self.lanes.count, self.lanes.width_m
        )?;
        if let Some((lo, hi)) = self.speed_range_m_s {
            writeln!(f, "speed      {lo:.2} .. {hi:.2} m/s")?;
        }
        for (i, note) in self.notes.iter().enumerate() {
            writeln!(
                f,
                "{}{note}",
                if i == 0 { "notes      " } else { "           " }
            )?;
        }
        Ok(())
    }
}

/// The standalone document: just the `[track]` table.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
struct TrackDocument {
    track: TrackSpec,
}

/// Text of the TOML a spec came from, to locate its errors by line.
#[derive(Debug, Clone, Copy)]
pub struct TomlSource<'a> {
    /// Display name.
    pub file: &'a str,
    /// The whole TOML text.
    pub text: &'a str,
}

impl TomlSource<'_> {
    /// The location of `track.<key>`: its line (and column) when the text has it.
    fn key(&self, key: &str) -> Location {
        let path = format!("track.{key}");
        match find_key(self.text, None, key) {
            Some((line, col)) => Location::at(self.file, line, Some(col), Some(path)),
            None => Location::file(self.file).with_key(path),
        }
    }

    /// The location of `track.segment[index].<sub>`: the index-th `[[...segment]]` header and
    /// the key below it.
    fn segment(&self, index: usize, sub: Option<&str>) -> Location {
        let path = match sub {
            Some(sub) => format!("track.segment[{index}].{sub}"),
            None => format!("track.segment[{index}]"),
        };
        let found = find_key(self.text, Some(index), sub.unwrap_or(""));
        match found {
            Some((line, col)) => Location::at(self.file, line, Some(col), Some(path)),
            None => Location::file(self.file).with_key(path),
        }
    }
}

/// Line and column of `key` (dotted: `arc.radius_m` matches `arc = { radius_m = ...`) in the
/// track table (`segment = None`) or below the index-th `[[...segment]]` header. Empty `key`:
/// the header itself. A text search, good for error messages only.
fn find_key(text: &str, segment: Option<usize>, key: &str) -> Option<(usize, usize)> {
    let mut seen = 0usize;
    let mut inside = segment.is_none();
    let mut header_line = None;
    let parts: Vec<&str> = key.split('.').filter(|p| !p.is_empty()).collect();
    for (i, line) in text.lines().enumerate() {
        let t = line.trim_start();
        if t.starts_with('[') {
            let is_segment = t.starts_with("[[") && t.trim_end().ends_with("segment]]");
            inside = match segment {
                Some(want) if is_segment => {
                    seen += 1;
                    if seen == want + 1 {
                        header_line = Some(i + 1);
                        true
                    } else {
                        false
                    }
                }
                Some(_) => false,
                None => t.trim_end().trim_end_matches(']').ends_with("track"),
            };
            if inside && parts.is_empty() {
                return Some((i + 1, 1 + line.len() - t.len()));
            }
            continue;
        }
        if !inside {
            continue;
        }
        let Some(first) = parts.first() else { continue };
        let Some(rest) = t.strip_prefix(first) else {
            continue;
        };
        if !rest.trim_start().starts_with('=') {
            continue;
        }
        // The last part's column on this line, else the first's.
        let col = parts
            .last()
            .and_then(|last| {
                line.find(&format!("{last} "))
                    .or_else(|| line.find(&format!("{last}=")))
            })
            .unwrap_or(line.len() - t.len());
        return Some((i + 1, line[..col].chars().count() + 1));
    }
    header_line.map(|l| (l, 1))
}

impl TrackSpec {
    /// Parses a document holding a `[track]` table (and nothing else).
    pub fn from_toml(text: &str, file: &str) -> Result<Self, BuildError> {
        toml::from_str::<TrackDocument>(text)
            .map(|d| d.track)
            .map_err(|e| toml_error(file, text, &e))
    }

    /// Builds the track. `source`: the TOML the spec was parsed from (for error lines);
    /// `read(name)`: the text of the file the spec names (the caller resolves the name,
    /// e.g. relative to the TOML's folder).
    pub fn build(
        &self,
        source: TomlSource<'_>,
        read: impl Fn(&str) -> Result<String, std::io::Error>,
    ) -> Result<BuiltTrack, BuildError> {
        let spec_err = |key: &str, reason: &str| {
            BuildError::new(
                source.key(key),
                ErrorKind::Spec {
                    reason: reason.to_owned(),
                },
            )
        };
        let lanes = self.lanes(source)?;
        let spacing_m = match self.spacing_m {
            Some(v) => check(
                v,
                v.is_finite() && v > 0.0 && v <= 100.0,
                "in (0, 100] m",
                || source.key("spacing_m"),
            )?,
            None => DEFAULT_SPACING_M,
        };
        match (&self.file, self.segments.is_empty()) {
            (Some(_), false) => Err(spec_err(
                "file",
                "give either [[track.segment]] entries or file, not both",
            )),
            (None, true) => Err(spec_err(
                "segment",
                "no track: give [[track.segment]] entries or file = \"...\"",
            )),
            (None, false) => {
                for (key, given) in [
                    ("smooth_m", self.smooth_m.is_some()),
                    ("format", self.format.is_some()),
                    ("heading_unit", self.heading_unit.is_some()),
                ] {
                    if given {
                        return Err(spec_err(key, "applies to file imports only"));
                    }
                }
                let shapes = self
                    .segments
                    .iter()
                    .enumerate()
                    .map(|(i, seg)| validate_segment(seg, |sub| source.segment(i, sub)))
                    .collect::<Result<Vec<_>, _>>()?;
                let start = self.start.unwrap_or_default();
                for (key, v) in [
                    ("start.x_m", start.x_m),
                    ("start.y_m", start.y_m),
                    ("start.heading_deg", start.heading_deg),
                ] {
                    check(v, v.is_finite(), "finite", || source.key(key))?;
                }
                build_segments(&shapes, start, self.closed, lanes, spacing_m, source.file)
            }
            (Some(name), true) => {
                if self.start.is_some() {
                    return Err(spec_err(
                        "start",
                        "applies to segments only (a file has its own positions)",
                    ));
                }
                let Some(format) = self.format else {
                    return Err(spec_err(
                        "format",
                        "a file needs format = \"csv\" or \"joan\"",
                    ));
                };
                if self.heading_unit.is_some() && format != FileFormat::Joan {
                    return Err(spec_err(
                        "heading_unit",
                        "applies to format = \"joan\" only",
                    ));
                }
                let smooth_m = match self.smooth_m {
                    Some(v) => check(v, v.is_finite() && v >= 0.0, "≥ 0 m", || {
                        source.key("smooth_m")
                    })?,
                    None => DEFAULT_SMOOTH_M,
                };
                let text = read(name).map_err(|source| {
                    BuildError::new(Location::file(name), ErrorKind::Read { source })
                })?;
                let opts = ImportOptions {
                    closed: self.closed,
                    lanes,
                    spacing_m,
                    smooth_m,
                };
                match format {
                    FileFormat::Csv => from_csv(&text, name, &opts),
                    FileFormat::Joan => {
                        from_joan(&text, name, &opts, self.heading_unit.unwrap_or_default())
                    }
                }
            }
        }
    }

    fn lanes(&self, source: TomlSource<'_>) -> Result<Lanes, BuildError> {
        let LanesSpec { count, width_m } = self.lanes;
        check(f64::from(count), count >= 1, "at least 1", || {
            source.key("lanes.count")
        })?;
        check(
            width_m,
            width_m.is_finite() && width_m > 0.0,
            "> 0 m",
            || source.key("lanes.width_m"),
        )?;
        Ok(Lanes { count, width_m })
    }
}

/// `value` if `ok`, else an out-of-range error at `at()`.
fn check(
    value: f64,
    ok: bool,
    expected: &'static str,
    at: impl FnOnce() -> Location,
) -> Result<f64, BuildError> {
    if ok {
        Ok(value)
    } else {
        Err(BuildError::new(
            at(),
            ErrorKind::OutOfRange { value, expected },
        ))
    }
}

/// Exactly one kind, with its numbers in range.
fn validate_segment(
    seg: &SegmentSpec,
    at: impl Fn(Option<&str>) -> Location,
) -> Result<Shape, BuildError> {
    let mut found = Vec::new();
    if seg.straight.is_some() {
        found.push("straight");
    }
    if seg.arc.is_some() {
        found.push("arc");
    }
    if seg.clothoid.is_some() {
        found.push("clothoid");
    }
    if seg.lane_change.is_some() {
        found.push("lane_change");
    }
    if found.len() != 1 {
        return Err(BuildError::new(at(None), ErrorKind::SegmentKinds { found }));
    }
    let positive = |v: f64, key: &str| check(v, v.is_finite() && v > 0.0, "> 0", || at(Some(key)));
    let finite = |v: f64, key: &str| check(v, v.is_finite(), "finite", || at(Some(key)));
    if let Some(s) = seg.straight {
        return Ok(Shape::Straight {
            length_m: positive(s.length_m, "straight.length_m")?,
        });
    }
    if let Some(a) = seg.arc {
        let r = positive(a.radius_m, "arc.radius_m")?;
        let angle = check(
            a.angle_deg,
            a.angle_deg.is_finite() && a.angle_deg != 0.0,
            "finite and not 0 (positive turns left)",
            || at(Some("arc.angle_deg")),
        )?;
        return Ok(Shape::Arc {
            curvature_1_m: angle.signum() / r,
            length_m: r * angle.abs().to_radians(),
        });
    }
    if let Some(c) = seg.clothoid {
        return Ok(Shape::Clothoid {
            length_m: positive(c.length_m, "clothoid.length_m")?,
            from_1_m: finite(c.curvature_from_1_m, "clothoid.curvature_from_1_m")?,
            to_1_m: finite(c.curvature_to_1_m, "clothoid.curvature_to_1_m")?,
        });
    }
    if let Some(l) = seg.lane_change {
        return Ok(Shape::LaneChange {
            length_m: positive(l.length_m, "lane_change.length_m")?,
            offset_m: finite(l.offset_m, "lane_change.offset_m")?,
        });
    }
    Err(BuildError::new(
        at(None),
        ErrorKind::SegmentKinds { found: Vec::new() },
    ))
}

/// A track from segment specs given in code (the TOML path checks and locates the same way,
/// with key paths `segment[i]...` but no lines).
pub fn from_segments(
    segments: &[SegmentSpec],
    start: StartSpec,
    closed: bool,
    lanes: Lanes,
    spacing_m: f64,
    name: &str,
) -> Result<BuiltTrack, BuildError> {
    let shapes = segments
        .iter()
        .enumerate()
        .map(|(i, seg)| {
            validate_segment(seg, |sub| {
                Location::file(name).with_key(match sub {
                    Some(sub) => format!("segment[{i}].{sub}"),
                    None => format!("segment[{i}]"),
                })
            })
        })
        .collect::<Result<Vec<_>, _>>()?;
    check(
        spacing_m,
        spacing_m.is_finite() && spacing_m > 0.0,
        "> 0 m",
        || Location::file(name).with_key("spacing_m"),
    )?;
    build_segments(&shapes, start, closed, lanes, spacing_m, name)
}

fn build_segments(
    shapes: &[Shape],
    start: StartSpec,
    closed: bool,
    lanes: Lanes,
    spacing_m: f64,
    name: &str,
) -> Result<BuiltTrack, BuildError> {
    let start_pose = Pose {
        x_m: start.x_m,
        y_m: start.y_m,
        heading_rad: start.heading_deg.to_radians(),
    };
    let (pieces, end) = segments::chain(shapes, start_pose);
    let total: f64 = pieces.iter().map(|p| p.length_m()).sum();
    let mut notes = Vec::new();
    if closed {
        let gap_m = (end.x_m - start_pose.x_m).hypot(end.y_m - start_pose.y_m);
        let heading_gap_rad = wrap_angle(end.heading_rad - start_pose.heading_rad).abs();
        let tolerance_m = CLOSE_TOLERANCE_LANE_FRACTION * lanes.width_m;
        if gap_m > tolerance_m || heading_gap_rad > CLOSE_TOLERANCE_RAD {
            return Err(BuildError::new(
                Location::file(name).with_key("track.segment"),
                ErrorKind::NotClosed {
                    gap_m,
                    tolerance_m,
                    heading_gap_rad,
                    tolerance_rad: CLOSE_TOLERANCE_RAD,
                },
            ));
        }
        notes.push(format!(
            "closes within {gap_m:.2e} m and {heading_gap_rad:.1e} rad"
        ));
    }
    let steps = (total / spacing_m)
        .round()
        .max(if closed { 3.0 } else { 1.0 });
    if steps > MAX_POINTS as f64 {
        return Err(BuildError::new(
            Location::file(name).with_key("track.spacing_m"),
            ErrorKind::Trajectory {
                reason: format!(
                    "{total:.0} m at {spacing_m} m spacing is more than {MAX_POINTS} points"
                ),
            },
        ));
    }
    let steps = steps as usize;
    let step_m = total / steps as f64;
    let count = if closed { steps } else { steps + 1 };
    let points = segments::sample(&pieces, count, step_m);
    notes.push(format!(
        "{} segments; heading and curvature analytic",
        shapes.len()
    ));
    let track = Track::new(points, closed, lanes)
        .map_err(|e| BuildError::new(Location::file(name), ErrorKind::Track(e)))?;
    let report = TrackReport::new(name, SourceFormat::Segments, &track, None, notes);
    Ok(BuiltTrack {
        track,
        speed: None,
        report,
    })
}

/// A track from our CSV: a header naming `x_m`, `y_m` and optionally `heading_rad` (checked
/// against the path, not used) and `speed_m_s` (the speed profile), in any order. Blank lines
/// and `#` lines are skipped; consecutive rows at the same position are an error; on a closed
/// track a last row repeating the first is dropped.
pub fn from_csv(text: &str, name: &str, opts: &ImportOptions) -> Result<BuiltTrack, BuildError> {
    check_options(opts, name)?;
    let rows = import::parse_csv(text, name)?;
    let imported = import::build_from_rows(rows, opts, SourceFormat::Csv, name, Vec::new())?;
    Ok(finish(name, SourceFormat::Csv, imported))
}

/// A track from a JOAN trajectory (`index, x, y, steering, throttle, brake, heading[, speed]`,
/// no header, in CARLA's left-handed frame: y → −y and yaw → −yaw bring it into ours). The
/// speed column is m/s. A ninth column (some JOAN files carry one) is parsed and ignored.
/// Consecutive rows at the same position (the car standing) are dropped.
///
/// `HeadingUnit::Auto`: degrees if any |heading| exceeds 2π + 0.1; otherwise both readings are
/// compared with the directions of the converted positions' chords and the one within 0.2 rad
/// RMS is taken; refused when both or neither fit (then give the unit).
pub fn from_joan(
    text: &str,
    name: &str,
    opts: &ImportOptions,
    heading_unit: HeadingUnit,
) -> Result<BuiltTrack, BuildError> {
    check_options(opts, name)?;
    let (mut rows, ninth) = import::parse_joan(text, name)?;
    let mut notes = vec!["CARLA frame converted: y → −y, yaw → −yaw".to_owned()];
    if ninth {
        notes.push("ninth column present: ignored".to_owned());
    }
    notes.push(import::resolve_heading_unit(
        &mut rows,
        heading_unit,
        opts.closed,
        name,
    )?);
    let imported = import::build_from_rows(rows, opts, SourceFormat::Joan, name, notes)?;
    Ok(finish(name, SourceFormat::Joan, imported))
}

fn check_options(opts: &ImportOptions, name: &str) -> Result<(), BuildError> {
    let at = |key: &str| Location::file(name).with_key(key.to_owned());
    check(
        opts.spacing_m,
        opts.spacing_m.is_finite() && opts.spacing_m > 0.0,
        "> 0 m",
        || at("spacing_m"),
    )?;
    check(
        opts.smooth_m,
        opts.smooth_m.is_finite() && opts.smooth_m >= 0.0,
        "≥ 0 m",
        || at("smooth_m"),
    )?;
    Ok(())
}

fn finish(name: &str, format: SourceFormat, imported: import::Imported) -> BuiltTrack {
    let report = TrackReport::new(
        name,
        format,
        &imported.track,
        imported.speed.as_ref(),
        imported.notes,
    );
    BuiltTrack {
        track: imported.track,
        speed: imported.speed,
        report,
    }
}

/// Parses a standalone `[track]` document and builds it: [`TrackSpec::from_toml`] then
/// [`TrackSpec::build`].
pub fn load(
    text: &str,
    file: &str,
    read: impl Fn(&str) -> Result<String, std::io::Error>,
) -> Result<BuiltTrack, BuildError> {
    TrackSpec::from_toml(text, file)?.build(TomlSource { file, text }, read)
}
