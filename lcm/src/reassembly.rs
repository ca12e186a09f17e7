//! Fragment reassembly as a pure state machine: `(datagram, source, now) -> Outcome`.
//!
//! Rules (spec 1.3, hardened where liblcm is fragile):
//! - Partials are keyed by (source address, seqno). Fragments may arrive in any order and with
//!   any sizes; placement uses `fragment_offset` and the datagram length only.
//! - Each fragment is recorded by number and byte range (module `partial`), so a duplicate is counted
//!   and ignored and can never complete a message with a hole (liblcm's quirk).
//! - A fragment whose `msg_size` or `n_fragments` disagrees with the stored partial drops that
//!   partial and, like liblcm, starts a new one from the new fragment (a sender that restarted and
//!   reused a seqno). Any other contradiction (a known fragment number with another offset,
//!   length, channel or bytes; overlapping ranges; all fragment numbers seen but bytes missing)
//!   drops the partial and the fragment. A malformed LC03 datagram whose header is readable
//!   (e.g. data past `msg_size`) also drops its partial, as liblcm does.
//! - Memory is bounded: each partial is charged `Partial::cost` *before* its buffer is
//!   allocated (the buffer, a fragment bitmap, and a worst-case charge for range bookkeeping), the
//!   sum stays within `max_total_bytes` and the count within `max_partials`, evicting the least
//!   recently updated partial to make room. A partial that could never fit is refused.
//! - Partials not updated for longer than `max_age` expire, checked lazily on every push and by
//!   [`Reassembler::expire`]. Time is always passed in.
//! - A one-fragment message (fragment 0 of 1 covering it all) is delivered straight from the
//!   datagram: no buffer, no budget, no eviction.
//! - Zero copy: a receiver that can read a fragment's header before its payload (`MSG_PEEK`)
//!   asks [`Reassembler::landing`] where the payload goes, receives it there, and books it with
//!   [`Reassembler::commit_landed`]; only new in-order fragments get a landing, every other case
//!   goes through [`Reassembler::push`], so both paths give the same outcomes and counters.
//!   Buffers fill in offset order without zero-filling and are recycled between messages.
//! - The last [`RECENT_COMPLETED`] completed (source, seqno) keys are remembered for `max_age`,
//!   so a late duplicate fragment of a delivered message is counted as a duplicate instead of
//!   opening a new partial (which would tie up a whole message's budget, or, for a one-fragment
//!   message, deliver it twice). Duplicated *short* datagrams are delivered twice, as in liblcm:
//!   they carry nothing to tell them apart from a restarted sender.

mod key_hash;
mod partial;

use std::collections::{BTreeMap, HashMap, VecDeque};
use std::mem::MaybeUninit;
use std::net::SocketAddr;
use std::time::{Duration, Instant};

use crate::wire::{
    Datagram, FragmentHeader, Malformed, fragment_seqno, parse_datagram, split_channel,
};
use key_hash::KeyHashBuilder;
pub use partial::Inconsistency;
use partial::{Insert, Partial};

/// Limits of the reassembler.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct ReassemblerConfig {
    /// Budget for all partial messages together, in accounted bytes (see `Partial::cost`).
    /// Default 16 MiB, like liblcm.
    pub max_total_bytes: usize,
    /// Most partial messages held at once. Default 1000, like liblcm.
    pub max_partials: usize,
    /// A partial not updated for longer than this expires. Default 2 s: the fragments of one
    /// message leave the sender back to back, so a gap of seconds means a fragment was lost
    /// (liblcm has no timeout and keeps such partials until LRU eviction).
    pub max_age: Duration,
}

impl Default for ReassemblerConfig {
    fn default() -> Self {
        Self {
            max_total_bytes: 16 << 20,
            max_partials: 1000,
            max_age: Duration::from_secs(2),
        }
    }
}

/// Counters since the reassembler was created (`bytes_buffered` and `partials` are current).
#[derive(Debug, Clone, Default, PartialEq, Eq)]
pub struct ReassemblyStats {
    /// Every datagram pushed.
    pub datagrams: u64,
    /// Valid LC02 datagrams (each one a delivered message).
    pub short: u64,
    /// Valid LC03 datagrams.
    pub fragments: u64,
    /// Of `fragments`, those received straight into their reassembly buffer
    /// ([`Reassembler::commit_landed`]) instead of being copied there by `push`.
    pub landed: u64,
    /// Fragmented messages delivered complete.
    pub completed: u64,
    /// Datagrams that failed [`parse_datagram`].
    pub malformed: u64,
    /// Fragments that repeated one already stored (ignored).
    pub duplicate_fragments: u64,
    /// Fragments that contradicted their partial (which was dropped).
    pub inconsistent: u64,
    /// Partials dropped because a malformed or inconsistent fragment of theirs arrived.
    pub discarded_partials: u64,
    /// Partials evicted (least recently updated first) to make room for a new one.
    pub evicted: u64,
    /// Partials dropped by `max_age`.
    pub expired: u64,
    /// Fragments refused because their message could never fit the budget.
    pub oversized: u64,
    /// Accounted bytes currently held by partials (always `<= max_total_bytes`).
    pub bytes_buffered: usize,
    /// Partials currently held (always `<= max_partials`).
    pub partials: usize,
}

/// Why a datagram produced no message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DropReason {
    /// The datagram failed [`parse_datagram`].
    Malformed(Malformed),
    /// A repeat of a stored fragment.
    DuplicateFragment,
    /// The fragment contradicted its partial; both were dropped.
    Inconsistent(Inconsistency),
    /// The message is larger than the whole budget (or `max_partials` is 0).
    Oversized,
}

/// What one datagram produced.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Outcome<'a> {
    /// A complete message. Short messages borrow the datagram, fragmented ones the
    /// reassembler's buffer (valid until the next call).
    Complete {
        /// The channel name from the datagram header.
        channel: &'a str,
        /// The whole message (for typed messages: fingerprint + body).
        payload: &'a [u8],
        /// The sender's sequence number of the message.
        seqno: u32,
    },
    /// Fragment stored; the message is not complete yet.
    Pending,
    /// Nothing delivered (counted in [`ReassemblyStats`]).
    Dropped(DropReason),
}

type Key = (SocketAddr, u32);

/// How many recently completed fragmented messages are remembered to recognise late duplicates.
pub const RECENT_COMPLETED: usize = 256;

/// The shape of a completed message, to tell a late duplicate from a new message.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
struct Completed {
    msg_size: u32,
    n_fragments: u16,
    at: Instant,
}

/// Reassembles LCM messages from datagrams of any number of senders.
#[derive(Debug)]
pub struct Reassembler {
    cfg: ReassemblerConfig,
    partials: HashMap<Key, Partial, KeyHashBuilder>,
    /// LRU order: (last update, tick) -> key. The first entry is the stalest partial.
    lru: BTreeMap<(Instant, u64), Key>,
    next_tick: u64,
    stats: ReassemblyStats,
    /// Recently completed keys, oldest first, and their shapes.
    recent_order: VecDeque<(Key, Instant)>,
    recent: HashMap<Key, Completed, KeyHashBuilder>,
    /// The last reassembled message, which `Outcome::Complete` borrows.
    done_channel: String,
    done_payload: Vec<u8>,
    /// The buffer of the message completed before that one, kept for the next partial (see
    /// [`SPARE_MAX_FRACTION`]).
    spare: Vec<u8>,
}

/// A completed message's buffer is kept for reuse only if it is at most this fraction of
/// `max_total_bytes` (4 MiB by default): recycling saves an allocation and, for buffers above
/// malloc's mmap threshold, a page fault per 4 KiB; keeping a huge one would hold memory outside
/// the budget for nothing.
pub const SPARE_MAX_FRACTION: usize = 4;

impl Reassembler {
    /// An empty reassembler bounded by `cfg`'s memory budget and partial-message limits.
    pub fn new(cfg: ReassemblerConfig) -> Self {
        Self {
            cfg,
            partials: HashMap::default(),
            lru: BTreeMap::new(),
            next_tick: 0,
            stats: ReassemblyStats::default(),
            recent_order: VecDeque::new(),
            recent: HashMap::default(),
            done_channel: String::new(),
            done_payload: Vec::new(),
            spare: Vec::new(),
        }
    }

    /// The limits it was built with.
    pub fn config(&self) -> &ReassemblerConfig {
        &self.cfg
    }

    /// What it has received, delivered and dropped since it was built.
    pub fn stats(&self) -> &ReassemblyStats {
        &self.stats
    }

    /// Feeds one datagram received from `source` at `now`.
    pub fn push<'a>(
        &'a mut self,
        datagram: &'a [u8],
        source: SocketAddr,
        now: Instant,
    ) -> Outcome<'a> {
        self.stats.datagrams += 1;
        self.expire(now);
        let parsed = match parse_datagram(datagram) {
            Ok(p) => p,
            Err(why) => {
                self.stats.malformed += 1;
                if let Some(seqno) = fragment_seqno(datagram)
                    && self.remove((source, seqno)).is_some()
                {
                    self.stats.discarded_partials += 1;
                }
                return Outcome::Dropped(DropReason::Malformed(why));
            }
        };
        match parsed {
            Datagram::Short {
                seqno,
                channel,
                payload,
            } => {
                self.stats.short += 1;
                Outcome::Complete {
                    channel,
                    payload,
                    seqno,
                }
            }
            Datagram::Fragment {
                seqno,
                msg_size,
                offset,
                fragment_no,
                n_fragments,
                data,
            } => {
                self.stats.fragments += 1;
                self.push_fragment(
                    (source, seqno),
                    msg_size,
                    offset,
                    fragment_no,
                    n_fragments,
                    data,
                    now,
                )
            }
        }
    }

    #[allow(clippy::too_many_arguments)] // the fields of one parsed fragment header
    fn push_fragment<'a>(
        &'a mut self,
        key: Key,
        msg_size: u32,
        offset: u32,
        fragment_no: u16,
        n_fragments: u16,
        data: &'a [u8],
        now: Instant,
    ) -> Outcome<'a> {
        let (channel, bytes) = if fragment_no == 0 {
            match split_channel(data) {
                Ok((c, b)) => (Some(c), b),
                // parse_datagram already checked fragment 0's channel.
                Err(why) => return Outcome::Dropped(DropReason::Malformed(why)),
            }
        } else {
            (None, data)
        };

        if let Some(done) = self.recent.get(&key)
            && !self.partials.contains_key(&key)
        {
            if done.msg_size == msg_size && done.n_fragments == n_fragments {
                self.stats.duplicate_fragments += 1;
                return Outcome::Dropped(DropReason::DuplicateFragment);
            }
            // Same key, other shape: a new message (a restarted sender), not a duplicate.
            self.recent.remove(&key);
        }

        // A different shape for the same (source, seqno): the old partial is stale (the sender
        // restarted or the seqno wrapped); drop it and start over from this fragment.
        if self
            .partials
            .get(&key)
            .is_some_and(|p| p.msg_size != msg_size || p.n_fragments != n_fragments)
        {
            self.remove(key);
            self.stats.inconsistent += 1;
            self.stats.discarded_partials += 1;
        }

        // A one-fragment message needs no buffer: deliver it from the datagram, and never let it
        // evict a real partial to make room.
        if n_fragments == 1
            && !self.partials.contains_key(&key)
            && let Some(channel) = channel
        {
            if offset != 0 || bytes.len() != msg_size as usize {
                self.stats.inconsistent += 1;
                return Outcome::Dropped(DropReason::Inconsistent(Inconsistency::Hole));
            }
            self.stats.completed += 1;
            self.remember_completed(key, msg_size, n_fragments, now);
            return Outcome::Complete {
                channel,
                payload: bytes,
                seqno: key.1,
            };
        }

        if !self.partials.contains_key(&key) && !self.admit(key, msg_size, n_fragments, now) {
            self.stats.oversized += 1;
            return Outcome::Dropped(DropReason::Oversized);
        }
        let Some(p) = self.partials.get_mut(&key) else {
            return Outcome::Dropped(DropReason::Oversized);
        };
        match p.insert(fragment_no, channel, offset, bytes) {
            Insert::Duplicate => {
                self.stats.duplicate_fragments += 1;
                Outcome::Dropped(DropReason::DuplicateFragment)
            }
            Insert::Inconsistent(why) => self.discard(key, why),
            Insert::Stored => self.stored(key, now),
        }
    }

    /// After a fragment of `key` was stored: completes the message or refreshes its LRU place.
    fn stored(&mut self, key: Key, now: Instant) -> Outcome<'_> {
        let Some(p) = self.partials.get_mut(&key) else {
            return Outcome::Pending;
        };
        if p.all_seen() {
            if !p.fully_covered() {
                return self.discard(key, Inconsistency::Hole);
            }
            return self.finish(key, now);
        }
        let old_lru = (p.last_update, p.tick);
        let tick = self.next_tick;
        self.next_tick += 1;
        p.last_update = now;
        p.tick = tick;
        self.lru.remove(&old_lru);
        self.lru.insert((now, tick), key);
        Outcome::Pending
    }

    /// Zero-copy receive, step 1: given a fragment's header (read with `MSG_PEEK`, validated by
    /// [`parse_fragment_header`](crate::wire::parse_fragment_header)), returns where its `payload_len` payload bytes should be
    /// received — straight into its partial's buffer — or `None` when the fragment must take
    /// the ordinary [`Reassembler::push`] (a one-fragment message, a duplicate or late
    /// duplicate, a changed shape, a gap fill, an overlap, or a message that does not fit: every
    /// case where bytes must be compared or something counted). May create the partial (as
    /// `push` would, with the same budget and eviction) and zero-fill a gap before `offset`;
    /// counts nothing until [`Reassembler::commit_landed`].
    pub fn landing(
        &mut self,
        h: &FragmentHeader<'_>,
        source: SocketAddr,
        now: Instant,
    ) -> Option<&mut [MaybeUninit<u8>]> {
        if h.n_fragments == 1 || h.payload_len == 0 {
            return None;
        }
        let key = (source, h.seqno);
        self.expire(now);
        match self.partials.get(&key) {
            Some(p) if p.msg_size != h.msg_size || p.n_fragments != h.n_fragments => return None,
            Some(_) => {}
            None => {
                if self.recent.contains_key(&key)
                    || !self.admit(key, h.msg_size, h.n_fragments, now)
                {
                    return None;
                }
            }
        }
        self.partials
            .get_mut(&key)?
            .landing(h.fragment_no, h.offset, h.payload_len)
    }

    /// Zero-copy receive, step 2: books the fragment whose payload was received into the slice
    /// [`Reassembler::landing`] returned for the same header, source and time, and goes on as
    /// [`Reassembler::push`] would have (same counters, same outcome). `None` if the partial
    /// changed in between so nothing could be booked (the caller then drops the datagram).
    ///
    /// # Safety
    /// Every byte of the slice `landing` returned must have been written since.
    pub unsafe fn commit_landed(
        &mut self,
        h: &FragmentHeader<'_>,
        source: SocketAddr,
        now: Instant,
    ) -> Option<Outcome<'_>> {
        let key = (source, h.seqno);
        let p = self.partials.get_mut(&key)?;
        // SAFETY: forwarded from the caller; `Partial::commit_landed` re-checks the rest.
        let booked = unsafe { p.commit_landed(h.fragment_no, h.channel, h.offset, h.payload_len) };
        if !booked {
            return None;
        }
        self.stats.datagrams += 1;
        self.stats.fragments += 1;
        self.stats.landed += 1;
        Some(self.stored(key, now))
    }

    /// Makes room for and creates a partial; false if it can never fit.
    fn admit(&mut self, key: Key, msg_size: u32, n_fragments: u16, now: Instant) -> bool {
        let cost = Partial::cost(msg_size, n_fragments);
        if cost > self.cfg.max_total_bytes || self.cfg.max_partials == 0 {
            return false;
        }
        while self.stats.bytes_buffered + cost > self.cfg.max_total_bytes
            || self.partials.len() >= self.cfg.max_partials
        {
            let Some((_, victim)) = self.lru.pop_first() else {
                // Unreachable while accounting is consistent; refuse rather than overspend.
                return false;
            };
            self.remove_unlinked(victim);
            self.stats.evicted += 1;
        }
        let tick = self.next_tick;
        self.next_tick += 1;
        let spare = std::mem::take(&mut self.spare);
        self.partials
            .insert(key, Partial::new(msg_size, n_fragments, now, tick, spare));
        self.lru.insert((now, tick), key);
        self.stats.bytes_buffered += cost;
        self.stats.partials = self.partials.len();
        true
    }

    fn discard(&mut self, key: Key, why: Inconsistency) -> Outcome<'_> {
        self.remove(key);
        self.stats.inconsistent += 1;
        self.stats.discarded_partials += 1;
        Outcome::Dropped(DropReason::Inconsistent(why))
    }

    fn finish(&mut self, key: Key, now: Instant) -> Outcome<'_> {
        let Some(p) = self.remove(key) else {
            return Outcome::Pending;
        };
        self.stats.completed += 1;
        self.remember_completed(key, p.msg_size, p.n_fragments, now);
        self.done_channel = p.channel.unwrap_or_default();
        let previous = std::mem::replace(&mut self.done_payload, p.buf);
        if previous.capacity() <= self.cfg.max_total_bytes / SPARE_MAX_FRACTION {
            self.spare = previous;
        }
        Outcome::Complete {
            channel: &self.done_channel,
            payload: &self.done_payload,
            seqno: key.1,
        }
    }

    fn remember_completed(&mut self, key: Key, msg_size: u32, n_fragments: u16, at: Instant) {
        self.recent.insert(
            key,
            Completed {
                msg_size,
                n_fragments,
                at,
            },
        );
        self.recent_order.push_back((key, at));
        while self.recent_order.len() > RECENT_COMPLETED {
            self.forget_oldest_completed();
        }
    }

    fn forget_oldest_completed(&mut self) {
        if let Some((key, at)) = self.recent_order.pop_front()
            && self.recent.get(&key).is_some_and(|c| c.at == at)
        {
            self.recent.remove(&key);
        }
    }

    /// Removes a partial and its LRU entry, releasing its budget.
    fn remove(&mut self, key: Key) -> Option<Partial> {
        let p = self.partials.get(&key)?;
        self.lru.remove(&(p.last_update, p.tick));
        self.remove_unlinked(key)
    }

    /// Removes a partial whose LRU entry is already gone.
    fn remove_unlinked(&mut self, key: Key) -> Option<Partial> {
        let p = self.partials.remove(&key)?;
        self.stats.bytes_buffered -= Partial::cost(p.msg_size, p.n_fragments);
        self.stats.partials = self.partials.len();
        Some(p)
    }

    /// Drops every partial not updated for longer than `max_age` before `now`.
    pub fn expire(&mut self, now: Instant) {
        while let Some((&(last, _), &key)) = self.lru.first_key_value() {
            if now.saturating_duration_since(last) <= self.cfg.max_age {
                break;
            }
            self.lru.pop_first();
            self.remove_unlinked(key);
            self.stats.expired += 1;
        }
        while self
            .recent_order
            .front()
            .is_some_and(|&(_, at)| now.saturating_duration_since(at) > self.cfg.max_age)
        {
            self.forget_oldest_completed();
        }
    }
}

#[cfg(test)]
mod tests;
