//! The bounded per-subscription queue: one producer side (the transport's dispatch) and blocking,
//! timed and async consumers.
//!
//! A `Mutex<VecDeque>` with a `Condvar` for threads and a list of `Waker`s for futures, so the same
//! queue serves a dedicated receive thread and any async executor (no runtime is required). The
//! producer never blocks: when the queue is full the overflow policy decides what is lost, and the
//! loss is counted.

use std::collections::VecDeque;
use std::sync::atomic::{AtomicU64, Ordering};
use std::sync::{Condvar, Mutex, MutexGuard, PoisonError};
use std::task::{Context, Poll, Waker};
use std::time::{Duration, Instant};

use super::{Overflow, RecvError};

/// What [`Queue::push`] did with an item.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum PushOutcome {
    Queued,
    /// The queue was full; the new item was discarded ([`Overflow::DropNewest`]).
    DroppedNewest,
    /// The queue was full; its oldest item was discarded to make room ([`Overflow::DropOldest`]).
    DroppedOldest,
    /// The queue is closed; the item was discarded and not counted as a drop.
    Closed,
}

#[derive(Debug)]
struct State<T> {
    items: VecDeque<T>,
    closed: bool,
    wakers: Vec<Waker>,
}

#[derive(Debug)]
pub(crate) struct Queue<T> {
    state: Mutex<State<T>>,
    ready: Condvar,
    /// 0 means unlimited.
    capacity: usize,
    overflow: Overflow,
    dropped: AtomicU64,
    delivered: AtomicU64,
}

impl<T> Queue<T> {
    pub(crate) fn new(capacity: usize, overflow: Overflow) -> Self {
        Self {
            state: Mutex::new(State {
                // Don't preallocate an "unlimited" queue; a bounded one gets its whole capacity
                // now so the hot path never reallocates.
                items: VecDeque::with_capacity(capacity.min(4096)),
                closed: false,
                wakers: Vec::new(),
            }),
            ready: Condvar::new(),
            capacity,
            overflow,
            dropped: AtomicU64::new(0),
            delivered: AtomicU64::new(0),
        }
    }

    fn lock(&self) -> MutexGuard<'_, State<T>> {
        // A consumer that panicked while holding the lock leaves the queue structurally intact.
        self.state.lock().unwrap_or_else(PoisonError::into_inner)
    }

    /// Enqueues without ever blocking, applying the overflow policy.
    #[cfg(test)]
    pub(crate) fn push(&self, item: T) -> PushOutcome {
        self.push_then(item, |_| {})
    }

    /// Enqueues without ever blocking, applying the overflow policy, and runs `account` with the outcome before any consumer can see
    /// the item, so counters read by a consumer that just received it are already up to date.
    pub(crate) fn push_then(&self, item: T, account: impl FnOnce(PushOutcome)) -> PushOutcome {
        let wakers;
        let outcome;
        {
            let mut st = self.lock();
            if st.closed {
                account(PushOutcome::Closed);
                return PushOutcome::Closed;
            }
            let full = self.capacity != 0 && st.items.len() >= self.capacity;
            outcome = match (full, self.overflow) {
                (false, _) => PushOutcome::Queued,
                (true, Overflow::DropNewest) => PushOutcome::DroppedNewest,
                (true, Overflow::DropOldest) => PushOutcome::DroppedOldest,
            };
            account(outcome);
            match outcome {
                PushOutcome::DroppedNewest => {
                    self.dropped.fetch_add(1, Ordering::Relaxed);
                    return outcome;
                }
                PushOutcome::DroppedOldest => {
                    st.items.pop_front();
                    self.dropped.fetch_add(1, Ordering::Relaxed);
                }
                _ => {}
            }
            st.items.push_back(item);
            self.delivered.fetch_add(1, Ordering::Relaxed);
            wakers = std::mem::take(&mut st.wakers);
        }
        // Wake outside the lock so a woken consumer doesn't immediately contend on it.
        self.ready.notify_one();
        for w in wakers {
            w.wake();
        }
        outcome
    }

    /// Marks the queue closed: consumers drain what is left, then get [`RecvError::Closed`].
    pub(crate) fn close(&self) {
        let wakers = {
            let mut st = self.lock();
            st.closed = true;
            std::mem::take(&mut st.wakers)
        };
        self.ready.notify_all();
        for w in wakers {
            w.wake();
        }
    }

    fn take(st: &mut State<T>) -> Result<Option<T>, RecvError> {
        match st.items.pop_front() {
            Some(item) => Ok(Some(item)),
            None if st.closed => Err(RecvError::Closed),
            None => Ok(None),
        }
    }

    pub(crate) fn try_pop(&self) -> Result<Option<T>, RecvError> {
        Self::take(&mut self.lock())
    }

    /// Waits up to `timeout` (forever when `None`) for an item.
    pub(crate) fn pop_timeout(&self, timeout: Option<Duration>) -> Result<Option<T>, RecvError> {
        let deadline = timeout.and_then(|t| Instant::now().checked_add(t));
        let mut st = self.lock();
        loop {
            if let Some(item) = Self::take(&mut st)? {
                return Ok(Some(item));
            }
            st = match (timeout, deadline) {
                (None, _) | (Some(_), None) => {
                    self.ready.wait(st).unwrap_or_else(PoisonError::into_inner)
                }
                (Some(_), Some(deadline)) => {
                    let now = Instant::now();
                    if now >= deadline {
                        return Ok(None);
                    }
                    self.ready
                        .wait_timeout(st, deadline - now)
                        .unwrap_or_else(PoisonError::into_inner)
                        .0
                }
            };
        }
    }

    /// The async side: ready with an item, or with `Closed`; otherwise parks the task's waker.
    pub(crate) fn poll_pop(&self, cx: &mut Context<'_>) -> Poll<Result<T, RecvError>> {
        let mut st = self.lock();
        match Self::take(&mut st) {
            Ok(Some(item)) => Poll::Ready(Ok(item)),
            Err(e) => Poll::Ready(Err(e)),
            Ok(None) => {
                // One entry per task: a `select!` loop re-polling with the same waker must not grow
                // the list.
                if !st.wakers.iter().any(|w| w.will_wake(cx.waker())) {
                    st.wakers.push(cx.waker().clone());
                }
                Poll::Pending
            }
        }
    }

    pub(crate) fn len(&self) -> usize {
        self.lock().items.len()
    }

    pub(crate) fn dropped(&self) -> u64 {
        self.dropped.load(Ordering::Relaxed)
    }

    pub(crate) fn delivered(&self) -> u64 {
        self.delivered.load(Ordering::Relaxed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;
    use std::task::Wake;

    #[test]
    fn drop_newest_keeps_the_first_items() {
        let q = Queue::new(3, Overflow::DropNewest);
        let outcomes: Vec<_> = (0..5).map(|i| q.push(i)).collect();
        assert_eq!(outcomes[2], PushOutcome::Queued);
        assert_eq!(outcomes[3], PushOutcome::DroppedNewest);
        assert_eq!(q.dropped(), 2);
        assert_eq!(q.delivered(), 3);
        let got: Vec<_> = std::iter::from_fn(|| q.try_pop().ok().flatten()).collect();
        assert_eq!(got, vec![0, 1, 2]);
    }

    #[test]
    fn drop_oldest_keeps_the_last_items() {
        let q = Queue::new(3, Overflow::DropOldest);
        for i in 0..5 {
            q.push(i);
        }
        assert_eq!(q.dropped(), 2);
        let got: Vec<_> = std::iter::from_fn(|| q.try_pop().ok().flatten()).collect();
        assert_eq!(got, vec![2, 3, 4]);
    }

    #[test]
    fn zero_capacity_is_unlimited() {
        let q = Queue::new(0, Overflow::DropNewest);
        for i in 0..10_000 {
            assert_eq!(q.push(i), PushOutcome::Queued);
        }
        assert_eq!(q.len(), 10_000);
        assert_eq!(q.dropped(), 0);
    }

    #[test]
    fn close_drains_then_reports_closed() {
        let q = Queue::new(4, Overflow::DropNewest);
        q.push(1);
        q.close();
        assert_eq!(q.push(2), PushOutcome::Closed);
        assert_eq!(q.try_pop(), Ok(Some(1)));
        assert_eq!(q.try_pop(), Err(RecvError::Closed));
        assert_eq!(q.pop_timeout(None), Err(RecvError::Closed));
    }

    #[test]
    fn timed_pop_times_out_and_wakes_on_push() {
        let q = Arc::new(Queue::new(4, Overflow::DropNewest));
        let t0 = Instant::now();
        assert_eq!(q.pop_timeout(Some(Duration::from_millis(30))), Ok(None));
        assert!(t0.elapsed() >= Duration::from_millis(30));
        let q2 = Arc::clone(&q);
        let producer = std::thread::spawn(move || {
            std::thread::sleep(Duration::from_millis(20));
            q2.push(7);
        });
        assert_eq!(q.pop_timeout(Some(Duration::from_secs(10))), Ok(Some(7)));
        producer.join().unwrap();
    }

    struct Flag(std::sync::atomic::AtomicBool);
    impl Wake for Flag {
        fn wake(self: Arc<Self>) {
            self.0.store(true, Ordering::SeqCst);
        }
    }

    #[test]
    fn poll_registers_one_waker_and_push_wakes_it() {
        let q = Queue::new(4, Overflow::DropNewest);
        let flag = Arc::new(Flag(false.into()));
        let waker = Waker::from(Arc::clone(&flag));
        let mut cx = Context::from_waker(&waker);
        assert!(q.poll_pop(&mut cx).is_pending());
        assert!(q.poll_pop(&mut cx).is_pending());
        assert_eq!(q.lock().wakers.len(), 1);
        q.push(5);
        assert!(flag.0.load(Ordering::SeqCst));
        assert_eq!(q.poll_pop(&mut cx), Poll::Ready(Ok(5)));
    }
}
