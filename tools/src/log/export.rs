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
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;

use anyhow::Context;
use indicatif::{ProgressBar, ProgressStyle};
use lcm::log::LogEvent;

use super::args::{ExportArgs, Format};
use super::batch::{self, Batch};
use super::input::{channel_filter, log_files, registry, total_bytes};
use crate::schema::flatten::ShapeMerge;
use crate::schema::text::{push_int, push_json_str};
use crate::schema::walk::fingerprint_of;
use crate::schema::{Decoder, Registry, Shape};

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

/// Which outputs `--format` asks for: (CSV, JSON lines).
pub fn formats(format: &[Format]) -> (bool, bool) {
    let any = |f: Format| format.contains(&f) || format.contains(&Format::Both);
    (any(Format::Csv), any(Format::Jsonl))
}

/// Worker threads: `--jobs`, else one per CPU.
pub fn jobs(requested: Option<usize>) -> usize {
    requested
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, usize::from))
        .max(1)
}

pub fn run(args: &ExportArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    let reg = registry(args.types.types.as_deref())?;
    let filter = channel_filter(args.channel.as_deref())?;
    let files = log_files(&args.logs);
    let (csv, jsonl) = formats(&args.format);
    let jobs = jobs(args.jobs);
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let passes = if csv { 2 } else { 1 };
    let bar = progress(quiet, total_bytes(&files) * passes);
    let keep = |ch: &str| filter.as_ref().is_none_or(|r| r.is_match(ch));
    let inc = |n: u64| bar.inc(n);

    let mut layout = Layout::default();
    if csv {
        bar.set_message("scanning");
        batch::run(
            &files,
            jobs,
            &keep,
            &inc,
            || ScanState {
                dec: Decoder::new(&reg),
            },
            |st, b| Ok(scan(&reg, st, b)),
            |part| {
                layout.absorb(&reg, part);
                Ok(())
            },
        )?;
    }

    let plan = CsvPlan::new(&layout);
    let pool = BufferPool::default();
    let mut out = Outputs::new(&args.out, &layout, csv, &pool)?;
    bar.set_message("writing");
    batch::run(
        &files,
        jobs,
        &keep,
        &inc,
        || Formatter::new(&reg, &plan, &pool, csv, jsonl),
        |f, b| f.format(b),
        |chunks| out.write(chunks),
    )?;
    bar.finish_and_clear();
    for (name, rows) in out.finish()? {
        println!("{} ({rows} rows)", args.out.join(name).display());
    }
    for (name, rows) in out.jsonl_rows.values() {
        println!("{} ({rows} lines)", args.out.join(name).display());
    }
    for (ch, n) in &layout.undecodable {
        tracing::warn!(
            "{ch}: {n} messages of unknown type or undecodable (not in the CSV; pass --types DIR)"
        );
    }
    Ok(ExitCode::SUCCESS)
}

/// A scan worker's state.
struct ScanState<'r> {
    dec: Decoder<'r>,
}

/// A scan's (fingerprint, type index, rows, shape) on one channel.
type Seen = (u64, Option<usize>, u64, Shape);

/// What the layout scan learns from one batch.
#[derive(Debug)]
pub struct LayoutPart {
    channels: Arc<Vec<Arc<str>>>,
    /// By (channel number, type index): rows and the shape seen.
    found: HashMap<(u32, usize), (u64, Shape)>,
    undecodable: HashMap<u32, u64>,
}

/// The layout scan of one batch: every message walked (validated); a fixed-shape type's shape
/// from its first message, a variable one merged over all of them.
fn scan(reg: &Registry, st: &mut ScanState<'_>, b: &Batch) -> LayoutPart {
    let dec = &mut st.dec;
    let mut part = LayoutPart {
        channels: b.channels.clone(),
        found: HashMap::new(),
        undecodable: HashMap::new(),
    };
    // By channel number: (fingerprint, type index, rows, shape) per fingerprint seen, looked
    // up without hashing (a channel carries one type, rarely a few).
    let mut seen: Vec<Vec<Seen>> = Vec::new();
    for e in &b.events {
        let data = b.data(e);
        let ch = e.channel as usize;
        let Ok(fingerprint) = fingerprint_of(data) else {
            *part.undecodable.entry(e.channel).or_default() += 1;
            continue;
        };
        if seen.len() <= ch {
            seen.resize_with(ch + 1, Vec::new);
        }
        let types = &mut seen[ch];
        let at = match types.iter().position(|t| t.0 == fingerprint) {
            Some(i) => i,
            None => {
                let idx = reg.type_index_of(data).ok();
                types.push((fingerprint, idx, 0, Shape::Empty));
                types.len() - 1
            }
        };
        let (_, idx, rows, shape) = &mut types[at];
        let ok = match *idx {
            None => false,
            Some(idx) => {
                let fixed = reg.type_at(idx).is_some_and(|t| t.is_fixed_shape());
                let ok = dec.validate_as(idx, data).is_ok();
                // A fixed shape follows from the first message; a variable one is merged over
                // every message.
                if ok && (!fixed || *rows == 0) {
                    let _ = dec.walk_as(idx, data, &mut ShapeMerge::new(shape));
                }
                *rows += u64::from(ok);
                ok
            }
        };
        if !ok {
            *part.undecodable.entry(e.channel).or_default() += 1;
        }
    }
    for (ch, types) in seen.into_iter().enumerate() {
        for (_, idx, rows, shape) in types {
            if let (Some(idx), true) = (idx, rows > 0) {
                part.found.insert((ch as u32, idx), (rows, shape));
            }
        }
    }
    part
}

impl Layout {
    /// Adds one batch's scan.
    pub fn absorb(&mut self, reg: &Registry, part: LayoutPart) {
        let name = |ch: u32| part.channels.get(ch as usize).map_or("", |c| c).to_owned();
        for ((ch, idx), (rows, shape)) in part.found {
            let Some(t) = reg.type_at(idx) else { continue };
            let key = (name(ch), t.name.to_string());
            *self.rows.entry(key.clone()).or_default() += rows;
            self.shapes.entry(key).or_default().absorb(&shape);
        }
        for (ch, n) in part.undecodable {
            *self.undecodable.entry(name(ch)).or_default() += n;
        }
    }
}

/// The CSV files by (channel, type name): their number and column layout.
struct CsvPlan {
    files: HashMap<(String, String), usize>,
    /// By file number.
    shapes: Vec<Shape>,
}

impl CsvPlan {
    fn new(layout: &Layout) -> Self {
        let mut files = HashMap::new();
        let mut shapes = Vec::new();
        for (i, key) in layout.csv_names().into_keys().enumerate() {
            shapes.push(layout.shapes.get(&key).cloned().unwrap_or_default());
            files.insert(key, i);
        }
        Self { files, shapes }
    }
}

/// How one (channel, fingerprint) is written.
struct Route {
    fingerprint: u64,
    ty: Option<usize>,
    /// CSV file number.
    csv: Option<usize>,
    /// `,"channel":…,"type":…,"value":` for the JSON lines.
    json_head: Vec<u8>,
}

/// One batch's output: bytes and row counts per CSV file (by number) and per channel's JSON
/// lines (in order of first appearance in the batch).
#[derive(Debug)]
pub struct Chunks {
    channels: Arc<Vec<Arc<str>>>,
    csv: Vec<(usize, Vec<u8>, u64)>,
    jsonl: Vec<(u32, Vec<u8>, u64)>,
}

/// A worker's formatting state.
struct Formatter<'p> {
    reg: &'p Registry,
    plan: &'p CsvPlan,
    pool: &'p BufferPool,
    csv: bool,
    jsonl: bool,
    dec: Decoder<'p>,
    routes: Vec<Vec<Route>>,
}

impl<'p> Formatter<'p> {
    fn new(
        reg: &'p Registry,
        plan: &'p CsvPlan,
        pool: &'p BufferPool,
        csv: bool,
        jsonl: bool,
    ) -> Self {
        Self {
            reg,
            plan,
            pool,
            csv,
            jsonl,
            dec: Decoder::new(reg),
            routes: Vec::new(),
        }
    }

    fn route(&mut self, channel: u32, name: &str, fingerprint: u64) -> usize {
        let ch = channel as usize;
        if self.routes.len() <= ch {
            self.routes.resize_with(ch + 1, Vec::new);
        }
        if let Some(i) = self.routes[ch]
            .iter()
            .position(|r| r.fingerprint == fingerprint)
        {
            return i;
        }
        let ty = self.reg.type_index_of(&fingerprint.to_be_bytes()).ok();
        let t = ty.and_then(|i| self.reg.type_at(i));
        let csv = t.and_then(|t| {
            self.plan
                .files
                .get(&(name.to_owned(), t.name.to_string()))
                .copied()
        });
        let mut json_head = b",\"channel\":".to_vec();
        push_json_str(&mut json_head, name);
        json_head.extend_from_slice(b",\"type\":");
        if let Some(t) = t {
            push_json_str(&mut json_head, &t.name);
        }
        json_head.extend_from_slice(b",\"value\":");
        self.routes[ch].push(Route {
            fingerprint,
            ty,
            csv,
            json_head,
        });
        self.routes[ch].len() - 1
    }

    fn format(&mut self, b: &Batch) -> anyhow::Result<Chunks> {
        let reg = self.reg;
        let mut csv_at: Vec<Option<usize>> =
            vec![None; if self.csv { self.plan.shapes.len() } else { 0 }];
        let mut json_at: Vec<Option<usize>> = Vec::new();
        let mut chunks = Chunks {
            channels: b.channels.clone(),
            csv: Vec::new(),
            jsonl: Vec::new(),
        };
        for e in &b.events {
            let data = b.data(e);
            let name = b.channel(e);
            let route = data
                .get(..8)
                .and_then(|h| <[u8; 8]>::try_from(h).ok())
                .map(|h| self.route(e.channel, name, u64::from_be_bytes(h)));
            let route = route.map(|i| &self.routes[e.channel as usize][i]);
            if self.csv {
                if let Some((Some(idx), Some(file))) = route.map(|r| (r.ty, r.csv)) {
                    let slot = *csv_at[file].get_or_insert_with(|| {
                        chunks
                            .csv
                            .push((file, self.pool.take((false, file as u32)), 0));
                        chunks.csv.len() - 1
                    });
                    let (_, out, rows) = &mut chunks.csv[slot];
                    let start = out.len();
                    push_int(out, e.timestamp_us);
                    let ok = match self.dec.append_csv_cells_as(idx, data, out) {
                        Some(r) => r.is_ok(),
                        // Variable arrays: the row as wide as the file's shape.
                        None => match self.plan.shapes.get(file) {
                            Some(shape) => self
                                .dec
                                .append_shaped_csv_cells_as(idx, data, shape, out)
                                .is_ok(),
                            None => false,
                        },
                    };
                    if ok {
                        out.push(b'\n');
                        *rows += 1;
                    } else {
                        out.truncate(start);
                    }
                }
            }
            if self.jsonl {
                let ch = e.channel as usize;
                if json_at.len() <= ch {
                    json_at.resize(ch + 1, None);
                }
                let slot = *json_at[ch].get_or_insert_with(|| {
                    chunks
                        .jsonl
                        .push((e.channel, self.pool.take((true, e.channel)), 0));
                    chunks.jsonl.len() - 1
                });
                let (_, out, lines) = &mut chunks.jsonl[slot];
                let start = out.len();
                out.extend_from_slice(b"{\"timestamp_us\":");
                push_int(out, e.timestamp_us);
                let walked = match route.and_then(|r| r.ty.map(|t| (t, r))) {
                    Some((idx, r)) => {
                        out.extend_from_slice(&r.json_head);
                        self.dec.append_json_as(idx, data, out)
                    }
                    None => reg.type_index_of(data).map(|_| ()),
                };
                match walked {
                    Ok(()) => out.extend_from_slice(b"}\n"),
                    Err(err) => {
                        out.truncate(start);
                        let line = serde_json::json!({
                            "timestamp_us": e.timestamp_us,
                            "channel": name,
                            "type": null,
                            "data_len": data.len(),
                            "error": err.to_string(),
                        });
                        serde_json::to_writer(&mut *out, &line)?;
                        out.push(b'\n');
                    }
                }
                *lines += 1;
            }
        }
        Ok(chunks)
    }
}

/// Output file buffer size: a batch's chunk for a busy file is larger and goes straight to the
/// file (no copy); the small chunks of quiet channels are gathered.
const FILE_BUFFER: usize = 64 << 10;

/// Output buffers handed back by the writer for the formatters to fill again: a batch's chunk
/// of a busy file is megabytes, and a fresh one would grow by doubling (copying) and fault in
/// new pages every batch. Kept per output (CSV file number or JSON-lines channel), so a quiet
/// channel's chunk never holds a busy one's megabytes.
#[derive(Debug, Default)]
struct BufferPool(std::sync::Mutex<(PoolMap, usize)>);

/// Free buffers by output.
type PoolMap = HashMap<PoolKey, Vec<Vec<u8>>>;

/// (is JSON lines, CSV file number or channel number).
type PoolKey = (bool, u32);

/// Capacity kept in the pool, in bytes (more is freed: memory stays bounded by the batches in
/// flight, and the pool adds at most this).
const POOL_BYTES: usize = 16 << 20;

impl BufferPool {
    fn take(&self, key: PoolKey) -> Vec<u8> {
        self.0
            .lock()
            .ok()
            .and_then(|mut p| {
                let b = p.0.get_mut(&key)?.pop()?;
                p.1 -= b.capacity();
                Some(b)
            })
            .unwrap_or_else(|| Vec::with_capacity(64 * 1024))
    }

    fn give(&self, key: PoolKey, mut b: Vec<u8>) {
        b.clear();
        if let Ok(mut p) = self.0.lock() {
            if p.1 + b.capacity() <= POOL_BYTES {
                p.1 += b.capacity();
                p.0.entry(key).or_default().push(b);
            }
        }
    }
}

/// The open output files, written by the consumer in batch order.
struct Outputs<'p> {
    pool: &'p BufferPool,
    dir: PathBuf,
    csv: Vec<(BufWriter<File>, String, u64)>,
    jsonl: HashMap<u32, (BufWriter<File>, String)>,
    jsonl_names: BTreeSet<String>,
    /// By channel: file name and lines.
    jsonl_rows: BTreeMap<String, (String, u64)>,
}

impl<'p> Outputs<'p> {
    fn new(dir: &Path, layout: &Layout, csv: bool, pool: &'p BufferPool) -> anyhow::Result<Self> {
        let mut files = Vec::new();
        if csv {
            for (key, name) in layout.csv_names() {
                let path: PathBuf = dir.join(&name);
                let mut header = vec![TIME_COLUMN.to_owned()];
                header.extend(layout.shapes[&key].columns(""));
                let mut h = csv::Writer::from_writer(Vec::new());
                h.write_record(&header)
                    .with_context(|| format!("writing {}", path.display()))?;
                let header = h
                    .into_inner()
                    .map_err(|e| anyhow::anyhow!("writing {}: {e}", path.display()))?;
                let mut w = BufWriter::with_capacity(
                    FILE_BUFFER,
                    File::create(&path).with_context(|| format!("creating {}", path.display()))?,
                );
                w.write_all(&header)
                    .with_context(|| format!("writing {}", path.display()))?;
                files.push((w, name, 0));
            }
        }
        Ok(Self {
            pool,
            dir: dir.to_owned(),
            csv: files,
            jsonl: HashMap::new(),
            jsonl_names: BTreeSet::new(),
            jsonl_rows: BTreeMap::new(),
        })
    }

    fn write(&mut self, chunks: Chunks) -> anyhow::Result<()> {
        for (id, bytes, rows) in chunks.csv {
            if let Some((w, name, n)) = self.csv.get_mut(id) {
                w.write_all(&bytes)
                    .with_context(|| format!("writing {name}"))?;
                *n += rows;
            }
            self.pool.give((false, id as u32), bytes);
        }
        for (ch, bytes, lines) in chunks.jsonl {
            let channel = chunks.channels.get(ch as usize).map_or("", |c| c);
            let (w, name) = match self.jsonl.entry(ch) {
                std::collections::hash_map::Entry::Occupied(o) => o.into_mut(),
                std::collections::hash_map::Entry::Vacant(v) => {
                    let name = unique(&mut self.jsonl_names, &sanitize(channel), "jsonl");
                    let path = self.dir.join(&name);
                    let f = File::create(&path)
                        .with_context(|| format!("creating {}", path.display()))?;
                    self.jsonl_rows
                        .insert(channel.to_owned(), (name.clone(), 0));
                    v.insert((BufWriter::with_capacity(FILE_BUFFER, f), name))
                }
            };
            w.write_all(&bytes)
                .with_context(|| format!("writing {name}"))?;
            if let Some((_, n)) = self.jsonl_rows.get_mut(channel) {
                *n += lines;
            }
            self.pool.give((true, ch), bytes);
        }
        Ok(())
    }

    /// Flushes every file; the CSV files and their rows, by name.
    fn finish(&mut self) -> anyhow::Result<Vec<(String, u64)>> {
        let mut done = Vec::new();
        for (w, name, n) in &mut self.csv {
            w.flush().with_context(|| format!("writing {name}"))?;
            done.push((name.clone(), *n));
        }
        for (w, name) in self.jsonl.values_mut() {
            w.flush().with_context(|| format!("writing {name}"))?;
        }
        done.sort();
        Ok(done)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::args::TypesArg;
    use lcm::log::{LogReader, LogWriter};

    /// The export as it was before the streaming path (Value tree, `Shape::row`, the `csv`
    /// crate, `serde_json` values), kept as the reference: file name -> bytes.
    fn reference_export(log: &Path, reg: &Registry) -> BTreeMap<String, Vec<u8>> {
        let events: Vec<LogEvent> = LogReader::open(log).unwrap().map(|e| e.unwrap()).collect();
        let mut layout = Layout::default();
        for ev in &events {
            layout.add(ev, reg);
        }
        let names = layout.csv_names();
        let mut csv_out: BTreeMap<(String, String), csv::Writer<Vec<u8>>> = BTreeMap::new();
        for key in names.keys() {
            let mut w = csv::Writer::from_writer(Vec::new());
            let mut header = vec![TIME_COLUMN.to_owned()];
            header.extend(layout.shapes[key].columns(""));
            w.write_record(&header).unwrap();
            csv_out.insert(key.clone(), w);
        }
        let mut jsonl: BTreeMap<String, Vec<u8>> = BTreeMap::new();
        let mut jsonl_names = BTreeSet::new();
        let mut jsonl_file: HashMap<String, String> = HashMap::new();
        for ev in &events {
            let decoded = reg.decode(&ev.data);
            if let Ok((ty, v)) = &decoded {
                let key = (ev.channel.clone(), (*ty).to_owned());
                let mut row = vec![ev.timestamp_us.to_string()];
                layout.shapes[&key].row(v, &mut row);
                csv_out.get_mut(&key).unwrap().write_record(&row).unwrap();
            }
            let name = jsonl_file
                .entry(ev.channel.clone())
                .or_insert_with(|| unique(&mut jsonl_names, &sanitize(&ev.channel), "jsonl"))
                .clone();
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
            let out = jsonl.entry(name).or_default();
            serde_json::to_writer(&mut *out, &line).unwrap();
            out.push(b'\n');
        }
        let mut files: BTreeMap<String, Vec<u8>> = jsonl;
        for (key, w) in csv_out {
            files.insert(names[&key].clone(), w.into_inner().unwrap());
        }
        files
    }

    fn read_dir(dir: &Path) -> BTreeMap<String, Vec<u8>> {
        std::fs::read_dir(dir)
            .unwrap()
            .map(|e| {
                let e = e.unwrap();
                (
                    e.file_name().to_string_lossy().into_owned(),
                    std::fs::read(e.path()).unwrap(),
                )
            })
            .collect()
    }

    /// Every hsc type (the synthetic session fills each from its schema, variable previews and
    /// strings included), plus what the CSV leaves out: unknown fingerprints, short and
    /// truncated messages, a channel carrying two types, odd characters in names and strings.
    #[test]
    fn export_of_every_hsc_type_is_byte_identical_to_the_value_tree_path() {
        let reg = Registry::hsc().unwrap();
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("s.lcm");
        super::super::synth::write_session(&reg, &log, 600_000, 7).unwrap();
        let mut w = LogWriter::append(&log).unwrap();
        let mut rng = super::super::synth::Rng::new(3);
        let msg = |ty: &str, rng: &mut super::super::synth::Rng| {
            let idx = reg.index_of_name(ty).unwrap();
            let mut f = super::super::synth::Fill {
                rng,
                utime: 5,
                counter: 1,
                var_len: 3,
            };
            let mut out = Vec::new();
            super::super::synth::encode(&reg, idx, &mut f, &mut out);
            out
        };
        let status = msg("hsc.status_t", &mut rng);
        let wheel = msg("hsc.wheel_state_t", &mut rng);
        let intent = msg("hsc.human_intent_t", &mut rng);
        w.write_event(1, "MIXED", &status).unwrap();
        w.write_event(2, "MIXED", &wheel).unwrap();
        w.write_event(3, "MIXED", &wheel[..wheel.len() - 1])
            .unwrap();
        w.write_event(4, "MIXED", &intent[..20]).unwrap();
        w.write_event(5, "RAW \"x\"", b"abc").unwrap();
        w.write_event(6, "RAW \"x\"", &[0xff; 16]).unwrap();
        w.write_event(7, "A/B", &intent).unwrap();
        w.write_event(8, "A_B", &intent).unwrap();
        w.flush().unwrap();
        drop(w);
        let want = reference_export(&log, &reg);
        assert!(want.len() > 20, "{:?}", want.keys());
        for jobs in [1, 3] {
            let out = dir.path().join(format!("out{jobs}"));
            let args = ExportArgs {
                logs: vec![log.clone()],
                out: out.clone(),
                types: TypesArg { types: None },
                channel: None,
                format: vec![Format::Both],
                jobs: Some(jobs),
            };
            run(&args, true).unwrap();
            let got = read_dir(&out);
            assert_eq!(
                got.keys().collect::<Vec<_>>(),
                want.keys().collect::<Vec<_>>()
            );
            for (name, bytes) in &want {
                assert!(
                    got[name] == *bytes,
                    "{name} differs (jobs {jobs}):\n{}\nvs\n{}",
                    String::from_utf8_lossy(&got[name][..got[name].len().min(600)]),
                    String::from_utf8_lossy(&bytes[..bytes.len().min(600)])
                );
            }
        }
        // One format at a time writes the same files as both.
        for (f, ext) in [(Format::Csv, "csv"), (Format::Jsonl, "jsonl")] {
            let out = dir.path().join(ext);
            let args = ExportArgs {
                logs: vec![log.clone()],
                out: out.clone(),
                types: TypesArg { types: None },
                channel: None,
                format: vec![f],
                jobs: Some(2),
            };
            run(&args, true).unwrap();
            let got = read_dir(&out);
            let only: BTreeMap<_, _> = want
                .iter()
                .filter(|(n, _)| n.ends_with(&format!(".{ext}")))
                .map(|(n, b)| (n.clone(), b.clone()))
                .collect();
            assert_eq!(got, only);
        }
    }

    #[test]
    fn names_are_safe_and_unique() {
        assert_eq!(sanitize("HSC_WHEEL/STATE 2"), "HSC_WHEEL_STATE_2");
        let mut used = BTreeSet::new();
        assert_eq!(unique(&mut used, "A_B", "csv"), "A_B.csv");
        assert_eq!(unique(&mut used, "A_B", "csv"), "A_B~2.csv");
    }
}
