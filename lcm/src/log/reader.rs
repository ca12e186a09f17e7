//! Streaming log reader: a window of the file fed to [`parser::step`].
//!
//! The window grows only as far as the event being read (plus 4 bytes to see what follows it),
//! and never beyond what the file still holds, so a lying `data_len` cannot make it allocate:
//! a claim past EOF is judged from the file length alone.
//!
//! The file length is taken once, on first use: a log still being written is read up to the
//! length it had then (its last, half-written event then shows as a truncated tail).

use std::fs::File;
use std::io::{self, BufReader, Read, Seek, SeekFrom};
use std::path::Path;

use super::LogError;
use super::event::{EventHeader, EventRef, HEADER_LEN, LogEvent, SYNC_WORD};
use super::parser::{self, Step};

/// Bytes read at a time when scanning.
const CHUNK: usize = 64 * 1024;
/// Bytes read at a time by [`LogReader::open_bulk`] (whole-file scans: info, export).
pub const BULK_CHUNK: usize = 1024 * 1024;
/// A candidate whose span exceeds the window by more than this is checked by streaming over it
/// before the window grows to hold it (see [`LogReader::precheck`]).
const LARGE_SPAN: u64 = 1 << 20;

/// The outcome of checking a large candidate before reading it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Precheck {
    /// Read it: the parser will accept it.
    Read,
    /// The parser would reject it: skip it without reading it.
    Reject,
}

/// What the reader has seen so far (sequential reading; [`LogReader::seek_to_timestamp`]'s
/// probes are not counted).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct LogReadStats {
    /// Events returned.
    pub events: u64,
    /// Bytes passed over as garbage while resynchronising (not counting a truncated tail).
    pub skipped_bytes: u64,
    /// Runs of garbage resynchronised over.
    pub resyncs: u64,
    /// File offset of a truncated final event, once the reader has reached it.
    pub truncated_tail: Option<u64>,
}

/// Reads events from an LCM log.
#[derive(Debug)]
pub struct LogReader<R: Read + Seek> {
    inner: R,
    /// `buf[start..]` is the window; it begins at file offset `pos`.
    buf: Vec<u8>,
    start: usize,
    pos: u64,
    /// Learned on first use (and lowered if the file turns out shorter).
    file_len: Option<u64>,
    /// A possible truncated tail seen while scanning, and the garbage bytes skipped since it.
    pending_tail: Option<(u64, u64)>,
    /// Garbage bytes skipped since the last event.
    run_skipped: u64,
    /// Reached the end; further calls return `None` without reading.
    done: bool,
    /// Bytes of the event last lent out by [`LogReader::next_event_ref`], dropped from the
    /// window on the next call (the borrow had to end first).
    lent: u64,
    /// Bytes read at a time.
    chunk: usize,
    stats: LogReadStats,
}

impl LogReader<BufReader<File>> {
    /// Opens a log file. The reader does its own buffering; the small `BufReader` only gives the
    /// file reader its conventional type.
    pub fn open(path: impl AsRef<Path>) -> io::Result<Self> {
        Ok(Self::new(BufReader::with_capacity(
            8 * 1024,
            File::open(path)?,
        )))
    }

    /// Opens a log file for one sequential pass over all of it: reads [`BULK_CHUNK`] at a time
    /// (fewer system calls and window moves). The window still grows only as far as the event
    /// being read, so memory stays flat in the log size.
    pub fn open_bulk(path: impl AsRef<Path>) -> io::Result<Self> {
        let mut r = Self::new(BufReader::with_capacity(8 * 1024, File::open(path)?));
        r.chunk = BULK_CHUNK;
        Ok(r)
    }
}

impl<R: Read + Seek> LogReader<R> {
    /// Reads `r` from offset 0 (a log has no header; events are located by file offset),
    /// whatever its current position.
    pub fn new(r: R) -> Self {
        Self {
            inner: r,
            buf: Vec::new(),
            start: 0,
            pos: 0,
            file_len: None,
            pending_tail: None,
            run_skipped: 0,
            done: false,
            lent: 0,
            chunk: CHUNK,
            stats: LogReadStats::default(),
        }
    }

    /// What this reader has read and skipped so far.
    pub fn stats(&self) -> &LogReadStats {
        &self.stats
    }

    #[cfg(test)]
    pub(crate) fn set_chunk(&mut self, chunk: usize) {
        self.chunk = chunk.max(1);
    }

    #[cfg(test)]
    pub(crate) fn buffer_capacity(&self) -> usize {
        self.buf.capacity()
    }

    /// File offset of the next byte the reader will look at.
    pub fn position(&self) -> u64 {
        self.pos + self.lent
    }

    /// Drops the event lent by [`LogReader::next_event_ref`] from the window.
    fn settle(&mut self) {
        if self.lent > 0 {
            let n = std::mem::take(&mut self.lent);
            self.consume(n);
        }
    }

    /// The next event borrowed from the reader's window (no copy, no allocation), or `None` at
    /// the end; the same events, in the same order, with the same statistics as
    /// [`LogReader::next_event`]. The borrow ends before the next call.
    pub fn next_event_ref(&mut self) -> Result<Option<EventRef<'_>>, LogError> {
        self.settle();
        let Some(header) = self.advance()? else {
            return Ok(None);
        };
        self.lent = header.event_len();
        self.stats.events += 1;
        let w = self.window();
        let channel_end = HEADER_LEN + header.channel_len;
        Ok(Some(EventRef {
            eventnum: header.eventnum,
            timestamp_us: header.timestamp_us,
            channel: &w[HEADER_LEN..channel_end],
            data: &w[channel_end..channel_end + header.data_len],
        }))
    }

    /// The next event, or `None` at the end (including after a truncated tail, which is then in
    /// [`LogReadStats::truncated_tail`]).
    pub fn next_event(&mut self) -> Result<Option<LogEvent>, LogError> {
        self.settle();
        let Some(header) = self.advance()? else {
            return Ok(None);
        };
        let w = self.window();
        let channel_end = HEADER_LEN + header.channel_len;
        let event = LogEvent {
            eventnum: header.eventnum,
            timestamp_us: header.timestamp_us,
            channel: String::from_utf8_lossy(&w[HEADER_LEN..channel_end]).into_owned(),
            data: w[channel_end..channel_end + header.data_len].to_vec(),
        };
        self.consume(header.event_len());
        self.stats.events += 1;
        Ok(Some(event))
    }

    /// Positions the reader at the first event whose timestamp is `>= timestamp_us`, or at the
    /// end if there is none, by bisecting on file offsets and resyncing at each probe (as
    /// `eventlog.c` does). Exact for monotone timestamps; for others it lands on *an* event
    /// whose timestamp is `>=` the target and whose predecessor at the probe is `<` it.
    pub fn seek_to_timestamp(&mut self, timestamp_us: i64) -> Result<(), LogError> {
        self.settle();
        // Probes land mid-event and skip bytes that are not garbage: keep them out of the stats.
        let saved = self.stats.clone();
        let result = self.bisect(timestamp_us);
        self.stats = saved;
        // Scanning state restarts at the new position.
        self.pending_tail = None;
        self.run_skipped = 0;
        result
    }

    fn bisect(&mut self, target: i64) -> Result<(), LogError> {
        // P(x): the first event at or after offset x is missing or has timestamp >= target.
        // P is monotone for monotone timestamps; find the smallest x with P(x).
        let file_len = self.file_len()?;
        let mut hi = file_len;
        self.reposition(0)?;
        match self.advance()? {
            Some(h) if h.timestamp_us < target => {}
            _ => return self.reposition(0),
        }
        let mut lo = self.pos; // !P(lo)
        // `hi > lo + 1`, not `hi - lo > 1`: with non-monotone timestamps lo can pass hi.
        while hi > lo + 1 {
            let mid = lo + (hi - lo) / 2;
            self.reposition(mid)?;
            match self.advance()? {
                Some(h) if h.timestamp_us < target => lo = self.pos.max(mid),
                _ => hi = mid,
            }
        }
        self.reposition(hi)?;
        // Leave the window at the found event without consuming it. At the end, stay at `hi`
        // so sequential reading rescans what follows (and reports a truncated tail).
        if self.advance()?.is_none() {
            self.reposition(hi)?;
        }
        Ok(())
    }

    /// Moves to file offset `at`, dropping the window.
    fn reposition(&mut self, at: u64) -> Result<(), LogError> {
        self.inner.seek(SeekFrom::Start(at))?;
        self.buf.clear();
        self.start = 0;
        self.pos = at;
        self.done = false;
        Ok(())
    }

    fn file_len(&mut self) -> Result<u64, LogError> {
        if let Some(len) = self.file_len {
            return Ok(len);
        }
        let here = self.pos + self.window().len() as u64;
        let len = self.inner.seek(SeekFrom::End(0))?;
        self.inner.seek(SeekFrom::Start(here))?;
        self.file_len = Some(len);
        Ok(len)
    }

    fn window(&self) -> &[u8] {
        &self.buf[self.start..]
    }

    /// Bytes of the file after the window.
    fn file_left(&mut self) -> Result<u64, LogError> {
        let end = self.pos + self.window().len() as u64;
        Ok(self.file_len()?.saturating_sub(end))
    }

    /// Drops `n` bytes (at most the window) from the front of the window.
    fn consume(&mut self, n: u64) {
        let n = usize::try_from(n)
            .unwrap_or(usize::MAX)
            .min(self.window().len());
        self.start += n;
        self.pos += n as u64;
        if self.start == self.buf.len() {
            self.buf.clear();
            self.start = 0;
        }
    }

    fn skip_garbage(&mut self, n: usize) {
        self.consume(n as u64);
        self.run_skipped += n as u64;
        if let Some((_, since)) = &mut self.pending_tail {
            *since += n as u64;
        }
    }

    /// Brings the window to at least `need` bytes (or the end of the file), reading in chunks
    /// and never reserving more than the file still holds.
    fn fill(&mut self, need: u64) -> Result<(), LogError> {
        let have = self.window().len() as u64;
        let left = self.file_left()?;
        let target = need.max(have + self.chunk as u64).min(have + left);
        if target <= have {
            return Ok(());
        }
        if self.start > 0 {
            self.buf.drain(..self.start);
            self.start = 0;
        }
        // Lossless: target - have <= left, which the window is about to hold in memory anyway.
        let want = (target - have) as usize;
        self.buf.reserve_exact(want);
        let mut got = 0;
        while got < want {
            let old = self.buf.len();
            self.buf.resize(old + (want - got), 0);
            match self.inner.read(&mut self.buf[old..]) {
                Ok(0) => {
                    self.buf.truncate(old);
                    // The file is shorter than it was: believe the read.
                    self.file_len = Some(self.pos + self.window().len() as u64);
                    break;
                }
                Ok(n) => {
                    self.buf.truncate(old + n);
                    got += n;
                }
                Err(e) if e.kind() == io::ErrorKind::Interrupted => self.buf.truncate(old),
                Err(e) => {
                    self.buf.truncate(old);
                    return Err(e.into());
                }
            }
        }
        Ok(())
    }

    /// Decides a large candidate at the window start the way the parser would, without holding
    /// its span in memory: it is an event if it ends at EOF or before a sync word; otherwise it
    /// is rejected iff a valid header starts inside it. Without this, one corrupted `data_len`
    /// in the middle of a big log would pull up to 2 GiB into the window before being rejected.
    fn precheck(&mut self) -> Result<Precheck, LogError> {
        let Some(header) = EventHeader::parse(self.window()) else {
            return Ok(Precheck::Read);
        };
        let start = self.pos;
        let end = start + header.event_len();
        let resume = start + self.window().len() as u64;
        let file_len = self.file_len()?;
        let verdict = if end >= file_len || self.sync_at(end)? {
            Precheck::Read
        } else if self.header_within(start + 1, end, (end + 4).min(file_len))? {
            Precheck::Reject
        } else {
            Precheck::Read
        };
        // Reads continue at the end of the window.
        self.inner.seek(SeekFrom::Start(resume))?;
        Ok(verdict)
    }

    /// Whether the 4 bytes at file offset `at` are the sync word.
    fn sync_at(&mut self, at: u64) -> Result<bool, LogError> {
        self.inner.seek(SeekFrom::Start(at))?;
        let mut w = [0; 4];
        let mut got = 0;
        while got < 4 {
            match self.inner.read(&mut w[got..]) {
                Ok(0) => return Ok(false),
                Ok(n) => got += n,
                Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                Err(e) => return Err(e.into()),
            }
        }
        Ok(w == SYNC_WORD.to_be_bytes())
    }

    /// Whether a valid header starts at a file offset in `from..to` and ends before `stop`,
    /// streaming in chunks. `stop` is where the parser's window would end, so both agree.
    fn header_within(&mut self, from: u64, to: u64, stop: u64) -> Result<bool, LogError> {
        self.inner.seek(SeekFrom::Start(from))?;
        let mut scratch: Vec<u8> = Vec::with_capacity(CHUNK + HEADER_LEN);
        let mut base = from; // file offset of scratch[0]
        while base < to {
            let old = scratch.len();
            let want = (stop - (base + old as u64)).min(CHUNK as u64) as usize;
            scratch.resize(old + want, 0);
            let n = loop {
                match self.inner.read(&mut scratch[old..]) {
                    Ok(n) => break n,
                    Err(e) if e.kind() == io::ErrorKind::Interrupted => {}
                    Err(e) => return Err(e.into()),
                }
            };
            scratch.truncate(old + n);
            let last = n == 0;
            // A header starting in the last 27 bytes is judged after the next read.
            let complete = if last {
                scratch.len()
            } else {
                scratch.len().saturating_sub(HEADER_LEN - 1)
            };
            let limit = complete.min(usize::try_from(to - base).unwrap_or(usize::MAX));
            if parser::has_header_within(&scratch, 0, limit) {
                return Ok(true);
            }
            if last {
                break;
            }
            scratch.drain(..limit);
            base += limit as u64;
        }
        Ok(false)
    }

    /// Scans to the next event and leaves it at the start of the window, whole.
    fn advance(&mut self) -> Result<Option<EventHeader>, LogError> {
        if self.done {
            return Ok(None);
        }
        loop {
            let left = self.file_left()?;
            match parser::step(self.window(), left) {
                Step::Event { skipped, header } => {
                    self.skip_garbage(skipped);
                    if self.run_skipped > 0 {
                        self.stats.skipped_bytes += self.run_skipped;
                        self.stats.resyncs += 1;
                    }
                    self.run_skipped = 0;
                    self.pending_tail = None;
                    return Ok(Some(header));
                }
                Step::NeedMore { skipped, need } => {
                    self.skip_garbage(skipped);
                    if need > self.window().len() as u64 + LARGE_SPAN
                        && self.precheck()? == Precheck::Reject
                    {
                        self.skip_garbage(1);
                        continue;
                    }
                    let before = (self.window().len(), left);
                    self.fill(need)?;
                    if (self.window().len(), self.file_left()?) == before {
                        // No progress possible (the file shrank under us): treat as EOF.
                        self.file_len = Some(self.pos + self.window().len() as u64);
                    }
                }
                Step::Tail { skipped } => {
                    self.skip_garbage(skipped);
                    if self.pending_tail.is_none() {
                        self.pending_tail = Some((self.pos, 0));
                    }
                    // Keep looking: if an event follows, this candidate was garbage.
                    self.skip_garbage(1);
                }
                Step::End { skipped } => {
                    self.skip_garbage(skipped);
                    let mut garbage = self.run_skipped;
                    if let Some((at, since)) = self.pending_tail.take() {
                        self.stats.truncated_tail = Some(at);
                        // The tail's own bytes are not garbage.
                        garbage = garbage.saturating_sub(since);
                    }
                    if garbage > 0 {
                        self.stats.skipped_bytes += garbage;
                        self.stats.resyncs += 1;
                    }
                    self.run_skipped = 0;
                    self.done = true;
                    return Ok(None);
                }
            }
        }
    }
}

impl<R: Read + Seek> Iterator for LogReader<R> {
    type Item = Result<LogEvent, LogError>;

    /// Ends after the first error, so `filter_map(Result::ok)` cannot spin on a failing file
    /// (`next_event` itself may be retried, and `seek_to_timestamp` resumes iteration).
    fn next(&mut self) -> Option<Self::Item> {
        let item = self.next_event().transpose();
        if matches!(item, Some(Err(_))) {
            self.done = true;
        }
        item
    }
}
