//! `hsc-log export`: one CSV per channel and type (one column per scalar, arrays flattened with
//! indices, variable arrays as wide as the longest seen) and one JSON-lines file per channel.
//!
//! One pass over the log writes the JSON lines and the CSV rows of every fixed-shape type (its
//! columns follow from any one of its messages) and learns the shapes of the types with
//! variable arrays. Only when the log holds such a type is it read again, for those channels
//! alone, to write their rows as wide as the widest. CSV files are written under temporary
//! names and renamed at the end, once the types per channel are known (they decide between
//! `CHANNEL.csv` and `CHANNEL.TYPE.csv`).

use std::collections::{BTreeMap, BTreeSet, HashMap};
use std::fs::File;
use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;

use anyhow::Context;
use lcm::log::LogEvent;

use super::args::{ExportArgs, Format};
use super::batch::{self, Batch};
use super::formats::export::progress;
use super::input::{channel_filter, log_files, registry, total_bytes};
use super::spill::{self, SpillCells};
use crate::schema::flatten::ShapeMerge;
use crate::schema::text::{push_bytes, push_int, push_json_str};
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

/// Per channel, the decodable types and their shapes: what the whole log holds (the reference
/// exporter of the tests builds it from the value tree; the export itself keeps only the
/// shapes of the types with variable arrays and the messages it could not decode).
#[derive(Debug, Default)]
pub struct Layout {
    /// Per (channel, type name): the union shape of its messages.
    pub shapes: BTreeMap<(String, String), Shape>,
    /// Per (channel, type name): the messages decoded.
    pub rows: BTreeMap<(String, String), u64>,
    /// Per channel: messages no known type decodes.
    pub undecodable: BTreeMap<String, u64>,
}

impl Layout {
    /// Counts one event and merges its decoded value into its type's shape.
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
        file_names(self.shapes.keys(), "csv")
    }

    /// Adds one batch's scan of the types with variable arrays.
    fn absorb(&mut self, reg: &Registry, channels: &[Arc<str>], part: ScanPart) {
        let name = |ch: u32| channels.get(ch as usize).map_or("", |c| c).to_owned();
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

/// Output file names of a set of (channel, type name) keys, taken in their sorted order:
/// `CHANNEL.EXT`, or `CHANNEL.TYPE.EXT` for a channel with several types, a name already taken
/// getting `~2`, `~3`, ... (every export format names its files so).
pub(crate) fn file_names<'k>(
    keys: impl Iterator<Item = &'k (String, String)> + Clone,
    ext: &str,
) -> BTreeMap<(String, String), String> {
    let mut types_per_channel: BTreeMap<&str, BTreeSet<&str>> = BTreeMap::new();
    for (ch, ty) in keys.clone() {
        types_per_channel.entry(ch).or_default().insert(ty);
    }
    let mut sorted: Vec<&(String, String)> = keys.collect();
    sorted.sort();
    sorted.dedup();
    let mut used = BTreeSet::new();
    let mut out = BTreeMap::new();
    for (ch, ty) in sorted {
        let stem = if types_per_channel[ch.as_str()].len() > 1 {
            format!("{}.{}", sanitize(ch), sanitize(ty))
        } else {
            sanitize(ch)
        };
        out.insert((ch.clone(), ty.clone()), unique(&mut used, &stem, ext));
    }
    out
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

/// `hsc-log export`: CSV, JSON lines, Parquet and/or MCAP from the logs.
pub fn run(args: &ExportArgs, quiet: bool) -> anyhow::Result<ExitCode> {
    let reg = registry(args.types.types.as_deref())?;
    let filter = channel_filter(args.channel.as_deref())?;
    let files = log_files(&args.logs);
    let (csv, jsonl) = formats(&args.format);
    let jobs = jobs(args.jobs);
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("creating {}", args.out.display()))?;
    let total = total_bytes(&files);
    let bar = progress(quiet, total);
    let keep = |ch: &str| filter.as_ref().is_none_or(|r| r.is_match(ch));
    let inc = |n: u64| bar.inc(n);
    let pool = BufferPool::default();
    let mut out = Outputs::new(&args.out, &reg, &pool);
    // The shapes of the types with variable arrays (first pass) and what did not decode.
    let mut layout = Layout::default();
    let mut passes = || -> anyhow::Result<()> {
        bar.set_message("exporting");
        batch::run(
            &files,
            jobs,
            &keep,
            &inc,
            || Formatter::new(&reg, &pool, Pass::First, csv, jsonl),
            |f, b| f.format(b),
            |chunks| out.write(chunks, &mut layout),
        )?;
        let spilled = out.padded_keys();
        // Second pass: only the channels of the types with variable arrays that were not
        // spilled, only their CSV.
        let shapes: HashMap<(String, String), Arc<Shape>> = layout
            .shapes
            .iter()
            .filter(|(k, _)| !spilled.contains(*k))
            .map(|(k, s)| (k.clone(), Arc::new(s.clone())))
            .collect();
        if shapes.is_empty() {
            return Ok(());
        }
        let channels: BTreeSet<&str> = shapes.keys().map(|(ch, _)| ch.as_str()).collect();
        let keep = |ch: &str| channels.contains(ch);
        bar.inc_length(total);
        bar.set_message("variable arrays");
        out.next_pass();
        batch::run(
            &files,
            jobs,
            &keep,
            &inc,
            || Formatter::new(&reg, &pool, Pass::Variable(&shapes), true, false),
            |f, b| f.format(b),
            |chunks| out.write(chunks, &mut Layout::default()),
        )?;
        Ok(())
    };
    if let Err(e) = passes() {
        out.abandon();
        return Err(e);
    }
    bar.finish_and_clear();
    for (name, rows) in out.finish(&layout.shapes)? {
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

/// What the first pass learns from one batch about the types with variable arrays.
#[derive(Debug, Default)]
struct ScanPart {
    /// By (channel number, type index): rows and the shape seen.
    found: HashMap<(u32, usize), (u64, Shape)>,
    /// By channel number: messages of unknown type or that do not decode (CSV exports only).
    undecodable: HashMap<u32, u64>,
    /// By (channel number, type index) of a spilled type: the longest of each outermost array
    /// in this batch (a message within them leaves the shape as it is).
    spill_max: HashMap<(u32, usize), Vec<u32>>,
}

/// Which pass a formatter works for.
#[derive(Clone, Copy)]
enum Pass<'s> {
    /// JSON lines, the CSV rows of fixed-shape types, the shapes of the variable ones.
    First,
    /// The CSV rows of the types with variable arrays, as wide as these shapes (by channel
    /// and type name).
    Variable(&'s HashMap<(String, String), Arc<Shape>>),
}

/// What a route does for the CSV.
enum RouteCsv {
    /// Nothing: an unknown type, or (second pass) one without variable arrays.
    Skip,
    /// A fixed-shape type: rows now; the header (with the time column, newline-terminated)
    /// from its first message that decodes.
    Fixed(Option<Arc<[u8]>>),
    /// A type with variable arrays, first pass: its shape merged over the messages.
    Scan,
    /// A type with variable arrays, first pass: its shape merged over the messages and its
    /// rows at their own width into a spill ([`spill`]), padded once the shape is known.
    Spill,
    /// A type with variable arrays, second pass: rows as wide as the shape, and its header.
    Shaped(Arc<Shape>, Arc<[u8]>),
}

/// How one (channel, fingerprint) is written.
struct Route {
    fingerprint: u64,
    ty: Option<usize>,
    csv: RouteCsv,
    /// `,"channel":…,"type":…,"value":` for the JSON lines.
    json_head: Vec<u8>,
}

/// One batch's CSV output for one (channel, type).
#[derive(Debug)]
struct CsvChunk {
    channel: u32,
    ty: usize,
    /// The file's header; `Some` whenever `rows > 0` (but for a spill).
    header: Option<Arc<[u8]>>,
    /// Spill records ([`spill`]) rather than CSV rows.
    spill: bool,
    bytes: Vec<u8>,
    rows: u64,
}

/// One batch's output: CSV rows by (channel, type) and JSON lines by channel (in order of
/// first appearance in the batch), and the first pass's scan.
#[derive(Debug)]
pub struct Chunks {
    channels: Arc<Vec<Arc<str>>>,
    csv: Vec<CsvChunk>,
    jsonl: Vec<(u32, Vec<u8>, u64)>,
    scan: ScanPart,
}

/// A worker's formatting state.
struct Formatter<'p> {
    reg: &'p Registry,
    pool: &'p BufferPool,
    pass: Pass<'p>,
    csv: bool,
    jsonl: bool,
    dec: Decoder<'p>,
    routes: Vec<Vec<Route>>,
    /// A spilled message's array marks (scratch).
    marks: Vec<(u32, u32)>,
}

/// The CSV header line of a file: the time column and the shape's columns.
fn header(shape: &Shape) -> anyhow::Result<Arc<[u8]>> {
    let mut header = vec![TIME_COLUMN.to_owned()];
    header.extend(shape.columns(""));
    let mut h = csv::Writer::from_writer(Vec::new());
    h.write_record(&header)?;
    let bytes = h.into_inner().map_err(|e| anyhow::anyhow!("{e}"))?;
    Ok(bytes.into())
}

impl<'p> Formatter<'p> {
    fn new(
        reg: &'p Registry,
        pool: &'p BufferPool,
        pass: Pass<'p>,
        csv: bool,
        jsonl: bool,
    ) -> Self {
        Self {
            reg,
            pool,
            pass,
            csv,
            jsonl,
            dec: Decoder::new(reg),
            routes: Vec::new(),
            marks: Vec::new(),
        }
    }

    fn route(&mut self, channel: u32, name: &str, fingerprint: u64) -> anyhow::Result<usize> {
        let ch = channel as usize;
        if self.routes.len() <= ch {
            self.routes.resize_with(ch + 1, Vec::new);
        }
        if let Some(i) = self.routes[ch]
            .iter()
            .position(|r| r.fingerprint == fingerprint)
        {
            return Ok(i);
        }
        let ty = self.reg.type_index_of(&fingerprint.to_be_bytes()).ok();
        let t = ty.and_then(|i| self.reg.type_at(i));
        let csv = match (t, self.pass) {
            (None, _) => RouteCsv::Skip,
            (Some(t), Pass::First) if t.is_fixed_shape() => RouteCsv::Fixed(None),
            (Some(_), Pass::First) if ty.is_some_and(|i| spill::spillable(self.reg, i)) => {
                RouteCsv::Spill
            }
            (Some(_), Pass::First) => RouteCsv::Scan,
            (Some(t), Pass::Variable(shapes)) => {
                match shapes.get(&(name.to_owned(), t.name.to_string())) {
                    Some(s) if !t.is_fixed_shape() => RouteCsv::Shaped(s.clone(), header(s)?),
                    _ => RouteCsv::Skip,
                }
            }
        };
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
        Ok(self.routes[ch].len() - 1)
    }

    fn format(&mut self, b: &Batch) -> anyhow::Result<Chunks> {
        let reg = self.reg;
        // By channel number: the slot in `chunks.csv` of each type index seen in this batch.
        let mut csv_at: Vec<Vec<(usize, usize)>> = Vec::new();
        let mut json_at: Vec<Option<usize>> = Vec::new();
        let mut chunks = Chunks {
            channels: b.channels.clone(),
            csv: Vec::new(),
            jsonl: Vec::new(),
            scan: ScanPart::default(),
        };
        for e in &b.events {
            let data = b.data(e);
            let name = b.channel(e);
            let ch = e.channel as usize;
            let route = match data.get(..8).and_then(|h| <[u8; 8]>::try_from(h).ok()) {
                Some(h) => Some(self.route(e.channel, name, u64::from_be_bytes(h))?),
                None => None,
            };
            if self.csv {
                let decoded = match route {
                    None => false,
                    Some(i) => {
                        let r = &mut self.routes[ch][i];
                        match (r.ty, &mut r.csv) {
                            (None, _) => false,
                            (Some(_), RouteCsv::Skip) => true,
                            (Some(idx), RouteCsv::Scan) => {
                                let ok = self.dec.validate_as(idx, data).is_ok();
                                if ok {
                                    let (rows, shape) =
                                        chunks.scan.found.entry((e.channel, idx)).or_default();
                                    let _ =
                                        self.dec.walk_as(idx, data, &mut ShapeMerge::new(shape));
                                    *rows += 1;
                                }
                                ok
                            }
                            (Some(idx), csv_route) => {
                                if csv_at.len() <= ch {
                                    csv_at.resize_with(ch + 1, Vec::new);
                                }
                                let slot = match csv_at[ch].iter().find(|(t, _)| *t == idx) {
                                    Some(&(_, s)) => s,
                                    None => {
                                        chunks.csv.push(CsvChunk {
                                            channel: e.channel,
                                            ty: idx,
                                            header: None,
                                            spill: matches!(csv_route, RouteCsv::Spill),
                                            bytes: self.pool.take((false, e.channel, idx)),
                                            rows: 0,
                                        });
                                        csv_at[ch].push((idx, chunks.csv.len() - 1));
                                        chunks.csv.len() - 1
                                    }
                                };
                                let c = &mut chunks.csv[slot];
                                let out = &mut c.bytes;
                                let start = out.len();
                                if let RouteCsv::Spill = csv_route {
                                    // The row's length, filled in by `finish_record`.
                                    out.extend_from_slice(&[0; 4]);
                                }
                                let row_start = out.len();
                                push_int(out, e.timestamp_us);
                                let ok = match csv_route {
                                    RouteCsv::Spill => {
                                        self.marks.clear();
                                        let ok = self
                                            .dec
                                            .walk_as(
                                                idx,
                                                data,
                                                &mut SpillCells {
                                                    out,
                                                    marks: &mut self.marks,
                                                    row_start,
                                                    depth: 0,
                                                    len: 0,
                                                },
                                            )
                                            .is_ok();
                                        if ok {
                                            if out.len() - start > u32::MAX as usize {
                                                // The record's offsets are u32.
                                                anyhow::bail!(
                                                    "{name}: a message's CSV row is over 4 GiB"
                                                );
                                            }
                                            spill::finish_record(out, start, &self.marks);
                                            let max = chunks
                                                .scan
                                                .spill_max
                                                .entry((e.channel, idx))
                                                .or_default();
                                            let (rows, shape) = chunks
                                                .scan
                                                .found
                                                .entry((e.channel, idx))
                                                .or_default();
                                            // The shape grows only with a longer array (or the
                                            // batch's first message).
                                            let grows = max.len() != self.marks.len()
                                                || max
                                                    .iter()
                                                    .zip(self.marks.iter())
                                                    .any(|(m, (_, n))| n > m);
                                            if grows {
                                                let _ = self.dec.walk_as(
                                                    idx,
                                                    data,
                                                    &mut ShapeMerge::new(shape),
                                                );
                                                max.resize(self.marks.len(), 0);
                                                for (m, (_, n)) in max.iter_mut().zip(&self.marks) {
                                                    *m = (*m).max(*n);
                                                }
                                            }
                                            *rows += 1;
                                            c.rows += 1;
                                        }
                                        ok
                                    }
                                    RouteCsv::Fixed(head) => {
                                        let ok = matches!(
                                            self.dec.append_csv_cells_as(idx, data, out),
                                            Some(Ok(()))
                                        );
                                        if ok && head.is_none() {
                                            // Every message of a fixed-shape type has the
                                            // shape of this one.
                                            let mut shape = Shape::Empty;
                                            let _ = self.dec.walk_as(
                                                idx,
                                                data,
                                                &mut ShapeMerge::new(&mut shape),
                                            );
                                            *head = Some(header(&shape)?);
                                        }
                                        if ok && c.header.is_none() {
                                            c.header = head.clone();
                                        }
                                        ok
                                    }
                                    RouteCsv::Shaped(shape, head) => {
                                        if c.header.is_none() {
                                            c.header = Some(head.clone());
                                        }
                                        self.dec
                                            .append_shaped_csv_cells_as(idx, data, shape, out)
                                            .is_ok()
                                    }
                                    RouteCsv::Skip | RouteCsv::Scan => false,
                                };
                                if !ok {
                                    out.truncate(start);
                                } else if !c.spill {
                                    out.push(b'\n');
                                    c.rows += 1;
                                }
                                ok
                            }
                        }
                    }
                };
                if !decoded {
                    *chunks.scan.undecodable.entry(e.channel).or_default() += 1;
                }
            }
            if self.jsonl {
                if json_at.len() <= ch {
                    json_at.resize(ch + 1, None);
                }
                let slot = *json_at[ch].get_or_insert_with(|| {
                    chunks
                        .jsonl
                        .push((e.channel, self.pool.take((true, e.channel, 0)), 0));
                    chunks.jsonl.len() - 1
                });
                let (_, out, lines) = &mut chunks.jsonl[slot];
                let start = out.len();
                out.extend_from_slice(b"{\"timestamp_us\":");
                push_int(out, e.timestamp_us);
                let route = route.map(|i| &self.routes[ch][i]);
                let walked = match route.and_then(|r| r.ty.map(|t| (t, r))) {
                    Some((idx, r)) => {
                        push_bytes(out, &r.json_head);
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
/// new pages every batch. Kept per output (CSV channel and type, or JSON-lines channel), so a
/// quiet channel's chunk never holds a busy one's megabytes.
#[derive(Debug, Default)]
struct BufferPool(std::sync::Mutex<(PoolMap, usize)>);

/// Free buffers by output.
type PoolMap = HashMap<PoolKey, Vec<Vec<u8>>>;

/// (is JSON lines, channel number, type index).
type PoolKey = (bool, u32, usize);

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

/// One CSV file being written under its temporary name.
struct CsvFile {
    w: BufWriter<File>,
    tmp: PathBuf,
    /// (channel, type name).
    key: (String, String),
    rows: u64,
    /// The header's length in the file.
    header_len: u64,
    /// For the rows of a spilled type, padded as they come ([`spill`]).
    pad: Option<Pad>,
}

/// The padding of a spilled type's rows so far.
struct Pad {
    /// The outermost arrays the rows are padded to now ([`spill::arrays`]).
    arrays: Vec<(usize, usize)>,
    /// The rows' side records, for a rewrite.
    side: BufWriter<File>,
    side_tmp: PathBuf,
    /// Rows were written before the shape last grew: the file is rewritten at the end.
    stale: bool,
}

/// The open output files, written by the consumer in batch order.
struct Outputs<'p> {
    reg: &'p Registry,
    pool: &'p BufferPool,
    dir: PathBuf,
    csv: Vec<CsvFile>,
    /// This pass's (channel number, type index) -> index in `csv`.
    csv_ids: HashMap<(u32, usize), usize>,
    /// (channel, type name) -> index in `csv`, over all passes.
    csv_keys: HashMap<(String, String), usize>,
    jsonl: HashMap<u32, (BufWriter<File>, String)>,
    /// Scratch for the padded rows of a batch and their side records.
    pad_buf: Vec<u8>,
    side_buf: Vec<u8>,
    jsonl_names: BTreeSet<String>,
    /// By channel: file name and lines.
    jsonl_rows: BTreeMap<String, (String, u64)>,
}

impl<'p> Outputs<'p> {
    fn new(dir: &Path, reg: &'p Registry, pool: &'p BufferPool) -> Self {
        Self {
            reg,
            pool,
            dir: dir.to_owned(),
            csv: Vec::new(),
            csv_ids: HashMap::new(),
            csv_keys: HashMap::new(),
            jsonl: HashMap::new(),
            pad_buf: Vec::new(),
            side_buf: Vec::new(),
            jsonl_names: BTreeSet::new(),
            jsonl_rows: BTreeMap::new(),
        }
    }

    /// Channel numbers start over with every pass over the log.
    fn next_pass(&mut self) {
        self.csv_ids.clear();
    }

    /// The (channel, type name)s whose rows were padded from spills (not for a second pass).
    fn padded_keys(&self) -> BTreeSet<(String, String)> {
        self.csv
            .iter()
            .filter(|f| f.pad.is_some())
            .map(|f| f.key.clone())
            .collect()
    }

    /// Writes a spilled batch's rows padded to its type's shape so far (`layout`, with this
    /// batch absorbed).
    fn write_padded(
        &mut self,
        channels: &[Arc<str>],
        c: &CsvChunk,
        layout: &Layout,
    ) -> anyhow::Result<()> {
        let name = channels.get(c.channel as usize).map_or("", |x| x);
        let ty_name = self.reg.type_at(c.ty).map_or("", |t| &t.name);
        let key = (name.to_owned(), ty_name.to_owned());
        let shape = layout.shapes.get(&key).cloned().unwrap_or_default();
        let arrays = spill::arrays(&shape);
        let i = match self.csv_ids.get(&(c.channel, c.ty)) {
            Some(&i) => i,
            None => self.csv_file(channels, c.channel, c.ty, &header(&shape)?)?,
        };
        let Outputs {
            csv,
            dir,
            pad_buf,
            side_buf,
            ..
        } = self;
        let f = &mut csv[i];
        if f.pad.is_none() {
            let side_tmp = dir.join(format!(".hsc-log-export-{i}.side"));
            let side = File::create(&side_tmp)
                .with_context(|| format!("creating {}", side_tmp.display()))?;
            f.pad = Some(Pad {
                arrays: arrays.clone(),
                side: BufWriter::with_capacity(FILE_BUFFER, side),
                side_tmp,
                stale: false,
            });
        }
        let Some(pad) = f.pad.as_mut() else {
            return Ok(());
        };
        if pad.arrays != arrays {
            // The header and the rows so far have the old widths.
            pad.stale |= f.rows > 0;
            pad.arrays = arrays;
        }
        pad_buf.clear();
        side_buf.clear();
        let rows = spill::pad_records(&c.bytes, &pad.arrays, pad_buf, side_buf)?;
        f.w.write_all(pad_buf)
            .with_context(|| format!("writing {}", f.tmp.display()))?;
        pad.side
            .write_all(side_buf)
            .with_context(|| format!("writing {}", pad.side_tmp.display()))?;
        f.rows += rows;
        Ok(())
    }

    /// The CSV file of (channel, type), created with its header on first use.
    fn csv_file(
        &mut self,
        channels: &[Arc<str>],
        channel: u32,
        ty: usize,
        header: &[u8],
    ) -> anyhow::Result<usize> {
        if let Some(&i) = self.csv_ids.get(&(channel, ty)) {
            return Ok(i);
        }
        let name = channels.get(channel as usize).map_or("", |c| c);
        let ty_name = self.reg.type_at(ty).map_or("", |t| &t.name);
        let key = (name.to_owned(), ty_name.to_owned());
        let i = self.csv_file_by_key(key, header)?;
        self.csv_ids.insert((channel, ty), i);
        Ok(i)
    }

    /// The CSV file of (channel, type name), created with its header on first use.
    fn csv_file_by_key(&mut self, key: (String, String), header: &[u8]) -> anyhow::Result<usize> {
        let i = match self.csv_keys.get(&key) {
            Some(&i) => i,
            None => {
                let tmp = self
                    .dir
                    .join(format!(".hsc-log-export-{}.csv.part", self.csv.len()));
                let mut w = BufWriter::with_capacity(
                    FILE_BUFFER,
                    File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?,
                );
                w.write_all(header)
                    .with_context(|| format!("writing {}", tmp.display()))?;
                self.csv.push(CsvFile {
                    w,
                    tmp,
                    key: key.clone(),
                    rows: 0,
                    header_len: header.len() as u64,
                    pad: None,
                });
                self.csv_keys.insert(key, self.csv.len() - 1);
                self.csv.len() - 1
            }
        };
        Ok(i)
    }

    fn write(&mut self, chunks: Chunks, layout: &mut Layout) -> anyhow::Result<()> {
        // First: the spilled rows are padded to the shapes including this batch's.
        layout.absorb(self.reg, &chunks.channels, chunks.scan);
        for c in chunks.csv {
            if c.spill {
                if c.rows > 0 {
                    self.write_padded(&chunks.channels, &c, layout)?;
                }
            } else if let (true, Some(header)) = (c.rows > 0, &c.header) {
                let i = self.csv_file(&chunks.channels, c.channel, c.ty, header)?;
                let f = &mut self.csv[i];
                f.w.write_all(&c.bytes)
                    .with_context(|| format!("writing {}", f.tmp.display()))?;
                f.rows += c.rows;
            }
            self.pool.give((false, c.channel, c.ty), c.bytes);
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
            self.pool.give((true, ch, 0), bytes);
        }
        Ok(())
    }

    /// Flushes every file, rewrites the padded ones whose shape grew after rows were written
    /// (to the final `shapes`) and gives the CSV files their names; the CSV files and their
    /// rows, by name.
    fn finish(
        &mut self,
        shapes: &BTreeMap<(String, String), Shape>,
    ) -> anyhow::Result<Vec<(String, u64)>> {
        let names = file_names(self.csv.iter().map(|f| &f.key), "csv");
        let mut done = Vec::new();
        for f in &mut self.csv {
            f.w.flush()
                .with_context(|| format!("writing {}", f.tmp.display()))?;
            if let Some(pad) = f.pad.take() {
                let Pad {
                    mut side,
                    side_tmp,
                    stale,
                    ..
                } = pad;
                side.flush()
                    .with_context(|| format!("writing {}", side_tmp.display()))?;
                drop(side);
                if stale {
                    let shape = shapes.get(&f.key).cloned().unwrap_or_default();
                    repad_file(&f.tmp, f.header_len, &side_tmp, &shape)?;
                }
                std::fs::remove_file(&side_tmp)
                    .with_context(|| format!("removing {}", side_tmp.display()))?;
            }
            let name = names.get(&f.key).cloned().unwrap_or_default();
            let path = self.dir.join(&name);
            std::fs::rename(&f.tmp, &path)
                .with_context(|| format!("renaming {} to {}", f.tmp.display(), path.display()))?;
            done.push((name, f.rows));
        }
        for (w, name) in self.jsonl.values_mut() {
            w.flush().with_context(|| format!("writing {name}"))?;
        }
        done.sort();
        Ok(done)
    }

    /// After a failure: the temporary CSV files are removed (the JSON lines stay, as far as
    /// they got).
    fn abandon(&mut self) {
        for f in self.csv.drain(..) {
            drop(f.w);
            let _ = std::fs::remove_file(&f.tmp);
            if let Some(pad) = f.pad {
                drop(pad.side);
                let _ = std::fs::remove_file(&pad.side_tmp);
            }
        }
    }
}

/// Rewrites the padded rows of CSV file `tmp` (after its header of `header_len` bytes) to
/// `shape`'s widths, with `shape`'s header, from their side records in `side`.
fn repad_file(tmp: &Path, header_len: u64, side: &Path, shape: &Shape) -> anyhow::Result<()> {
    use std::io::{BufReader, Read as _};
    let new = tmp.with_extension("repad");
    let result = (|| -> anyhow::Result<()> {
        let mut w = BufWriter::with_capacity(FILE_BUFFER, File::create(&new)?);
        w.write_all(&header(shape)?)?;
        let mut rows = BufReader::with_capacity(FILE_BUFFER, File::open(tmp)?);
        std::io::copy(&mut (&mut rows).take(header_len), &mut std::io::sink())?;
        let side = BufReader::with_capacity(FILE_BUFFER, File::open(side)?);
        spill::repad(rows, side, &spill::arrays(shape), FILE_BUFFER, |b| {
            w.write_all(b)
        })?;
        w.flush()?;
        Ok(())
    })();
    if let Err(e) = result {
        let _ = std::fs::remove_file(&new);
        return Err(e.context(format!("rewriting {}", tmp.display())));
    }
    std::fs::rename(&new, tmp)
        .with_context(|| format!("renaming {} to {}", new.display(), tmp.display()))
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

    /// Exports `log` (both formats, `jobs` workers, extra schemas `types`) into `out` and
    /// asserts the same files as `want`, byte for byte.
    fn exports_as_reference(
        log: &Path,
        types: Option<PathBuf>,
        jobs: usize,
        out: &Path,
        want: &BTreeMap<String, Vec<u8>>,
    ) {
        let args = ExportArgs {
            logs: vec![log.to_path_buf()],
            out: out.to_path_buf(),
            types: TypesArg { types },
            channel: None,
            format: vec![Format::Both],
            jobs: Some(jobs),
            compression: crate::log::args::Compression::None,
        };
        run(&args, true).unwrap();
        let got = read_dir(out);
        assert_eq!(
            got.keys().collect::<Vec<_>>(),
            want.keys().collect::<Vec<_>>()
        );
        for (name, bytes) in want {
            assert!(
                got[name] == *bytes,
                "{name} differs (jobs {jobs}):\n{}\nvs\n{}",
                String::from_utf8_lossy(&got[name][..got[name].len().min(600)]),
                String::from_utf8_lossy(&bytes[..bytes.len().min(600)])
            );
        }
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
            exports_as_reference(
                &log,
                None,
                jobs,
                &dir.path().join(format!("out{jobs}")),
                &want,
            );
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
                compression: crate::log::args::Compression::None,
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

    /// User types with variable arrays: the spilled ones (arrays of fixed structs, a variable
    /// outer dimension) and the ones that keep the second pass (a variable dimension inside an
    /// array, arrays of structs with variable arrays) give the reference bytes, lengths growing
    /// and shrinking between messages and batches.
    #[test]
    fn variable_arrays_spilled_or_read_twice_are_byte_identical_to_the_value_tree_path() {
        let dir = tempfile::tempdir().unwrap();
        let types = dir.path().join("types");
        std::fs::create_dir_all(&types).unwrap();
        std::fs::write(
            types.join("demo.lcm"),
            "package demo;
             struct point_t { double x; float y; string label; }
             struct grid_t { int64_t utime; point_t origin; double m[2][3]; int16_t n;
                             point_t pts[n]; double rows[n][2]; byte raw[2]; boolean ok; }
             struct ragged_t { int32_t n; int32_t k; double m[n][k]; string s; }
             struct inner_t { int32_t n; int16_t v[n]; }
             struct bag_t { int8_t n; inner_t g[n]; float tail; }",
        )
        .unwrap();
        let reg = Registry::hsc_with_dir(&types).unwrap();
        let idx = |name: &str| reg.index_of_name(name).unwrap();
        assert!(spill::spillable(&reg, idx("demo.grid_t")));
        assert!(spill::spillable(&reg, idx("hsc.human_intent_t")));
        assert!(!spill::spillable(&reg, idx("demo.ragged_t")));
        assert!(!spill::spillable(&reg, idx("demo.bag_t")));
        let log = dir.path().join("v.lcm");
        let mut w = LogWriter::create(&log).unwrap();
        let mut rng = super::super::synth::Rng::new(11);
        // Three batches and more; the longest arrays come in the third, after rows of the
        // first two were written (the padded file is rewritten), and in the first batch.
        let mut longest_at = None;
        let mut i = 0i64;
        while w.bytes_written() < 3 * batch::BATCH_BYTES as u64 + 4096 {
            let ty = ["demo.grid_t", "demo.ragged_t", "demo.bag_t"][(i % 3) as usize];
            // A grid_t (spilled) and, three messages on, a bag_t (second pass).
            let late = (longest_at.is_none() && i % 3 == 0
                || longest_at.is_some_and(|at| i == at + 2))
                && w.bytes_written() > 2 * batch::BATCH_BYTES as u64;
            let var_len = if late {
                longest_at.get_or_insert(i);
                9
            } else if i == 4 {
                7
            } else {
                (i * 7 + i / 5) % 6
            };
            let mut f = super::super::synth::Fill {
                rng: &mut rng,
                utime: i,
                counter: i,
                var_len,
            };
            let mut out = Vec::new();
            super::super::synth::encode(&reg, idx(ty), &mut f, &mut out);
            if i % 1000 == 17 {
                // A truncated one: no row, counted as undecodable.
                out.truncate(out.len() / 2);
            }
            w.write_event(10 + i, ty.trim_start_matches("demo."), &out)
                .unwrap();
            i += 1;
        }
        assert!(longest_at.is_some());
        w.flush().unwrap();
        drop(w);
        let want = reference_export(&log, &reg);
        assert_eq!(want.len(), 6, "{:?}", want.keys());
        for jobs in [1, 2] {
            // (The same file names as the reference: no spill left behind.)
            let out = dir.path().join(format!("out{jobs}"));
            exports_as_reference(&log, Some(types.clone()), jobs, &out, &want);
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
