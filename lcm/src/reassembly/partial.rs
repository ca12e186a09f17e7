//! One message being reassembled: its buffer and an exact record of which fragments and which
//! payload bytes have arrived.
//!
//! liblcm only counts fragments, so a duplicate can "complete" a message with a hole. Here every
//! fragment is recorded by number *and* byte range; ranges may never overlap, so "all fragment
//! numbers seen and covered bytes == msg_size" proves every byte was written exactly once.

use std::collections::BTreeMap;
use std::mem::MaybeUninit;
use std::ops::Bound;
use std::time::Instant;

/// Accounting charge for a partial's fixed parts (struct, map entries, channel).
pub(super) const PARTIAL_OVERHEAD: usize = 256;
/// Accounting charge per recorded byte range (a `BTreeMap` entry, amortised over its node).
pub(super) const RANGE_COST: usize = 32;

/// What happened to one fragment offered to a partial.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) enum Insert {
    /// New data stored.
    Stored,
    /// The same fragment (number, offset, bytes) again; ignored.
    Duplicate,
    /// The fragment contradicts what is stored; the partial must be dropped.
    Inconsistent(Inconsistency),
}

/// How a fragment contradicted its partial message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Inconsistency {
    /// A known fragment number came again with a different offset, length, bytes or channel.
    FragmentChanged {
        /// The fragment number that changed.
        fragment_no: u16,
    },
    /// The fragment's bytes overlap another fragment's.
    Overlap {
        /// The fragment number whose bytes overlap.
        fragment_no: u16,
    },
    /// Every fragment number arrived but the fragments do not cover the whole message.
    Hole,
}

#[derive(Debug)]
pub(super) struct Partial {
    pub msg_size: u32,
    pub n_fragments: u16,
    /// From fragment 0, once it has arrived.
    pub channel: Option<String>,
    /// The message payload, `msg_size` bytes once complete. Its length is the end of the
    /// furthest fragment stored so far: fragments arriving in offset order (every known sender's
    /// order) are appended, so no byte is written twice; only a gap left by an out-of-order
    /// fragment is zero-filled, and filled for real later (ranges never overlap).
    pub buf: Vec<u8>,
    /// Bit per fragment number.
    /// Bits of fragments 0..64 (most messages: no allocation), then `seen_rest` for the others.
    seen_first: u64,
    seen_rest: Vec<u64>,
    seen_count: u32,
    /// Payload bytes written so far (ranges never overlap, so this is exact coverage).
    covered: u64,
    /// Non-empty payload ranges by start: start -> (end, fragment_no).
    ranges: BTreeMap<u32, (u32, u16)>,
    /// Offset fragment 0 arrived with (it may carry no payload bytes, so it can lack a range).
    frag0_offset: Option<u32>,
    pub last_update: Instant,
    /// Tie-breaker in the LRU order.
    pub tick: u64,
}

impl Partial {
    /// Bytes charged against the reassembler's budget for a message of this shape, computed
    /// before anything is allocated. Ranges are non-empty and disjoint, so there can be at most
    /// `min(n_fragments, msg_size)` of them; the charge covers the worst case up front.
    pub fn cost(msg_size: u32, n_fragments: u16) -> usize {
        let bitmap = usize::from(n_fragments).div_ceil(64) * 8;
        let max_ranges = usize::from(n_fragments).min(msg_size as usize);
        PARTIAL_OVERHEAD + msg_size as usize + bitmap + max_ranges * RANGE_COST
    }

    /// A new partial; `buf` is a recycled buffer (any contents, any capacity), so a stream of
    /// large messages does not allocate (or page-fault in) a fresh buffer for each. It is used
    /// only if it fits and is at most twice `msg_size`: the budget charges `msg_size`, so a
    /// huge recycled buffer under a small message would hide memory from it (a sender could
    /// park many that way); with this rule a partial never holds more than twice its charge.
    pub fn new(msg_size: u32, n_fragments: u16, now: Instant, tick: u64, mut buf: Vec<u8>) -> Self {
        buf.clear();
        let size = msg_size as usize;
        if buf.capacity() < size || buf.capacity() > size.saturating_mul(2) {
            // Fresh rather than `reserve`, which would realloc (and copy) the old allocation.
            buf = Vec::with_capacity(size);
        }
        Self {
            msg_size,
            n_fragments,
            channel: None,
            buf,
            seen_first: 0,
            seen_rest: vec![0; usize::from(n_fragments).div_ceil(64).saturating_sub(1)],
            seen_count: 0,
            covered: 0,
            ranges: BTreeMap::new(),
            frag0_offset: None,
            last_update: now,
            tick,
        }
    }

    fn is_seen(&self, no: u16) -> bool {
        let bit = 1u64 << (no % 64);
        match usize::from(no) / 64 {
            0 => self.seen_first & bit != 0,
            w => self.seen_rest.get(w - 1).is_some_and(|x| x & bit != 0),
        }
    }

    /// Offers one fragment. `bytes` are its payload bytes (channel already split off), already
    /// checked by the parser to lie inside `[0, msg_size)` with `no < n_fragments`.
    pub fn insert(&mut self, no: u16, channel: Option<&str>, offset: u32, bytes: &[u8]) -> Insert {
        // Lossless: the parser checked offset + len <= msg_size <= 2^28.
        let end = offset + bytes.len() as u32;
        if self.is_seen(no) {
            let same_place = if bytes.is_empty() {
                self.frag0_offset == Some(offset)
            } else {
                self.ranges.get(&offset) == Some(&(end, no))
            };
            let same_channel = channel.is_none() || channel == self.channel.as_deref();
            let same_bytes = self.buf.get(offset as usize..end as usize) == Some(bytes);
            return if same_place && same_channel && same_bytes {
                Insert::Duplicate
            } else {
                Insert::Inconsistent(Inconsistency::FragmentChanged { fragment_no: no })
            };
        }
        if !bytes.is_empty() {
            if self.overlaps(offset, end) {
                return Insert::Inconsistent(Inconsistency::Overlap { fragment_no: no });
            }
            let (start, stop) = (offset as usize, end as usize);
            if start >= self.buf.len() {
                // The in-order case: append; zeroes only for a gap before an early fragment.
                self.buf.resize(start, 0);
                self.buf.extend_from_slice(bytes);
            } else {
                // Into a zero-filled gap. Ranges are disjoint and `len` is the end of a stored
                // range, so `stop <= len` here; the resize is only a guard.
                if stop > self.buf.len() {
                    self.buf.resize(stop, 0);
                }
                self.buf[start..stop].copy_from_slice(bytes);
            }
        }
        self.record(no, channel, offset, end);
        Insert::Stored
    }

    /// Whether `[offset, end)` overlaps a stored range.
    fn overlaps(&self, offset: u32, end: u32) -> bool {
        let before = self.ranges.range(..=offset).next_back();
        let after = self
            .ranges
            .range((Bound::Excluded(offset), Bound::Unbounded))
            .next();
        before.is_some_and(|(_, &(e, _))| e > offset) || after.is_some_and(|(&s, _)| s < end)
    }

    /// Books a stored fragment (its bytes are in `buf`).
    fn record(&mut self, no: u16, channel: Option<&str>, offset: u32, end: u32) {
        if end > offset {
            self.ranges.insert(offset, (end, no));
            self.covered += u64::from(end - offset);
        }
        if no == 0 {
            self.frag0_offset = Some(offset);
            self.channel = channel.map(str::to_owned);
        }
        let bit = 1u64 << (no % 64);
        match usize::from(no) / 64 {
            0 => self.seen_first |= bit,
            w => {
                if let Some(x) = self.seen_rest.get_mut(w - 1) {
                    *x |= bit;
                }
            }
        }
        self.seen_count += 1;
    }

    /// Where a new fragment's `len` payload bytes at `offset` can be received straight into
    /// the buffer: only for a fragment number not seen yet, with bytes, at or past the end of
    /// what is stored (the in-order case) and overlapping nothing. Anything else (duplicates,
    /// gap fills, contradictions) takes [`Partial::insert`], which compares and judges bytes.
    /// A gap before `offset` is zero-filled now. The returned slice is exactly `len` long and
    /// lies inside the buffer's capacity (`msg_size`); `buf` itself is unchanged until
    /// [`Partial::commit_landed`].
    pub fn landing(&mut self, no: u16, offset: u32, len: usize) -> Option<&mut [MaybeUninit<u8>]> {
        let start = offset as usize;
        // Lossless: the parser checked offset + len <= msg_size <= 2^28.
        let end = offset + len as u32;
        if len == 0 || self.is_seen(no) || start < self.buf.len() || self.overlaps(offset, end) {
            return None;
        }
        self.buf.resize(start, 0);
        self.buf.spare_capacity_mut().get_mut(..len)
    }

    /// Books a fragment whose payload bytes were received into the slice
    /// [`Partial::landing`] returned for the same `no`, `offset` and `len`. Re-checks what
    /// `landing` checked and returns false, booking nothing, if the partial changed since.
    ///
    /// # Safety
    /// All `len` bytes of that slice must have been written since (the kernel reported them
    /// received).
    pub unsafe fn commit_landed(
        &mut self,
        no: u16,
        channel: Option<&str>,
        offset: u32,
        len: usize,
    ) -> bool {
        let start = offset as usize;
        let end = offset + len as u32;
        if len == 0
            || self.is_seen(no)
            || start != self.buf.len()
            || start + len > self.buf.capacity()
            || self.overlaps(offset, end)
        {
            return false;
        }
        // SAFETY: `buf[start..start + len]` lies inside the capacity (checked), is where
        // `landing` pointed (`len == start` still), and the caller guarantees it was written.
        unsafe { self.buf.set_len(start + len) };
        self.record(no, channel, offset, end);
        true
    }

    /// Whether every fragment number has arrived.
    pub fn all_seen(&self) -> bool {
        self.seen_count == u32::from(self.n_fragments)
    }

    /// Whether every payload byte has been written (and fragment 0 gave the channel).
    pub fn fully_covered(&self) -> bool {
        self.covered == u64::from(self.msg_size)
            && self.buf.len() == self.msg_size as usize
            && self.channel.is_some()
    }
}
