//! `hsc-log plot`: numeric fields of any log over time, one panel per channel (or all in one
//! with `--overlay`), drawn with the figures code hsc-sim uses (plotters, the embedded font).
//!
//! A field is `CHANNEL.COLUMN` with COLUMN as the CSV export names it (`angle_rad`,
//! `preview_angle_rad[0]`, `origin.x`); `*` in COLUMN matches any characters
//! (`HSC_AUTHORITY.k_*`). Units come from the schema comments ([`super::docs::unit`]). Time is
//! seconds since the session's first event; `--from`/`--to` cut it. Long series are thinned to
//! the minimum and maximum of each of [`MAX_POINTS`]/2 buckets, so spikes stay visible.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use clap::Args;
use lcm_gen::ir::Primitive;
use regex::Regex;

use super::columns::{cells, columns};
use super::docs::{Docs, unit};
use super::parquet_out::Collect;
use super::session::{Shapes, for_each};
use crate::cli::InvalidInput;
use crate::log::args::TypesArg;
use crate::log::input::{log_files, registry};
use crate::schema::{Decoder, Scalar};
use hsc_figures::model::{Figure, PALETTE, Panel, Series};
use hsc_figures::render::write_png_and_svg;

/// Points drawn per series at most: about one per pixel column of the 900 px figure (more,
/// and plotters' thick-line joins of near-vertical zig-zags overshoot the chart).
pub const MAX_POINTS: usize = 800;

/// `hsc-log plot`.
#[derive(Debug, Args)]
pub struct PlotArgs {
    /// Log files, read in order as one session.
    #[arg(required = true)]
    pub logs: Vec<PathBuf>,
    /// A field to plot, CHANNEL.COLUMN (COLUMN as in the CSV export; `*` matches anything).
    /// Repeatable.
    #[arg(short, long = "field", value_name = "CHANNEL.COLUMN", required = true)]
    pub fields: Vec<String>,
    /// Start, seconds after the session's first event.
    #[arg(long, value_name = "S")]
    pub from: Option<f64>,
    /// End, seconds after the session's first event.
    #[arg(long, value_name = "S")]
    pub to: Option<f64>,
    /// All fields in one panel instead of one panel per channel.
    #[arg(long)]
    pub overlay: bool,
    /// Figure title (default: the first log's name).
    #[arg(long)]
    pub title: Option<String>,
    /// Output file, .png or .svg.
    #[arg(short, long)]
    pub output: PathBuf,
    /// Extra schemas.
    #[command(flatten)]
    pub types: TypesArg,
}

/// One requested field: the channel and a regex over its column names.
#[derive(Debug, Clone)]
pub struct FieldSpec {
    /// The channel, matched exactly.
    pub channel: String,
    /// The COLUMN part as an anchored regex (`*` → `.*`).
    pub column: Regex,
    /// The spec as given, for messages.
    pub text: String,
}

impl FieldSpec {
    /// Parses `CHANNEL.COLUMN`; anything else is invalid input.
    pub fn parse(s: &str) -> Result<FieldSpec, InvalidInput> {
        let Some((channel, column)) = s.split_once('.') else {
            return Err(InvalidInput(format!(
                "--field {s:?}: expected CHANNEL.COLUMN, e.g. {}.angle_rad",
                hsc_lcmtypes::channels::WHEEL_STATE.name()
            )));
        };
        if channel.is_empty() || column.is_empty() {
            return Err(InvalidInput(format!(
                "--field {s:?}: empty channel or column"
            )));
        }
        let pattern = column
            .split('*')
            .map(regex::escape)
            .collect::<Vec<_>>()
            .join(".*");
        let column = Regex::new(&format!("^(?:{pattern})$"))
            .map_err(|e| InvalidInput(format!("--field {s:?}: {e}")))?;
        Ok(FieldSpec {
            channel: channel.to_owned(),
            column,
            text: s.to_owned(),
        })
    }
}

/// One series being collected: where its values are and what it is called.
#[derive(Debug)]
struct Target {
    channel: String,
    type_name: String,
    col: usize,
    label: String,
    unit: Option<String>,
    points: Vec<(f64, f64)>,
}

/// `hsc-log plot`: the requested fields over time to a PNG or SVG.
pub fn run(args: &PlotArgs) -> anyhow::Result<ExitCode> {
    let ext = args
        .output
        .extension()
        .map(|e| e.to_string_lossy().to_lowercase())
        .unwrap_or_default();
    if ext != "png" && ext != "svg" {
        return Err(InvalidInput(format!(
            "-o {}: the figure is written as .png or .svg",
            args.output.display()
        ))
        .into());
    }
    let specs = args
        .fields
        .iter()
        .map(|f| FieldSpec::parse(f))
        .collect::<Result<Vec<_>, _>>()?;
    let reg = registry(args.types.types.as_deref())?;
    let docs = Docs::load(args.types.types.as_deref());
    let files = log_files(&args.logs);
    let chans: Vec<String> = specs.iter().map(|s| regex::escape(&s.channel)).collect();
    let filter = Regex::new(&format!("^(?:{})$", chans.join("|")))
        .map_err(|e| InvalidInput(format!("--field channels: {e}")))?;

    // First pass: the columns of each requested channel, and the session's first event.
    let mut shapes = Shapes::default();
    let mut t0: Option<i64> = None;
    for_each(
        &files,
        None,
        |_| {},
        |ch, ev| {
            t0.get_or_insert(ev.timestamp_us);
            if filter.is_match(ch) {
                shapes.add(&reg, ch, ev.data);
            }
            Ok(())
        },
    )?;
    let t0 = t0.unwrap_or(0);
    let mut targets = Vec::new();
    for spec in &specs {
        let mut found = false;
        for ((ch, ty), (shape, _)) in &shapes.by_key {
            if *ch != spec.channel {
                continue;
            }
            for (i, c) in columns(&reg, &docs, ty, shape).iter().enumerate() {
                if !spec.column.is_match(&c.name) || c.prim == Primitive::String {
                    continue;
                }
                found = true;
                let leaf = c.name.rsplit(['.', ']']).next().unwrap_or(&c.name);
                targets.push(Target {
                    channel: ch.clone(),
                    type_name: ty.clone(),
                    col: i,
                    label: c.name.clone(),
                    unit: unit(c.doc.as_deref(), leaf),
                    points: Vec::new(),
                });
            }
        }
        if !found {
            return Err(InvalidInput(format!(
                "--field {}: no numeric column of that name on the log (channels: {})",
                spec.text,
                channel_list(&shapes)
            ))
            .into());
        }
    }

    // Second pass: the values.
    let mut dec = Decoder::new(&reg);
    let from = args.from.unwrap_or(f64::NEG_INFINITY);
    let to = args.to.unwrap_or(f64::INFINITY);
    let mut by_key: BTreeMap<(String, String), (Vec<usize>, crate::schema::Shape)> =
        BTreeMap::new();
    for (i, t) in targets.iter().enumerate() {
        let key = (t.channel.clone(), t.type_name.clone());
        let shape = shapes
            .by_key
            .get(&key)
            .map(|s| s.0.clone())
            .unwrap_or_default();
        by_key
            .entry(key)
            .or_insert_with(|| (Vec::new(), shape))
            .0
            .push(i);
    }
    for_each(
        &files,
        Some(&filter),
        |_| {},
        |ch, ev| {
            let t = (ev.timestamp_us - t0) as f64 * 1e-6;
            if t < from || t > to {
                return Ok(());
            }
            let Some((tidx, ty)) = reg
                .type_index_of(ev.data)
                .ok()
                .and_then(|i| reg.type_at(i).map(|t| (i, t)))
            else {
                return Ok(());
            };
            let Some((idx, shape)) = by_key.get(&(ch.to_owned(), ty.name.to_string())) else {
                return Ok(());
            };
            if ty.is_fixed_shape() {
                // The scalars in wire order are the columns.
                let mut row = Collect(Vec::with_capacity(shape.width()));
                if dec.visit_as(tidx, ev.data, &mut row).is_ok() {
                    for &i in idx {
                        let y = row.0.get(targets[i].col).and_then(scalar_f64);
                        add_point(&mut targets[i], t, y);
                    }
                }
            } else if let Ok((_, v)) = reg.decode(ev.data) {
                let mut row = Vec::with_capacity(shape.width());
                cells(shape, &v, &mut row);
                for &i in idx {
                    let y = row.get(targets[i].col).copied().flatten();
                    add_point(&mut targets[i], t, y.and_then(|c| c.as_f64()));
                }
            }
            Ok(())
        },
    )?;

    let title = args.title.clone().unwrap_or_else(|| {
        files
            .first()
            .and_then(|p| p.file_name())
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_default()
    });
    let fig = figure(&title, targets, args.overlay);
    write(&fig, &args.output)?;
    println!("{}", args.output.display());
    Ok(ExitCode::SUCCESS)
}

fn channel_list(shapes: &Shapes) -> String {
    let mut chans: Vec<&str> = shapes.by_key.keys().map(|(c, _)| c.as_str()).collect();
    chans.dedup();
    if chans.is_empty() {
        "none of those".into()
    } else {
        chans.join(", ")
    }
}

/// The figure: one panel per channel (or one for all), a line per field.
fn figure(title: &str, targets: Vec<Target>, overlay: bool) -> Figure {
    let mut panels: Vec<(String, Vec<Target>)> = Vec::new();
    for t in targets {
        let key = if overlay {
            String::new()
        } else {
            t.channel.clone()
        };
        match panels.iter_mut().find(|(k, _)| *k == key) {
            Some((_, v)) => v.push(t),
            None => panels.push((key, vec![t])),
        }
    }
    let panels = panels
        .into_iter()
        .map(|(name, ts)| {
            let units: Vec<Option<String>> = ts.iter().map(|t| t.unit.clone()).collect();
            let same = units.windows(2).all(|w| w[0] == w[1]);
            let y_label = match (&units[..], same) {
                ([Some(u), ..], true) => format!("[{u}]"),
                _ => "value".to_owned(),
            };
            let series = ts
                .into_iter()
                .enumerate()
                .map(|(i, t)| Series {
                    label: match (&t.unit, overlay) {
                        (Some(u), _) if !same => format!("{} [{u}]", t.label),
                        _ if overlay => format!("{}.{}", t.channel, t.label),
                        _ => t.label.clone(),
                    },
                    color: PALETTE[i % PALETTE.len()],
                    dashed: false,
                    points: thin(&t.points, MAX_POINTS),
                })
                .collect();
            let title = if name.is_empty() {
                "fields".to_owned()
            } else {
                name
            };
            Panel::new(&title, &y_label, series)
        })
        .collect();
    Figure::grid(title, 1, panels)
}

/// Adds a point if the value is finite (plotters cannot place NaN or infinity).
fn add_point(target: &mut Target, t: f64, y: Option<f64>) {
    if let Some(y) = y.filter(|y| y.is_finite()) {
        target.points.push((t, y));
    }
}

/// A numeric scalar as f64 (booleans 0/1, as [`crate::schema::Value::as_f64`]); strings none.
fn scalar_f64(s: &Scalar<'_>) -> Option<f64> {
    Some(match *s {
        Scalar::I8(v) => f64::from(v),
        Scalar::I16(v) => f64::from(v),
        Scalar::I32(v) => f64::from(v),
        // Lossy above 2^53, which is what plotting wants.
        Scalar::I64(v) => v as f64,
        Scalar::Byte(v) => f64::from(v),
        Scalar::Bool(v) => f64::from(u8::from(v)),
        Scalar::F32(v) => f64::from(v),
        Scalar::F64(v) => v,
        Scalar::Str(_) => return None,
    })
}

/// At most `max` points: the minimum and the maximum of each of `max / 2` buckets in order.
pub fn thin(points: &[(f64, f64)], max: usize) -> Vec<(f64, f64)> {
    let buckets = (max / 2).max(1);
    if points.len() <= max {
        return points.to_vec();
    }
    let mut out = Vec::with_capacity(buckets * 2);
    let per = points.len().div_ceil(buckets);
    for chunk in points.chunks(per) {
        let lo = chunk.iter().copied().min_by(|a, b| a.1.total_cmp(&b.1));
        let hi = chunk.iter().copied().max_by(|a, b| a.1.total_cmp(&b.1));
        if let (Some(lo), Some(hi)) = (lo, hi) {
            if lo.0 <= hi.0 {
                out.push(lo);
                out.push(hi);
            } else {
                out.push(hi);
                out.push(lo);
            }
        }
    }
    out
}

/// Draws into a scratch folder beside the output (the renderer writes PNG and SVG) and keeps
/// the one asked for.
fn write(fig: &Figure, output: &Path) -> anyhow::Result<()> {
    let dir = output
        .parent()
        .filter(|p| !p.as_os_str().is_empty())
        .unwrap_or(Path::new("."));
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    let scratch =
        tempfile::tempdir_in(dir).with_context(|| format!("writing in {}", dir.display()))?;
    let [png, svg] = write_png_and_svg(fig, scratch.path(), "plot")?;
    let is_svg = output
        .extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("svg"));
    let made = if is_svg { svg } else { png };
    std::fs::rename(&made, output).with_context(|| format!("writing {}", output.display()))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn field_specs_take_globs_and_reject_nonsense() {
        let f = FieldSpec::parse("HSC_AUTHORITY.k_*").expect("glob");
        assert_eq!(f.channel, "HSC_AUTHORITY");
        assert!(f.column.is_match("k_a_nm_per_rad"));
        assert!(!f.column.is_match("b_a_nms_per_rad"));
        let f = FieldSpec::parse("HSC_HUMAN_INTENT.preview_angle_rad[0]").expect("index");
        assert!(f.column.is_match("preview_angle_rad[0]"));
        assert!(!f.column.is_match("preview_angle_rad[1]"));
        assert!(FieldSpec::parse("HSC_WHEEL_STATE").is_err());
        assert!(FieldSpec::parse(".x").is_err());
    }

    #[test]
    fn thinning_keeps_the_extremes_of_every_bucket() {
        let pts: Vec<(f64, f64)> = (0..10_000)
            .map(|i| (i as f64, if i == 5_003 { 100.0 } else { (i % 7) as f64 }))
            .collect();
        let t = thin(&pts, 400);
        assert!(t.len() <= 400, "{}", t.len());
        assert!(t.contains(&(5_003.0, 100.0)));
        assert!(t.windows(2).all(|w| w[0].0 <= w[1].0), "in time order");
        assert_eq!(thin(&pts[..10], 400), pts[..10].to_vec());
    }
}
