//! A single-writer latest-value slot (a seqlock over atomic words): the IO thread publishes each
//! sample, the RT loop reads the newest one without locks, allocation or waiting on the writer.
//! Every word is an atomic, so a torn read is detected (sequence changed) and retried, never
//! undefined behaviour.

use std::sync::atomic::{AtomicU64, Ordering, fence};

/// `N` words written together by one writer and read consistently by any number of readers.
#[derive(Debug)]
pub struct SeqSlot<const N: usize> {
    seq: AtomicU64,
    words: [AtomicU64; N],
}

impl<const N: usize> Default for SeqSlot<N> {
    fn default() -> Self {
        Self {
            seq: AtomicU64::new(0),
            words: std::array::from_fn(|_| AtomicU64::new(0)),
        }
    }
}

impl<const N: usize> SeqSlot<N> {
    /// Publishes a value. Only one thread may write.
    pub fn write(&self, value: [u64; N]) {
        let s = self.seq.load(Ordering::Relaxed);
        self.seq.store(s.wrapping_add(1), Ordering::Relaxed);
        fence(Ordering::Release);
        for (w, v) in self.words.iter().zip(value) {
            w.store(v, Ordering::Relaxed);
        }
        self.seq.store(s.wrapping_add(2), Ordering::Release);
    }

    /// The newest complete value and its version (0 = never written). Retries while a write is
    /// in progress; the writer's critical section is a handful of stores, so this is bounded
    /// in practice.
    pub fn read(&self) -> ([u64; N], u64) {
        loop {
            let s1 = self.seq.load(Ordering::Acquire);
            if s1 % 2 == 1 {
                std::hint::spin_loop();
                continue;
            }
            let v: [u64; N] = std::array::from_fn(|i| self.words[i].load(Ordering::Relaxed));
            fence(Ordering::Acquire);
            if self.seq.load(Ordering::Relaxed) == s1 {
                return (v, s1 / 2);
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::sync::Arc;

    #[test]
    fn reads_are_never_torn() {
        let slot = Arc::new(SeqSlot::<4>::default());
        assert_eq!(slot.read(), ([0; 4], 0));
        let w = slot.clone();
        let t = std::thread::spawn(move || {
            for i in 1..=200_000u64 {
                w.write([i, i, i, i]);
            }
        });
        let mut last = 0;
        while last < 200_000 {
            let (v, ver) = slot.read();
            assert!(v.iter().all(|&x| x == v[0]), "torn read {v:?}");
            assert!(v[0] >= last);
            assert_eq!(v[0], ver);
            last = v[0];
        }
        t.join().ok();
    }
}
