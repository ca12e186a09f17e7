//! `hsc-log export`: one CSV per channel and type (one column per scalar, arrays flattened with
//! indices, variable arrays as wide as the longest seen) and one JSON-lines file per channel.
//!
//! Two passes over the log: the first decodes every message to learn each channel's [`Shape`]
//! (the header), the second writes the rows. JSON lines need no header, so a JSON-only export
//! reads the log once. Parquet is not offered: the `parquet`/`arrow` crates would more than
//! double the build of this crate for a format pandas reads as fast from CSV at our sizes.

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::ops::ControlFlow;
use std::path::{Path, PathBuf};
use std::process::ExitCode;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use lcm::log::{HEADER_LEN, LogEvent};
use regex::Regex;

use super::args::{ExportArgs, Format};
use super::input::{channel_filter, for_each_event, log_files, registry, total_bytes};
use crate::schema::{Registry, Shape};

/// First CSV column: the event's log timestamp (receive time), µs since the Unix epoch.
pub const TIME_COLUMN: &str = "log_timestamp_us";

/// A file-name-safe form of a channel: anything but `[A-Za-z0-9_.-]` becomes `_`.
pub fn sanitize(channel: &str) -> String {
    channel
        .chars()
        .map(|c| {
            if c.is_ascii_alphanumeric() || matches!(c, '_' | '-' | '.') {
                c
            } else {
                '_'
            }
        })
        .collect()
}

/// What the first pass learns: per channel, the decodable types and their shapes.
#[derive(Debug, Default)]
pub struct Layout {
    pub shapes: BTreeMap<(String, String), Shape>,
    pub rows: BTreeMap<(String, String), u64>,
    pub undecodable: BTreeMap<String, u64>,
}

impl Layout {
    pub fn add(&mut self, ev: &LogEvent, reg: &Registry) {
        match reg.decode(&ev.data) {
            Ok((ty, v)) => {
                let key = (ev.channel.clone(), ty.to_owned());
                *self.rows.entry(key.clone()).or_default() += 1;
                self.shapes.entry(key).or_default().merge(&v);
            }
            Err(_) => *self.undecodable.entry(ev.channel.clone()).or_default() += 1,
        }
    }

    /// CSV file names: `CHANNEL.csv`, or `CHANNEL.TYPE.csv` for a channel carrying several
    /// types; a name already taken (channels that sanitize alike) gets `~2`, `~3`, ...
    pub fn csv_names(&self) -> BTreeMap<(String, String), String> {
        let mut types_per_channel: BTreeMap<&str, BTreeSet<&str>> = BTreeMap::new();
        for (ch, ty) in self.shapes.keys() {
            types_per_channel.entry(ch).or_default().insert(ty);
        }
        let mut used = BTreeSet::new();
        let mut out = BTreeMap::new();
        for (ch, ty) in self.shapes.keys() {
            let stem = if types_per_channel[ch.as_str()].len() > 1 {
                format!("{}.{}", sanitize(ch), sanitize(ty))
            } else {
                sanitize(ch)
            };
            out.insert((ch.clone(), ty.clone()), unique(&mut used, &stem, "csv"));
        }
        out
    }
}

fn unique(used: &mut BTreeSet<String>, stem: &str, ext: &str) -> String {
    let mut name = format!("{stem}.{ext}");
    let mut i = 2;
    while !used.insert(name.clone()) {
        name = format!("{stem}~{i}.{ext}");
        i += 1;
    }
    name
}

fn event_len(ev: &LogEvent) -> u64 {
    (HEADER_LEN + ev.channel.len() + ev.data.len()) as u64
}

fn progress(quiet: bool, total: u64) -> ProgressBar {
    if quiet {
        return ProgressBar::hidden();
    }
    let bar = ProgressBar::new(total);
    if let Ok(style) =
        ProgressStyle::with_template("{msg} [{bar:40}] {bytes}/{total_bytes} ({eta} left)")
    {
        bar.set_style(style.progress_chars("=> "));
    }
    bar
}

pub fn run(args: &ExportArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    let reg = registry(args.types.types.as_deref())?;
    let filter = channel_filter(args.channel.as_deref())?;
    let files = log_files(&args.logs);
    let csv = args.format.contains(&Format::Csv);
    let jsonl = args.format.contains(&Format::Jsonl);
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let passes = if csv { 2 } else { 1 };
    let bar = progress(quiet, total_bytes(&files) * passes);
    let keep =
        |ev: &LogEvent, f: &Option<Regex>| f.as_ref().is_none_or(|r| r.is_match(&ev.channel));

    let mut layout = Layout::default();
    if csv {
        bar.set_message("scanning");
        for_each_event(&files, |_, ev| {
            bar.inc(event_len(ev));
            if keep(ev, &filter) {
                layout.add(ev, &reg);
            }
            Ok(ControlFlow::Continue(()))
        })?;
    }

    let mut out = Outputs::new(&args.out, &layout, csv)?;
    bar.set_message("writing");
    let mut jsonl_files: HashMap<String, BufWriter<File>> = HashMap::new();
    let mut jsonl_names = BTreeSet::new();
    let mut jsonl_rows: BTreeMap<String, (String, u64)> = BTreeMap::new();
    for_each_event(&files, |_, ev| {
        bar.inc(event_len(ev));
        if !keep(ev, &filter) {
            return Ok(ControlFlow::Continue(()));
        }
        let decoded = reg.decode(&ev.data);
        if csv {
            if let Ok((ty, v)) = &decoded {
                out.write_row(&ev.channel, ty, ev.timestamp_us, v)?;
            }
        }
        if jsonl {
            let w = match jsonl_files.get_mut(&ev.channel) {
                Some(w) => w,
                None => {
                    let name = unique(&mut jsonl_names, &sanitize(&ev.channel), "jsonl");
                    let path = args.out.join(&name);
                    let f = File::create(&path)
                        .with_context(|| format!("creating {}", path.display()))?;
                    jsonl_rows.insert(ev.channel.clone(), (name, 0));
                    jsonl_files
                        .entry(ev.channel.clone())
                        .or_insert(BufWriter::new(f))
                }
            };
            let line = match &decoded {
                Ok((ty, v)) => serde_json::json!({
                    "timestamp_us": ev.timestamp_us,
                    "channel": ev.channel,
                    "type": ty,
                    "value": v.to_json(),
                }),
                Err(e) => serde_json::json!({
                    "timestamp_us": ev.timestamp_us,
                    "channel": ev.channel,
                    "type": null,
                    "data_len": ev.data.len(),
                    "error": e.to_string(),
                }),
            };
            serde_json::to_writer(&mut *w, &line)?;
            w.write_all(b"\n")?;
            if let Some((_, n)) = jsonl_rows.get_mut(&ev.channel) {
                *n += 1;
            }
        }
        Ok(ControlFlow::Continue(()))
    })?;
    bar.finish_and_clear();
    for w in jsonl_files.values_mut() {
        w.flush().context("writing JSON lines")?;
    }
    for (name, rows) in out.finish()? {
        println!("{} ({rows} rows)", args.out.join(name).display());
    }
    for (name, rows) in jsonl_rows.values() {
        println!("{} ({rows} lines)", args.out.join(name).display());
    }
    for (ch, n) in &layout.undecodable {
        tracing::warn!(
            "{ch}: {n} messages of unknown type or undecodable (not in the CSV; pass --types DIR)"
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// One CSV file being written: the writer, its file name, rows so far.
type CsvOut = (csv::Writer<BufWriter<File>>, String, u64);

/// The open CSV writers, created in the second pass from the first pass's layout.
struct Outputs {
    writers: HashMap<(String, String), CsvOut>,
    shapes: BTreeMap<(String, String), Shape>,
    row: Vec<String>,
}

impl Outputs {
    fn new(dir: &Path, layout: &Layout, csv: bool) -> anyhow::Result<Self> {
        let mut writers = HashMap::new();
        if csv {
            for (key, name) in layout.csv_names() {
                let path: PathBuf = dir.join(&name);
                let mut w = csv::Writer::from_writer(BufWriter::new(
                    File::create(&path).with_context(|| format!("creating {}", path.display()))?,
                ));
                let mut header = vec![TIME_COLUMN.to_owned()];
                header.extend(layout.shapes[&key].columns(""));
                w.write_record(&header)
                    .with_context(|| format!("writing {}", path.display()))?;
                writers.insert(key, (w, name, 0));
            }
        }
        Ok(Self {
            writers,
            shapes: layout.shapes.clone(),
            row: Vec::new(),
        })
    }

    fn write_row(
        &mut self,
        channel: &str,
        ty: &str,
        t: i64,
        v: &crate::schema::Value,
    ) -> anyhow::Result<()> {
        let key = (channel.to_owned(), ty.to_owned());
        let (Some((w, name, n)), Some(shape)) = (self.writers.get_mut(&key), self.shapes.get(&key))
        else {
            return Ok(());
        };
        self.row.clear();
        self.row.push(t.to_string());
        shape.row(v, &mut self.row);
        w.write_record(&self.row)
            .with_context(|| format!("writing {name}"))?;
        *n += 1;
        Ok(())
    }

    fn finish(self) -> anyhow::Result<Vec<(String, u64)>> {
        let mut done = Vec::new();
        for (_, (mut w, name, n)) in self.writers {
            w.flush().with_context(|| format!("writing {name}"))?;
            done.push((name, n));
        }
        done.sort();
        Ok(done)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_are_safe_and_unique() {
        assert_eq!(sanitize("HSC_WHEEL/STATE 2"), "HSC_WHEEL_STATE_2");
        let mut used = BTreeSet::new();
        assert_eq!(unique(&mut used, "A_B", "csv"), "A_B.csv");
        assert_eq!(unique(&mut used, "A_B", "csv"), "A_B~2.csv");
    }
}
