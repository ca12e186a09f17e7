//! When a recording starts a new part, and what the parts are called. Pure.
//!
//! Without rotation the log is exactly the path given. With `--max-size-mb` or
//! `--max-duration-s` the parts are `PATH.00`, `PATH.01`, ... (two digits, more after 99), so
//! they sort in recording order. Every part is a complete log on its own: an event is never
//! split across parts.

use std::path::{Path, PathBuf};

/// The rotation limits (either, both or none).
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct Rotation {
    /// Start a new part before it would exceed this many bytes.
    pub max_bytes: Option<u64>,
    /// Start a new part at the first event this long after the part opened.
    pub max_duration_us: Option<i64>,
}

impl Rotation {
    /// The limits from `--max-size-mb` (MiB) and `--max-duration-s` (at least 1 byte / 1 µs).
    pub fn from_args(max_size_mb: Option<f64>, max_duration_s: Option<f64>) -> Self {
        Self {
            max_bytes: max_size_mb.map(|mb| (mb * 1024.0 * 1024.0).max(1.0) as u64),
            max_duration_us: max_duration_s.map(|s| (s * 1e6).max(1.0) as i64),
        }
    }

    /// Whether any limit is set (the parts are then `PATH.00`, `PATH.01`, ...).
    pub fn enabled(&self) -> bool {
        self.max_bytes.is_some() || self.max_duration_us.is_some()
    }

    /// Whether the next event (`event_len` bytes, arriving at `now_us`) must go into a new part.
    /// A part always takes at least one event, so an event larger than the limit still gets
    /// written (alone in its part).
    pub fn should_rotate(&self, part: &PartState, now_us: i64, event_len: u64) -> bool {
        if part.events == 0 {
            return false;
        }
        let too_big = self
            .max_bytes
            .is_some_and(|max| part.bytes.saturating_add(event_len) > max);
        let too_old = self
            .max_duration_us
            .is_some_and(|max| now_us.saturating_sub(part.opened_us) >= max);
        too_big || too_old
    }

    /// The file of part `index` for the user's `base` path.
    pub fn part_path(&self, base: &Path, index: u32) -> PathBuf {
        if self.enabled() {
            let mut s = base.as_os_str().to_owned();
            s.push(format!(".{index:02}"));
            PathBuf::from(s)
        } else {
            base.to_owned()
        }
    }
}

/// What the rotation decision needs to know about the open part.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct PartState {
    /// Events in the part.
    pub events: u64,
    /// Bytes written to the part.
    pub bytes: u64,
    /// Wall time the part was opened, µs since the epoch.
    pub opened_us: i64,
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn size_limit_never_splits_and_never_leaves_a_part_empty() {
        let r = Rotation::from_args(Some(1.0 / 1024.0), None); // 1024 bytes
        let mut p = PartState::default();
        assert!(!r.should_rotate(&p, 0, 5000), "first event always fits");
        p.events = 1;
        p.bytes = 1000;
        assert!(!r.should_rotate(&p, 0, 24));
        assert!(r.should_rotate(&p, 0, 25));
    }

    #[test]
    fn time_limit_counts_from_the_part_opening() {
        let r = Rotation::from_args(None, Some(2.0));
        let p = PartState {
            events: 3,
            bytes: 10,
            opened_us: 1_000_000,
        };
        assert!(!r.should_rotate(&p, 2_999_999, 1));
        assert!(r.should_rotate(&p, 3_000_000, 1));
    }

    #[test]
    fn part_names() {
        let base = Path::new("/d/s.lcm");
        assert_eq!(Rotation::default().part_path(base, 0), base);
        let r = Rotation::from_args(Some(1.0), None);
        assert_eq!(r.part_path(base, 0), Path::new("/d/s.lcm.00"));
        assert_eq!(r.part_path(base, 123), Path::new("/d/s.lcm.123"));
    }
}
