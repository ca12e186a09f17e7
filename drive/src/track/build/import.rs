//! Trajectory imports: our CSV (with a header) and JOAN's headerless CSV, both resampled to an
//! even spacing by arc length with positions as the truth and curvature differenced from them,
//! then smoothed.
//!
//! Resampling: a cubic Hermite curve through the rows, parameterised by chord length, with
//! tangents from the three-point non-uniform difference (one-sided at an open track's ends); it
//! is sampled finely (eight samples per output step), and the output points are taken at even
//! arc length along that fine polyline. Curvature: [`Track::from_xy`]'s central differences,
//! then a centred moving average (boxcar) over `smooth_m` — wrapping round a closed track,
//! shrinking symmetrically at an open track's ends so the ends are not biased.

use std::f64::consts::TAU;

use super::error::{BuildError, ErrorKind, Location};
use super::{HeadingUnit, SourceFormat, SpeedProfile};
use crate::track::{Lanes, Track, wrap_angle};

/// How an import is turned into a track.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ImportOptions {
    /// The last row joins the first.
    pub closed: bool,
    /// The lane layout.
    pub lanes: Lanes,
    /// Output sample spacing, m.
    pub spacing_m: f64,
    /// Curvature smoothing window, m (0: none).
    pub smooth_m: f64,
}

impl Default for ImportOptions {
    fn default() -> Self {
        Self {
            closed: false,
            lanes: Lanes::default(),
            spacing_m: super::DEFAULT_SPACING_M,
            smooth_m: super::DEFAULT_SMOOTH_M,
        }
    }
}

/// One input row after parsing: where it came from and what it says.
#[derive(Debug, Clone, Copy)]
pub(crate) struct Row {
    pub line: usize,
    pub x_m: f64,
    pub y_m: f64,
    pub heading_rad: Option<f64>,
    pub speed_m_s: Option<f64>,
}

/// The result of an import before the report is assembled.
#[derive(Debug)]
pub(crate) struct Imported {
    pub track: Track,
    pub speed: Option<SpeedProfile>,
    pub notes: Vec<String>,
}

/// Splits a line into trimmed fields; `None` for a blank line or a `#` comment.
fn fields(line: &str) -> Option<Vec<&str>> {
    let t = line.trim();
    if t.is_empty() || t.starts_with('#') {
        return None;
    }
    Some(t.split(',').map(str::trim).collect())
}

/// A finite number from a cell, or a located error.
fn number(
    file: &str,
    line: usize,
    column: usize,
    name: &str,
    text: &str,
) -> Result<f64, BuildError> {
    let at = || Location::at(file, line, Some(column), Some(name.to_owned()));
    let v: f64 = text.parse().map_err(|_| {
        BuildError::new(
            at(),
            ErrorKind::BadNumber {
                text: text.to_owned(),
            },
        )
    })?;
    if !v.is_finite() {
        return Err(BuildError::new(
            at(),
            ErrorKind::NotFinite {
                text: text.to_owned(),
            },
        ));
    }
    Ok(v)
}

/// Columns of our CSV format.
const CSV_COLUMNS: [&str; 4] = ["x_m", "y_m", "heading_rad", "speed_m_s"];

/// Parses our CSV: a header naming `x_m`, `y_m` and optionally `heading_rad`, `speed_m_s`, in
/// any order; blank lines and `#` lines are skipped.
pub(crate) fn parse_csv(text: &str, file: &str) -> Result<Vec<Row>, BuildError> {
    let mut lines = text.lines().enumerate().map(|(i, l)| (i + 1, l));
    let (header_line, header) = loop {
        match lines.next() {
            Some((n, l)) => {
                if let Some(f) = fields(l) {
                    break (n, f);
                }
            }
            None => return Err(BuildError::new(Location::file(file), ErrorKind::Empty)),
        }
    };
    let mut index: [Option<usize>; 4] = [None; 4];
    let mut unknown = Vec::new();
    for (col, name) in header.iter().enumerate() {
        match CSV_COLUMNS.iter().position(|c| c == name) {
            Some(k) if index[k].is_some() => {
                return Err(BuildError::new(
                    Location::at(file, header_line, Some(col + 1), Some((*name).to_owned())),
                    ErrorKind::DuplicateColumn {
                        name: (*name).to_owned(),
                    },
                ));
            }
            Some(k) => index[k] = Some(col),
            None => unknown.push((*name).to_owned()),
        }
    }
    if !unknown.is_empty() {
        return Err(BuildError::new(
            Location::at(file, header_line, None, None),
            ErrorKind::UnknownColumns { names: unknown },
        ));
    }
    let [Some(ix), Some(iy), ih, iv] = index else {
        let name = if index[0].is_none() { "x_m" } else { "y_m" };
        return Err(BuildError::new(
            Location::at(file, header_line, None, None),
            ErrorKind::MissingColumn { name },
        ));
    };
    let mut rows = Vec::new();
    for (n, l) in lines {
        let Some(f) = fields(l) else { continue };
        if f.len() != header.len() {
            return Err(BuildError::new(
                Location::at(file, n, None, None),
                ErrorKind::FieldCount {
                    expected: header.len().to_string(),
                    got: f.len(),
                },
            ));
        }
        let cell = |c: usize| number(file, n, c + 1, header[c], f[c]);
        rows.push(Row {
            line: n,
            x_m: cell(ix)?,
            y_m: cell(iy)?,
            heading_rad: ih.map(cell).transpose()?,
            speed_m_s: iv.map(cell).transpose()?,
        });
    }
    if rows.is_empty() {
        return Err(BuildError::new(Location::file(file), ErrorKind::Empty));
    }
    Ok(rows)
}

/// JOAN's column names, for error messages (1-based field numbers follow the order).
const JOAN_COLUMNS: [&str; 9] = [
    "index", "x", "y", "steering", "throttle", "brake", "heading", "speed", "extra",
];

/// Parses a JOAN trajectory (no header; 7 to 9 fields) and converts it to our frame:
/// y → −y, yaw → −yaw. Headings are returned raw (unit not yet known) in `heading_rad`.
/// Returns the rows and whether a ninth field was present.
pub(crate) fn parse_joan(text: &str, file: &str) -> Result<(Vec<Row>, bool), BuildError> {
    let mut rows = Vec::new();
    let mut ninth = false;
    let mut width: Option<usize> = None;
    for (i, l) in text.lines().enumerate() {
        let n = i + 1;
        let Some(f) = fields(l) else { continue };
        if !(7..=9).contains(&f.len()) || width.is_some_and(|w| w != f.len()) {
            return Err(BuildError::new(
                Location::at(file, n, None, None),
                ErrorKind::FieldCount {
                    expected: width.map_or("7 to 9".to_owned(), |w| w.to_string()),
                    got: f.len(),
                },
            ));
        }
        width = Some(f.len());
        ninth |= f.len() == 9;
        let cell = |c: usize| number(file, n, c + 1, JOAN_COLUMNS[c], f[c]);
        // Every field must be a number, the ones we do not use too: a row with junk in its
        // steering column is a damaged row.
        for c in [0, 3, 4, 5] {
            cell(c)?;
        }
        if f.len() == 9 {
            cell(8)?;
        }
        rows.push(Row {
            line: n,
            x_m: cell(1)?,
            y_m: -cell(2)?,
            heading_rad: Some(-cell(6)?),
            speed_m_s: if f.len() >= 8 { Some(cell(7)?) } else { None },
        });
    }
    if rows.is_empty() {
        return Err(BuildError::new(Location::file(file), ErrorKind::Empty));
    }
    Ok((rows, ninth))
}

/// The direction of travel at each row, from the chords of the positions (the mean of the
/// chords in and out, one-sided at the ends), and whether it is defined (both chords longer
/// than a millimetre).
fn chord_directions(rows: &[Row], closed: bool) -> Vec<Option<f64>> {
    let n = rows.len();
    let dir = |a: &Row, b: &Row| {
        let (dx, dy) = (b.x_m - a.x_m, b.y_m - a.y_m);
        (dx * dx + dy * dy > 1e-6).then(|| dy.atan2(dx))
    };
    (0..n)
        .map(|i| {
            let prev = if i > 0 {
                Some(i - 1)
            } else if closed {
                Some(n - 1)
            } else {
                None
            };
            let next = if i + 1 < n {
                Some(i + 1)
            } else if closed {
                Some(0)
            } else {
                None
            };
            let d_in = prev.and_then(|p| dir(&rows[p], &rows[i]));
            let d_out = next.and_then(|q| dir(&rows[i], &rows[q]));
            match (d_in, d_out) {
                (Some(a), Some(b)) => Some(a + wrap_angle(b - a) / 2.0),
                (a, b) => a.or(b),
            }
        })
        .collect()
}

/// RMS of the wrapped difference between `heading(i)` and the chord directions.
fn rms_against(dirs: &[Option<f64>], heading: impl Fn(usize) -> Option<f64>) -> f64 {
    let (mut sum, mut count) = (0.0, 0usize);
    for (i, d) in dirs.iter().enumerate() {
        if let (Some(d), Some(h)) = (d, heading(i)) {
            sum += wrap_angle(h - d).powi(2);
            count += 1;
        }
    }
    if count == 0 {
        f64::NAN
    } else {
        (sum / count as f64).sqrt()
    }
}

/// A heading reading fits the path when its RMS deviation from the chord directions is under
/// this, rad (≈ 11°: generous for recorded data with side slip, far from the tens of degrees a
/// wrong unit gives on any path that turns or points away from east).
const HEADING_FIT_RAD: f64 = 0.2;

/// Decides the unit of JOAN's heading column (already negated into our frame) and converts it
/// to radians in place; returns the note for the report.
pub(crate) fn resolve_heading_unit(
    rows: &mut [Row],
    unit: HeadingUnit,
    closed: bool,
    file: &str,
) -> Result<String, BuildError> {
    let dirs = chord_directions(rows, closed);
    let raw: Vec<f64> = rows.iter().map(|r| r.heading_rad.unwrap_or(0.0)).collect();
    let rms_deg = rms_against(&dirs, |i| Some(raw[i].to_radians()));
    let rms_rad = rms_against(&dirs, |i| Some(raw[i]));
    let (degrees, note) = match unit {
        HeadingUnit::Deg => (
            true,
            format!("heading in degrees (given; RMS {rms_deg:.3} rad off the path)"),
        ),
        HeadingUnit::Rad => (
            false,
            format!("heading in radians (given; RMS {rms_rad:.3} rad off the path)"),
        ),
        HeadingUnit::Auto => {
            let max_abs = raw.iter().fold(0.0f64, |m, h| m.max(h.abs()));
            let ambiguous = |reason| {
                BuildError::new(
                    Location::file(file).with_key("heading"),
                    ErrorKind::HeadingUnitAmbiguous {
                        reason,
                        rms_deg_rad: rms_deg,
                        rms_rad_rad: rms_rad,
                    },
                )
            };
            if max_abs > TAU + 0.1 {
                (
                    true,
                    format!(
                        "heading in degrees (detected: |heading| up to {max_abs:.1}, beyond 2π)"
                    ),
                )
            } else if rms_deg.is_nan() {
                return Err(ambiguous("the path has no direction to compare with"));
            } else {
                let deg_fits = rms_deg < HEADING_FIT_RAD;
                let rad_fits = rms_rad < HEADING_FIT_RAD;
                match (deg_fits, rad_fits) {
                    (true, false) => (
                        true,
                        format!(
                            "heading in degrees (detected: RMS {rms_deg:.3} rad off the path, as radians {rms_rad:.3})"
                        ),
                    ),
                    (false, true) => (
                        false,
                        format!(
                            "heading in radians (detected: RMS {rms_rad:.3} rad off the path, as degrees {rms_deg:.3})"
                        ),
                    ),
                    (true, true) => return Err(ambiguous("both readings fit the path")),
                    (false, false) => return Err(ambiguous("neither reading fits the path")),
                }
            }
        }
    };
    for (r, h) in rows.iter_mut().zip(raw) {
        r.heading_rad = Some(if degrees { h.to_radians() } else { h });
    }
    Ok(note)
}

/// Builds the track from parsed rows: drops what must be dropped, checks the rest, resamples,
/// derives and smooths curvature, resamples the speed.
pub(crate) fn build_from_rows(
    mut rows: Vec<Row>,
    opts: &ImportOptions,
    format: SourceFormat,
    file: &str,
    mut notes: Vec<String>,
) -> Result<Imported, BuildError> {
    let loc = || Location::file(file);
    // Consecutive identical positions: JOAN records the car standing still, so there they are
    // dropped (noted); in our CSV, written by hand or by a tool, they are a mistake.
    let mut kept: Vec<Row> = Vec::with_capacity(rows.len());
    let mut dropped = 0usize;
    for r in rows.drain(..) {
        if let Some(p) = kept.last() {
            if p.x_m == r.x_m && p.y_m == r.y_m {
                if format == SourceFormat::Joan {
                    dropped += 1;
                    continue;
                }
                return Err(BuildError::new(
                    Location::at(file, r.line, None, None),
                    ErrorKind::DuplicatePoint {
                        previous_line: p.line,
                    },
                ));
            }
        }
        kept.push(r);
    }
    if dropped > 0 {
        notes.push(format!(
            "{dropped} rows repeating the previous position (standing still): dropped"
        ));
    }
    let mut rows = kept;
    if opts.closed && rows.len() >= 2 {
        let (first, last) = (rows[0], rows[rows.len() - 1]);
        if (last.x_m - first.x_m).hypot(last.y_m - first.y_m) < 1e-3 {
            rows.pop();
            notes.push(format!(
                "last row (line {}) repeated the first: dropped",
                last.line
            ));
        }
    }
    let min = if opts.closed { 3 } else { 2 };
    if rows.len() < min {
        return Err(BuildError::new(
            loc(),
            ErrorKind::TooFewPoints {
                min,
                got: rows.len(),
            },
        ));
    }
    // Chord lengths between rows (and the seam chord on a closed track).
    let n = rows.len();
    let segs = if opts.closed { n } else { n - 1 };
    let chord: Vec<f64> = (0..segs)
        .map(|i| {
            let (a, b) = (&rows[i], &rows[(i + 1) % n]);
            (b.x_m - a.x_m).hypot(b.y_m - a.y_m)
        })
        .collect();
    if opts.closed {
        let mut sorted = chord[..n - 1].to_vec();
        sorted.sort_by(f64::total_cmp);
        let median = sorted[sorted.len() / 2];
        let seam = chord[n - 1];
        if seam > 10.0 * median.max(0.01) {
            return Err(BuildError::new(
                Location::at(file, rows[n - 1].line, None, None),
                ErrorKind::Trajectory {
                    reason: format!(
                        "closed = true, but the last row is {seam:.2} m from the first \
                         (rows are {median:.2} m apart): not a lap"
                    ),
                },
            ));
        }
    }
    // Given headings are a check on the data, not an input: positions are the truth.
    if format == SourceFormat::Csv && rows.iter().all(|r| r.heading_rad.is_some()) {
        let dirs = chord_directions(&rows, opts.closed);
        let rms = rms_against(&dirs, |i| rows[i].heading_rad);
        if rms > 0.5 {
            return Err(BuildError::new(
                loc().with_key("heading_rad"),
                ErrorKind::Trajectory {
                    reason: format!(
                        "heading_rad is {rms:.2} rad RMS off the direction of the path \
                         (degrees, or another frame?)"
                    ),
                },
            ));
        }
        notes.push(format!(
            "heading_rad checked against the path: RMS {rms:.4} rad (positions used)"
        ));
    }

    let total: f64 = chord.iter().sum();
    let steps = if opts.closed {
        (total / opts.spacing_m).round().max(3.0)
    } else {
        (total / opts.spacing_m).round().max(1.0)
    };
    if steps > super::MAX_POINTS as f64 {
        return Err(BuildError::new(
            loc(),
            ErrorKind::Trajectory {
                reason: format!(
                    "{total:.0} m at {} m spacing is more than {} points",
                    opts.spacing_m,
                    super::MAX_POINTS
                ),
            },
        ));
    }
    let (xy, knot_u) = resample(&rows, &chord, opts.closed, steps as usize);
    let mut track = Track::from_xy(&xy, opts.closed, opts.lanes)
        .map_err(|e| BuildError::new(loc(), ErrorKind::Track(e)))?;
    let window = smooth(&mut track, opts.smooth_m);
    notes.push(match window {
        Some(w) => format!(
            "curvature: differenced, then a {w}-point centred moving average ({:.1} m)",
            opts.smooth_m
        ),
        None => "curvature: differenced, not smoothed".to_owned(),
    });

    // Speed: linear in the input's chord parameter, at each output sample's parameter.
    let speed = if rows.iter().all(|r| r.speed_m_s.is_some()) {
        let mut u_rows = Vec::with_capacity(n + 1);
        let mut u = 0.0;
        for (i, _) in rows.iter().enumerate() {
            u_rows.push(u);
            if i < chord.len() {
                u += chord[i];
            }
        }
        let v = |i: usize| rows[i % n].speed_m_s.unwrap_or(0.0);
        let points = knot_u
            .iter()
            .enumerate()
            .map(|(k, &u)| {
                let j = match u_rows.binary_search_by(|a| a.total_cmp(&u)) {
                    Ok(j) => j,
                    Err(j) => j.saturating_sub(1),
                }
                .min(segs - 1);
                let t = ((u - u_rows[j]) / chord[j]).clamp(0.0, 1.0);
                (track.s_of(k), v(j) + t * (v(j + 1) - v(j)))
            })
            .collect();
        Some(SpeedProfile { points })
    } else {
        None
    };
    Ok(Imported {
        track,
        speed,
        notes,
    })
}

/// Evenly spaced points along the Hermite curve through the rows, and each one's chord
/// parameter u (for resampling per-row data alongside).
fn resample(
    rows: &[Row],
    chord: &[f64],
    closed: bool,
    steps: usize,
) -> (Vec<(f64, f64)>, Vec<f64>) {
    let n = rows.len();
    let segs = chord.len();
    let p = |i: usize| {
        let r = &rows[i % n];
        (r.x_m, r.y_m)
    };
    // Tangent (d/du) at each row: the non-uniform three-point difference.
    let tangent: Vec<(f64, f64)> = (0..n)
        .map(|i| {
            let has_prev = i > 0 || closed;
            let has_next = i + 1 < n || closed;
            let (pi, h_in, h_out) = (
                p(i),
                if i > 0 { chord[i - 1] } else { chord[segs - 1] },
                chord.get(i).copied().unwrap_or(0.0),
            );
            match (has_prev, has_next) {
                (true, true) => {
                    let (pp, pn) = (p(i + n - 1), p(i + 1));
                    let d = h_in * h_out * (h_in + h_out);
                    let f = |a: f64, b: f64, c: f64| {
                        (h_in * h_in * (c - b) + h_out * h_out * (b - a)) / d
                    };
                    (f(pp.0, pi.0, pn.0), f(pp.1, pi.1, pn.1))
                }
                (false, _) => {
                    let pn = p(i + 1);
                    ((pn.0 - pi.0) / h_out, (pn.1 - pi.1) / h_out)
                }
                (_, false) => {
                    let pp = p(i - 1);
                    ((pi.0 - pp.0) / h_in, (pi.1 - pp.1) / h_in)
                }
            }
        })
        .collect();
    let hermite = |j: usize, t: f64| {
        let h = chord[j];
        let (a, b) = (p(j), p(j + 1));
        let (ta, tb) = (tangent[j], tangent[(j + 1) % n]);
        let (t2, t3) = (t * t, t * t * t);
        let h00 = 2.0 * t3 - 3.0 * t2 + 1.0;
        let h10 = t3 - 2.0 * t2 + t;
        let h01 = -2.0 * t3 + 3.0 * t2;
        let h11 = t3 - t2;
        (
            h00 * a.0 + h10 * h * ta.0 + h01 * b.0 + h11 * h * tb.0,
            h00 * a.1 + h10 * h * ta.1 + h01 * b.1 + h11 * h * tb.1,
        )
    };
    // The fine polyline: SUB points per output step, spread over the rows' chords.
    const SUB: usize = 8;
    let total: f64 = chord.iter().sum();
    let fine_count = steps * SUB;
    let mut fine: Vec<(f64, f64, f64)> = Vec::with_capacity(fine_count + 1); // x, y, u
    let mut j = 0;
    let mut u_start = 0.0;
    for m in 0..=fine_count {
        let u = total * m as f64 / fine_count as f64;
        while j + 1 < segs && u >= u_start + chord[j] {
            u_start += chord[j];
            j += 1;
        }
        let t = ((u - u_start) / chord[j]).clamp(0.0, 1.0);
        let (x, y) = hermite(j, t);
        fine.push((x, y, u));
    }
    // Arc length along the fine polyline, then even stations on it.
    let mut arc = Vec::with_capacity(fine.len());
    let mut acc = 0.0;
    arc.push(0.0);
    for w in fine.windows(2) {
        acc += (w[1].0 - w[0].0).hypot(w[1].1 - w[0].1);
        arc.push(acc);
    }
    let count = if closed { steps } else { steps + 1 };
    let mut xy = Vec::with_capacity(count);
    let mut us = Vec::with_capacity(count);
    let mut m = 0;
    for k in 0..count {
        let s = acc * k as f64 / steps as f64;
        while m + 2 < arc.len() && arc[m + 1] < s {
            m += 1;
        }
        let len = arc[m + 1] - arc[m];
        let t = if len > 0.0 {
            ((s - arc[m]) / len).clamp(0.0, 1.0)
        } else {
            0.0
        };
        let (a, b) = (fine[m], fine[m + 1]);
        xy.push((a.0 + t * (b.0 - a.0), a.1 + t * (b.1 - a.1)));
        us.push(a.2 + t * (b.2 - a.2));
    }
    (xy, us)
}

/// Smooths the track's curvature in place with a centred boxcar of about `window_m`; returns
/// the window in points, or `None` when it is under three points (no smoothing).
fn smooth(track: &mut Track, window_m: f64) -> Option<usize> {
    let n = track.points().len();
    let spacing = track.length_m() / if track.is_closed() { n } else { n - 1 } as f64;
    let half = ((window_m / spacing / 2.0).round() as usize).min(n.saturating_sub(1) / 2);
    if half == 0 {
        return None;
    }
    let k: Vec<f64> = track.points().iter().map(|p| p.curvature_1_m).collect();
    let closed = track.is_closed();
    let smoothed: Vec<f64> = (0..n)
        .map(|i| {
            let h = if closed {
                half
            } else {
                half.min(i).min(n - 1 - i)
            };
            let sum: f64 = (0..=2 * h).map(|d| k[(i + n + d - h) % n]).sum();
            sum / (2 * h + 1) as f64
        })
        .collect();
    track.set_curvature(&smoothed);
    Some(2 * half + 1)
}
