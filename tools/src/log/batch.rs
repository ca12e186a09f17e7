//! Reading a session in batches, worked on in parallel, consumed in order.
//!
//! One thread reads the files with the borrowing [`LogReader::next_event_ref`] (1 MiB reads, no
//! allocation per event) and packs the events of the channels kept into batches of about
//! [`BATCH_BYTES`]; `jobs` workers turn batches into results (formatted output, partial
//! layouts); the calling thread consumes the results strictly in batch order, so whatever it
//! writes is the same for any number of workers. At most `2 × jobs + 2` batches are in flight,
//! so memory stays flat in the log size. With `jobs <= 1` everything runs on the calling thread.

use std::collections::{BTreeMap, HashMap};
use std::path::PathBuf;
use std::sync::mpsc::{Receiver, SyncSender, channel, sync_channel};
use std::sync::{Arc, Mutex};

use anyhow::Context;
use lcm::log::{EventRef, HEADER_LEN, LogReadStats, LogReader};

/// Message bytes per batch (a batch is cut after the event that reaches it).
pub const BATCH_BYTES: usize = 1 << 20;

/// One event in a [`Batch`].
#[derive(Debug, Clone, Copy)]
pub struct BatchEvent {
    /// The event's log timestamp (receive time), µs since the Unix epoch.
    pub timestamp_us: i64,
    /// Index into [`Batch::channels`]: channels are numbered in order of first appearance in
    /// the session (kept channels only), the same in every batch.
    pub channel: u32,
    start: usize,
    len: usize,
}

/// Consecutive events of the session, message bytes copied into one buffer.
#[derive(Debug, Default)]
pub struct Batch {
    /// The batch's place in the session: 0, 1, 2, ... (output is written in this order).
    pub seq: u64,
    /// The events, in log order.
    pub events: Vec<BatchEvent>,
    buf: Vec<u8>,
    /// Channel names by number, at least every channel this batch uses.
    pub channels: Arc<Vec<Arc<str>>>,
}

impl Batch {
    /// The message bytes of event `e` of this batch.
    pub fn data(&self, e: &BatchEvent) -> &[u8] {
        self.buf.get(e.start..e.start + e.len).unwrap_or_default()
    }

    /// The channel name of event `e` of this batch.
    pub fn channel(&self, e: &BatchEvent) -> &str {
        self.channels.get(e.channel as usize).map_or("", |c| c)
    }

    fn push(&mut self, ev: &EventRef<'_>, channel: u32) {
        let start = self.buf.len();
        self.buf.extend_from_slice(ev.data);
        self.events.push(BatchEvent {
            timestamp_us: ev.timestamp_us,
            channel,
            start,
            len: ev.data.len(),
        });
    }
}

/// Bytes an event takes in the file (for progress).
pub fn event_len(ev: &EventRef<'_>) -> u64 {
    (HEADER_LEN + ev.channel.len() + ev.data.len()) as u64
}

/// Channel numbering and the filter, applied once per distinct channel.
struct Channels<'f> {
    keep: &'f (dyn Fn(&str) -> bool + Sync),
    ids: HashMap<String, Option<u32>>,
    names: Arc<Vec<Arc<str>>>,
    /// By the stored bytes (two byte strings may share a lossy name, and then a number).
    raw: HashMap<Vec<u8>, Option<u32>>,
    /// The first [`RECENT`] distinct channels, searched before hashing: a session has a
    /// dozen channels, and comparing a few short names beats SipHash on every event.
    recent: Vec<(Box<[u8]>, Option<u32>)>,
}

/// Channels looked up without hashing.
const RECENT: usize = 32;

impl Channels<'_> {
    #[inline]
    fn id(&mut self, raw: &[u8]) -> Option<u32> {
        if let Some((_, id)) = self.recent.iter().find(|(r, _)| **r == *raw) {
            return *id;
        }
        self.id_slow(raw)
    }

    fn id_slow(&mut self, raw: &[u8]) -> Option<u32> {
        if let Some(&id) = self.raw.get(raw) {
            return id;
        }
        let name = String::from_utf8_lossy(raw);
        let id = match self.ids.get(name.as_ref()) {
            Some(&id) => id,
            None => {
                let id = if (self.keep)(&name) {
                    let n = self.names.len() as u32;
                    Arc::make_mut(&mut self.names).push(Arc::from(name.as_ref()));
                    Some(n)
                } else {
                    None
                };
                self.ids.insert(name.into_owned(), id);
                id
            }
        };
        self.raw.insert(raw.to_vec(), id);
        if self.recent.len() < RECENT {
            self.recent.push((raw.into(), id));
        }
        id
    }
}

/// Reads `files` in order into batches and hands each to `emit`; returns each file's reader
/// statistics. `progress` gets the file bytes of every event (kept or not).
fn read_batches(
    files: &[PathBuf],
    keep: &(dyn Fn(&str) -> bool + Sync),
    progress: &(dyn Fn(u64) + Sync),
    mut emit: impl FnMut(Batch) -> anyhow::Result<bool>,
) -> anyhow::Result<Vec<LogReadStats>> {
    let mut chans = Channels {
        keep,
        ids: HashMap::new(),
        names: Arc::new(Vec::new()),
        raw: HashMap::new(),
        recent: Vec::new(),
    };
    let mut stats = Vec::with_capacity(files.len());
    let mut seq = 0;
    let mut batch = Batch::default();
    let mut pending_progress = 0u64;
    for path in files {
        let mut reader =
            LogReader::open_bulk(path).with_context(|| format!("opening {}", path.display()))?;
        while let Some(ev) = reader
            .next_event_ref()
            .with_context(|| format!("reading {}", path.display()))?
        {
            pending_progress += event_len(&ev);
            let Some(id) = chans.id(ev.channel) else {
                continue;
            };
            if batch.buf.capacity() == 0 {
                batch.buf.reserve(BATCH_BYTES + 64 * 1024);
            }
            batch.push(&ev, id);
            if batch.buf.len() >= BATCH_BYTES {
                batch.seq = seq;
                seq += 1;
                batch.channels = chans.names.clone();
                progress(std::mem::take(&mut pending_progress));
                if !emit(std::mem::take(&mut batch))? {
                    stats.push(reader.stats().clone());
                    return Ok(stats);
                }
            }
        }
        stats.push(reader.stats().clone());
    }
    progress(pending_progress);
    if !batch.events.is_empty() {
        batch.seq = seq;
        batch.channels = chans.names.clone();
        emit(batch)?;
    }
    Ok(stats)
}

/// The whole pipeline: `work` on every batch (on `jobs` threads, each with its own state from
/// `init`), `consume` on every result in batch order (on the calling thread).
pub fn run<S, R>(
    files: &[PathBuf],
    jobs: usize,
    keep: &(dyn Fn(&str) -> bool + Sync),
    progress: &(dyn Fn(u64) + Sync),
    init: impl Fn() -> S + Sync,
    work: impl Fn(&mut S, &Batch) -> anyhow::Result<R> + Sync,
    mut consume: impl FnMut(R) -> anyhow::Result<()>,
) -> anyhow::Result<Vec<LogReadStats>>
where
    R: Send,
{
    let jobs = jobs.max(1);
    let in_flight = 2 * jobs + 2;
    let (batch_tx, batch_rx) = sync_channel::<Batch>(in_flight);
    let batch_rx = Mutex::new(batch_rx);
    let (token_tx, token_rx) = sync_channel::<()>(in_flight);
    for _ in 0..in_flight {
        token_tx.send(()).ok();
    }
    let (result_tx, result_rx) = channel::<(u64, anyhow::Result<R>)>();
    std::thread::scope(|scope| {
        let reader = scope.spawn(move || {
            read_batches(files, keep, progress, |b| {
                // A closed channel means the consumer stopped: stop reading.
                Ok(token_rx.recv().is_ok() && batch_tx.send(b).is_ok())
            })
        });
        for _ in 0..jobs {
            let result_tx = result_tx.clone();
            let (batch_rx, init, work) = (&batch_rx, &init, &work);
            scope.spawn(move || {
                let mut state = init();
                loop {
                    let next = batch_rx.lock().ok().and_then(|rx| rx.recv().ok());
                    let Some(b) = next else { break };
                    let r = work(&mut state, &b);
                    if result_tx.send((b.seq, r)).is_err() {
                        break;
                    }
                }
            });
        }
        drop(result_tx);
        let consumed = consume_in_order(&result_rx, &token_tx, &mut consume);
        // Unblock and stop everything before joining.
        drop(token_tx);
        drop(result_rx);
        let read = reader
            .join()
            .map_err(|_| anyhow::anyhow!("log reader thread panicked"))?;
        consumed?;
        read
    })
}

fn consume_in_order<R>(
    results: &Receiver<(u64, anyhow::Result<R>)>,
    tokens: &SyncSender<()>,
    consume: &mut impl FnMut(R) -> anyhow::Result<()>,
) -> anyhow::Result<()> {
    let mut waiting: BTreeMap<u64, anyhow::Result<R>> = BTreeMap::new();
    let mut next = 0u64;
    while let Ok((seq, r)) = results.recv() {
        waiting.insert(seq, r);
        while let Some(r) = waiting.remove(&next) {
            consume(r?)?;
            next += 1;
            tokens.send(()).ok();
        }
    }
    Ok(())
}
