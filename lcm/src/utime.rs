//! The wall clock of LCM: µs since the Unix epoch, the unit of every `recv_utime`, log event
//! timestamp and `utime` field on the bus.

/// Now, in µs since the Unix epoch: what `recv_utime` and log event timestamps use, and the
/// clock every tool stamps `utime` fields with. Saturates at `i64::MAX`; 0 if the system clock
/// is set before 1970 (a reading no LCM peer could have produced either).
pub fn utime_now() -> i64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| i64::try_from(d.as_micros()).unwrap_or(i64::MAX))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn is_after_2020_and_does_not_go_back() {
        let a = utime_now();
        let b = utime_now();
        // 2020-01-01T00:00:00Z in µs: a reading before it is a unit or epoch mistake.
        assert!(a > 1_577_836_800_000_000, "{a}");
        assert!(b >= a);
    }
}
