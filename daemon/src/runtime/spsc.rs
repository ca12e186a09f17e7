//! The hand-offs between the loop thread and the bus side, built so that the loop never waits
//! for another thread's progress (RELIABILITY.md, open finding 3).
//!
//! Why not `crossbeam_queue::ArrayQueue` (what these were): its `pop` can wait for a producer
//! that has claimed a slot but not yet written it (it spins, then `sched_yield`s). With the loop
//! at SCHED_FIFO and a SCHED_OTHER bus task preempted mid-push on the loop's CPU, the yield never
//! lets the producer run there: 100–220 ms ticks, traced with perf. Its `push` has the mirror
//! case against a preempted `pop`.
//!
//! - [`Spsc`]: a FIFO, `rtrb`'s wait-free single-producer single-consumer ring. Each end is a
//!   plain index the other end only reads: a push writes its slot and then publishes the new
//!   tail, a pop reads the published tail. There is no state in which one end waits for the
//!   other to finish an operation, so a producer preempted mid-push cannot hold up a pop (the
//!   pop just does not see that item yet) — pausing a producer "mid-push" so that the consumer
//!   waits is impossible by construction, which is why the tests show the loop's side returning
//!   while the other end is held, rather than trying to provoke such a pause.
//! - [`Latest`]: a latest-value slot (a triple buffer) for the intents: the producer always
//!   stores the newest value and learns whether it displaced one the loop never took (counted
//!   as `*_intent_dropped`); the loop takes the newest in one wait-free swap. A ring cannot do
//!   this: its producer cannot overwrite the oldest entry.
//!
//! The ends: rtrb's `Producer`/`Consumer` are `Send` but not `Sync` (one thread per end), yet
//! `Shared` is shared by reference. So each end sits in its own `Mutex`. In practice each mutex
//! is used by exactly one thread (the loop on its end, one bus task or the publisher on the
//! other), so it is never contended — the mutex only makes the sharing sound. The loop's end is
//! taken with `try_lock` only, never `lock`: a failed `try_lock` (possible only if some other
//! thread misuses the loop's end, e.g. a test) reads as "nothing this tick" — `pop` returns
//! None, `push` hands the item back (a counted drop) — and is counted in `loop_busy`; so even a
//! misuse cannot make the loop wait. The other end may `lock`: it can only wait for another
//! thread on the same end, never for the loop. Which end is the loop's is fixed at construction
//! ([`Spsc::to_loop`], [`Spsc::from_loop`]; a [`Latest`] always feeds the loop).
//!
//! A poisoned mutex (a thread panicked holding an end) is used anyway: every operation under the
//! lock leaves the end consistent (rtrb's own invariants; one index for [`Latest`]).

use std::cell::UnsafeCell;
use std::fmt;
use std::sync::atomic::{AtomicU8, AtomicU64, Ordering};
use std::sync::{Mutex, MutexGuard, PoisonError, TryLockError};

use rtrb::{Consumer, Producer, PushError, RingBuffer};

/// Which end of a queue the loop thread uses.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LoopEnd {
    /// Bus → loop: the loop pops.
    Consumer,
    /// Loop → bus: the loop pushes.
    Producer,
}

/// Takes one end of a queue: `try_lock` on the loop's end (None, counted in `busy`, when it is
/// held), `lock` on the other.
fn take_end<'a, E>(m: &'a Mutex<E>, on_loop: bool, busy: &AtomicU64) -> Option<MutexGuard<'a, E>> {
    if !on_loop {
        return Some(m.lock().unwrap_or_else(PoisonError::into_inner));
    }
    match m.try_lock() {
        Ok(g) => Some(g),
        Err(TryLockError::Poisoned(p)) => Some(p.into_inner()),
        Err(TryLockError::WouldBlock) => {
            busy.fetch_add(1, Ordering::Relaxed);
            None
        }
    }
}

/// A bounded wait-free FIFO between the loop and one other thread (see the module docs).
pub struct Spsc<T> {
    producer: Mutex<Producer<T>>,
    consumer: Mutex<Consumer<T>>,
    capacity: usize,
    loop_end: LoopEnd,
    loop_busy: AtomicU64,
}

impl<T> Spsc<T> {
    /// A queue of `capacity` slots (allocated here, never again) whose `loop_end` is the loop's.
    pub fn new(capacity: usize, loop_end: LoopEnd) -> Self {
        let (producer, consumer) = RingBuffer::new(capacity);
        Self {
            producer: Mutex::new(producer),
            consumer: Mutex::new(consumer),
            capacity,
            loop_end,
            loop_busy: AtomicU64::new(0),
        }
    }

    /// Bus → loop (the loop pops).
    pub fn to_loop(capacity: usize) -> Self {
        Self::new(capacity, LoopEnd::Consumer)
    }

    /// Loop → bus (the loop pushes).
    pub fn from_loop(capacity: usize) -> Self {
        Self::new(capacity, LoopEnd::Producer)
    }

    /// Appends `item`; gives it back when the queue is full (or, on the loop's end, when that
    /// end is held by another thread).
    pub fn push(&self, item: T) -> Result<(), T> {
        let on_loop = self.loop_end == LoopEnd::Producer;
        let Some(mut p) = take_end(&self.producer, on_loop, &self.loop_busy) else {
            return Err(item);
        };
        p.push(item).map_err(|PushError::Full(back)| back)
    }

    /// The oldest item, or None when empty (or, on the loop's end, when that end is held by
    /// another thread).
    pub fn pop(&self) -> Option<T> {
        let on_loop = self.loop_end == LoopEnd::Consumer;
        take_end(&self.consumer, on_loop, &self.loop_busy)?
            .pop()
            .ok()
    }

    /// Items the queue holds at most; a push beyond it is refused.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// Times the loop found its end held by another thread (0 unless something misuses it).
    pub fn loop_busy(&self) -> u64 {
        self.loop_busy.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
impl<T> Spsc<T> {
    /// Holds the producer end (as a producer preempted mid-push would), for tests.
    pub(crate) fn hold_producer(&self) -> MutexGuard<'_, Producer<T>> {
        self.producer.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Holds the consumer end (as a consumer preempted mid-pop would), for tests.
    pub(crate) fn hold_consumer(&self) -> MutexGuard<'_, Consumer<T>> {
        self.consumer.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

impl<T> fmt::Debug for Spsc<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Spsc")
            .field("capacity", &self.capacity)
            .field("loop_end", &self.loop_end)
            .field("loop_busy", &self.loop_busy())
            .finish_non_exhaustive()
    }
}

/// Set in [`Latest`]'s `back` index when the back slot holds a value the reader has not taken.
const FRESH: u8 = 0b100;
const INDEX: u8 = 0b011;

/// A wait-free latest-value slot from one producer to the loop (a triple buffer).
///
/// Three slots; at any time the writer owns one, the reader owns one, and the third is the
/// "back" slot named by `back` (with `FRESH` when it holds an unread value). Those three
/// indices are always a permutation of 0, 1, 2, so no slot is ever touched by both sides:
/// - write: fill the writer's slot, then swap it in as the back slot (marked fresh) and take
///   the old back slot as the writer's; if that one was fresh, its value was never read and is
///   handed back to the caller (displaced).
/// - read: if the back slot is fresh, swap the reader's slot in as the back slot (not fresh)
///   and take the old back slot, whose value is the newest.
///
/// Each side is one atomic swap, no loop, no waiting. The swaps are AcqRel: a slot's contents
/// are written before the swap (Release) that hands the slot over, and read after the swap
/// (Acquire) that receives it. The writer's and the reader's slot indices live in mutexes
/// (exclusive use of each side, as for [`Spsc`]); the loop's (the reader's) is `try_lock`ed.
pub struct Latest<T> {
    slots: Box<[UnsafeCell<Option<T>>; 3]>,
    /// The back slot's index, | [`FRESH`] when it holds an unread value.
    back: AtomicU8,
    writer: Mutex<u8>,
    reader: Mutex<u8>,
    loop_busy: AtomicU64,
}

// SAFETY: values of T move from the writer's thread to the reader's (hence T: Send). No `&T`
// is ever handed out, and a slot is accessed only by the side whose index names it, under that
// side's mutex (see the type's docs): the slots are never accessed concurrently.
unsafe impl<T: Send> Send for Latest<T> {}
// SAFETY: as above; `&Latest` only gives access through the mutex-guarded protocol.
unsafe impl<T: Send> Sync for Latest<T> {}

impl<T> Default for Latest<T> {
    fn default() -> Self {
        Self::new()
    }
}

impl<T> Latest<T> {
    /// An empty slot: `pop` returns None until the first push.
    pub fn new() -> Self {
        Self {
            slots: Box::new([
                UnsafeCell::new(None),
                UnsafeCell::new(None),
                UnsafeCell::new(None),
            ]),
            back: AtomicU8::new(1),
            writer: Mutex::new(0),
            reader: Mutex::new(2),
            loop_busy: AtomicU64::new(0),
        }
    }

    /// Stores `value` as the newest; returns the value it displaced if the loop never took that
    /// one (as `ArrayQueue::force_push` returned its displaced oldest entry). Producer side.
    pub fn force_push(&self, value: T) -> Option<T> {
        let mut w = self.writer.lock().unwrap_or_else(PoisonError::into_inner);
        self.store(&mut w, value)
    }

    /// Stores `value` only if the loop has taken the previous one (a one-slot queue); gives it
    /// back otherwise. Producer side.
    pub fn push(&self, value: T) -> Result<(), T> {
        let mut w = self.writer.lock().unwrap_or_else(PoisonError::into_inner);
        if self.back.load(Ordering::Acquire) & FRESH != 0 {
            return Err(value);
        }
        // Only a writer sets FRESH and we hold the writer's lock: nothing can be displaced.
        let displaced = self.store(&mut w, value);
        debug_assert!(displaced.is_none());
        Ok(())
    }

    /// The write (see the type's docs); `w` is the writer's slot index, under its lock.
    fn store(&self, w: &mut u8, value: T) -> Option<T> {
        let slot = self.slots[usize::from(*w)].get();
        // SAFETY: slot *w is the writer's (the index permutation) and the caller holds the
        // writer's lock: nobody else accesses it.
        unsafe { *slot = Some(value) };
        let prev = self.back.swap(*w | FRESH, Ordering::AcqRel);
        *w = prev & INDEX;
        let slot = self.slots[usize::from(*w)].get();
        // SAFETY: slot prev & INDEX became the writer's by the swap (Acquire: the reader's last
        // access to it, if it came from the reader, happened before the reader's Release swap).
        let old = unsafe { (*slot).take() };
        // A slot that was not fresh came from the reader, which took its value (None here).
        if prev & FRESH != 0 { old } else { None }
    }

    /// The newest value not yet taken, or None (nothing new, or the reader end held by another
    /// thread). The loop's side: `try_lock` only, one atomic swap.
    pub fn pop(&self) -> Option<T> {
        let mut r = take_end(&self.reader, true, &self.loop_busy)?;
        if self.back.load(Ordering::Relaxed) & FRESH == 0 {
            return None;
        }
        let prev = self.back.swap(*r, Ordering::AcqRel);
        // Only the reader clears FRESH, so the back slot is still fresh (perhaps newer still).
        debug_assert!(prev & FRESH != 0);
        *r = prev & INDEX;
        let slot = self.slots[usize::from(*r)].get();
        // SAFETY: slot prev & INDEX became the reader's by the swap, which (Acquire) follows
        // the writer's Release swap after it filled the slot; we hold the reader lock.
        unsafe { (*slot).take() }
    }

    /// Times the loop found the reader end held by another thread (0 unless misused).
    pub fn loop_busy(&self) -> u64 {
        self.loop_busy.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
impl<T> Latest<T> {
    /// Holds the writer's end (as a producer preempted mid-write would), for tests.
    pub(crate) fn hold_writer(&self) -> MutexGuard<'_, u8> {
        self.writer.lock().unwrap_or_else(PoisonError::into_inner)
    }
}

impl<T> fmt::Debug for Latest<T> {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.debug_struct("Latest")
            .field("fresh", &(self.back.load(Ordering::Relaxed) & FRESH != 0))
            .field("loop_busy", &self.loop_busy())
            .finish_non_exhaustive()
    }
}

#[cfg(test)]
mod tests {
    use std::sync::{Arc, Barrier};
    use std::time::{Duration, Instant};

    use super::*;

    /// Runs `hold` on another thread while it holds `m`, until `f` (on this thread) returns.
    fn while_held<E: Send, R>(m: &Mutex<E>, f: impl FnOnce() -> R) -> R {
        let (held, release) = (Barrier::new(2), Barrier::new(2));
        std::thread::scope(|s| {
            s.spawn(|| {
                let _g = m.lock().unwrap_or_else(PoisonError::into_inner);
                held.wait();
                release.wait();
            });
            held.wait();
            let r = f();
            release.wait();
            r
        })
    }

    #[test]
    fn spsc_is_fifo_gives_the_item_back_when_full_and_pops_none_when_empty() {
        for q in [Spsc::to_loop(3), Spsc::from_loop(3)] {
            assert_eq!(q.pop(), None);
            assert_eq!((q.push(1), q.push(2), q.push(3)), (Ok(()), Ok(()), Ok(())));
            assert_eq!(q.push(4), Err(4), "full");
            assert_eq!(q.pop(), Some(1));
            assert_eq!(q.push(5), Ok(()));
            let rest: Vec<_> = std::iter::from_fn(|| q.pop()).collect();
            assert_eq!(rest, [2, 3, 5]);
            assert_eq!((q.pop(), q.capacity(), q.loop_busy()), (None, 3, 0));
        }
    }

    /// The loop's pop while another thread holds the consumer end: None at once (not after
    /// the holder lets go), counted; the item is still there afterwards.
    #[test]
    fn the_loops_pop_returns_at_once_while_its_end_is_held() {
        let q = Spsc::to_loop(4);
        assert_eq!(q.push(7), Ok(()));
        let (got, took) = while_held(&q.consumer, || {
            let t = Instant::now();
            (q.pop(), t.elapsed())
        });
        assert_eq!(got, None);
        assert!(took < Duration::from_millis(50), "pop took {took:?}");
        assert_eq!(q.loop_busy(), 1);
        assert_eq!(q.pop(), Some(7));
    }

    /// The loop's push while another thread holds the producer end: the item back at once.
    #[test]
    fn the_loops_push_returns_at_once_while_its_end_is_held() {
        let q = Spsc::from_loop(4);
        let got = while_held(&q.producer, || q.push(9));
        assert_eq!((got, q.loop_busy()), (Err(9), 1));
        assert_eq!(q.push(9), Ok(()));
        assert_eq!(q.pop(), Some(9));
    }

    /// A producer holding its end (as if paused mid-push) does not stop the loop's pop from
    /// returning what was already pushed, at once.
    #[test]
    fn the_loops_pop_does_not_wait_for_a_producer_holding_its_end() {
        let q = Spsc::to_loop(4);
        assert_eq!(q.push(1), Ok(()));
        let (first, second, took) = while_held(&q.producer, || {
            let t = Instant::now();
            (q.pop(), q.pop(), t.elapsed())
        });
        assert_eq!((first, second), (Some(1), None));
        assert!(took < Duration::from_millis(50), "pop took {took:?}");
        assert_eq!(q.loop_busy(), 0);
    }

    /// The other end waits for its lock rather than dropping: a bus push that met another
    /// holder of the producer end lands once that holder lets go.
    #[test]
    fn the_other_end_waits_for_its_lock_instead_of_failing() {
        let q = Arc::new(Spsc::to_loop(4));
        let guard = q.producer.lock().unwrap_or_else(PoisonError::into_inner);
        let q2 = q.clone();
        let pusher = std::thread::spawn(move || q2.push(3));
        std::thread::sleep(Duration::from_millis(30));
        assert!(!pusher.is_finished(), "push did not wait for the lock");
        drop(guard);
        assert_eq!(pusher.join().ok(), Some(Ok(())));
        assert_eq!(q.pop(), Some(3));
    }

    #[test]
    fn spsc_across_threads_delivers_everything_in_order() {
        const N: u64 = 100_000;
        let q = Arc::new(Spsc::to_loop(16));
        let q2 = q.clone();
        let producer = std::thread::spawn(move || {
            for i in 0..N {
                let mut v = i;
                while let Err(back) = q2.push(v) {
                    v = back;
                    std::thread::yield_now();
                }
            }
        });
        let mut next = 0;
        while next < N {
            match q.pop() {
                Some(v) => {
                    assert_eq!(v, next);
                    next += 1;
                }
                None => std::thread::yield_now(),
            }
        }
        assert!(producer.join().is_ok());
        assert_eq!(q.pop(), None);
    }

    #[test]
    fn latest_gives_the_newest_and_hands_back_what_it_displaced() {
        let l = Latest::new();
        assert_eq!(l.pop(), None);
        assert_eq!(l.force_push(1), None);
        assert_eq!(l.force_push(2), Some(1), "1 was never taken");
        assert_eq!(l.force_push(3), Some(2));
        assert_eq!(l.pop(), Some(3));
        assert_eq!(l.pop(), None, "taken once");
        assert_eq!(l.force_push(4), None, "3 was taken: nothing displaced");
        assert_eq!(l.push(5), Err(5), "one slot, still unread");
        assert_eq!(l.pop(), Some(4));
        assert_eq!(l.push(5), Ok(()));
        assert_eq!(l.pop(), Some(5));
        assert_eq!(l.loop_busy(), 0);
    }

    #[test]
    fn latest_pop_returns_at_once_while_its_end_or_the_writers_is_held() {
        let l = Latest::new();
        assert_eq!(l.force_push(1), None);
        let got = while_held(&l.reader, || l.pop());
        assert_eq!((got, l.loop_busy()), (None, 1));
        let got = while_held(&l.writer, || l.pop());
        assert_eq!(
            got,
            Some(1),
            "a writer holding its end does not stop the read"
        );
    }

    /// Values are never torn and every one written is either taken or handed back displaced,
    /// exactly once, in order.
    #[test]
    fn latest_across_threads_is_never_torn_and_accounts_for_every_value() {
        const N: u64 = 50_000;
        let l = Arc::new(Latest::<[u64; 64]>::new());
        let l2 = l.clone();
        let writer = std::thread::spawn(move || {
            let mut displaced = 0u64;
            for i in 0..N {
                if let Some(old) = l2.force_push([i; 64]) {
                    assert!(old.iter().all(|&x| x == old[0]), "torn displaced value");
                    displaced += 1;
                }
            }
            displaced
        });
        let (mut taken, mut last) = (0u64, None);
        loop {
            let done = writer.is_finished();
            if let Some(v) = l.pop() {
                assert!(v.iter().all(|&x| x == v[0]), "torn read");
                assert!(last < Some(v[0]), "not newer: {:?} then {}", last, v[0]);
                last = Some(v[0]);
                taken += 1;
            } else if done {
                break;
            }
        }
        let displaced = writer.join().unwrap_or_else(|_| panic!("writer panicked"));
        assert_eq!(taken + displaced, N, "taken {taken}, displaced {displaced}");
        assert_eq!(last, Some(N - 1), "the last value is always there to take");
    }
}
