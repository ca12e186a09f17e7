//! The whole bus as hsc-spy sees it: one [`ChannelStats`] per channel plus what decoding tells
//! (type by fingerprint, undecodable count, newest decoded value, field histories). Pure: the
//! caller passes every message and every time in.

use std::collections::BTreeMap;
use std::sync::Arc;

use hsc_lcmtypes::channels::names;

use crate::schema::{DecodeError, Registry, Value};

use super::fields::{self, FieldHistory};
use super::stats::{ChannelStats, RateFigures};

/// The type expected on the channel the daemon publishes its health on ([`names::STATUS`]).
pub const STATUS_TYPE: &str = <hsc_lcmtypes::hsc::status_t as hsc_lcmtypes::Message>::TYPE_NAME;
/// The default sliding window of the live figures, µs.
pub const DEFAULT_WINDOW_US: i64 = 2_000_000;
/// Field histories take one sample per this many µs at most: 120 samples then span 6 s even on a
/// 1 kHz channel, and a fast channel costs no formatting for messages no sparkline would show.
pub const HISTORY_MIN_GAP_US: i64 = 50_000;

#[derive(Debug, Clone)]
struct Channel {
    stats: ChannelStats,
    fingerprint: Option<u64>,
    type_name: Option<Arc<str>>,
    undecodable: u64,
    last_error: Option<String>,
    last: Option<Value>,
    history: FieldHistory,
    history_utime: Option<i64>,
}

/// One channel at snapshot time.
#[derive(Debug, Clone, PartialEq)]
pub struct ChannelSnapshot {
    /// The channel name.
    pub channel: String,
    /// The newest message's fingerprint (`None` if it was shorter than 8 bytes).
    pub fingerprint: Option<u64>,
    /// The registry's name for that fingerprint, `None` when unknown.
    pub type_name: Option<String>,
    /// Rate, jitter and bandwidth over the monitor's window, and the totals.
    pub figures: RateFigures,
    /// Messages that did not decode: unknown fingerprint, too short, or a bad body.
    pub undecodable: u64,
    /// Why the newest undecodable message failed.
    pub last_error: Option<String>,
    /// The newest message that decoded.
    pub last: Option<Value>,
}

/// Every channel, sorted by name, and the newest `hsc.status_t` from `HSC_STATUS`.
#[derive(Debug, Clone, PartialEq)]
pub struct Snapshot {
    /// When it was taken, µs since the epoch (the figures' window ends here).
    pub now_utime: i64,
    /// Every channel seen, sorted by name.
    pub channels: Vec<ChannelSnapshot>,
    /// The newest decoded `hsc.status_t` from `HSC_STATUS` (None before one).
    pub status: Option<Value>,
}

/// Per-channel statistics and decoding for everything seen on the bus.
#[derive(Debug)]
pub struct Monitor {
    registry: Registry,
    window_us: i64,
    channels: BTreeMap<String, Channel>,
}

/// The first 8 bytes as the big-endian fingerprint, if there are 8.
pub fn fingerprint_of(data: &[u8]) -> Option<u64> {
    let head: [u8; 8] = data.get(..8)?.try_into().ok()?;
    Some(u64::from_be_bytes(head))
}

impl Monitor {
    /// A monitor decoding with `registry`, live figures over `window_us`.
    pub fn new(registry: Registry, window_us: i64) -> Self {
        Self {
            registry,
            window_us,
            channels: BTreeMap::new(),
        }
    }

    /// The schemas it decodes with.
    pub fn registry(&self) -> &Registry {
        &self.registry
    }

    /// Counts one message: its size, fingerprint (`None`: shorter than 8 bytes) and receive time.
    pub fn observe(
        &mut self,
        channel: &str,
        bytes_len: usize,
        fingerprint: Option<u64>,
        recv_utime: i64,
    ) {
        let reg = &self.registry;
        let ch = channel_entry(&mut self.channels, self.window_us, channel);
        ch.stats.observe(bytes_len, recv_utime);
        if ch.fingerprint != fingerprint || ch.type_name.is_none() {
            ch.type_name = fingerprint
                .and_then(|fp| reg.by_fingerprint(fp))
                .map(|t| t.name.clone());
        }
        ch.fingerprint = fingerprint;
    }

    /// What decoding the channel's newest message (received at `recv_utime`) gave.
    pub fn record_decoded(
        &mut self,
        channel: &str,
        outcome: Result<Value, DecodeError>,
        recv_utime: i64,
    ) {
        let ch = channel_entry(&mut self.channels, self.window_us, channel);
        match outcome {
            Ok(v) => {
                let due = ch
                    .history_utime
                    .is_none_or(|t| recv_utime - t >= HISTORY_MIN_GAP_US || recv_utime < t);
                if due {
                    ch.history.push(&fields::rows(&v));
                    ch.history_utime = Some(recv_utime);
                }
                ch.last = Some(v);
            }
            Err(e) => {
                ch.undecodable += 1;
                ch.last_error = Some(e.to_string());
            }
        }
    }

    /// [`observe`](Self::observe) and decode one received message.
    pub fn ingest(&mut self, channel: &str, data: &[u8], recv_utime: i64) {
        self.observe(channel, data.len(), fingerprint_of(data), recv_utime);
        let outcome = self.registry.decode(data).map(|(_, v)| v);
        self.record_decoded(channel, outcome, recv_utime);
    }

    /// Every channel's figures as of `now_utime`.
    pub fn snapshot(&mut self, now_utime: i64) -> Snapshot {
        let channels: Vec<ChannelSnapshot> = self
            .channels
            .iter_mut()
            .map(|(name, ch)| ChannelSnapshot {
                channel: name.clone(),
                fingerprint: ch.fingerprint,
                type_name: ch.type_name.as_deref().map(str::to_owned),
                figures: ch.stats.figures(now_utime),
                undecodable: ch.undecodable,
                last_error: ch.last_error.clone(),
                last: ch.last.clone(),
            })
            .collect();
        let status = self
            .channels
            .get(names::STATUS)
            .and_then(|c| c.last.as_ref())
            .filter(|v| v.as_struct().is_some_and(|s| &*s.type_name == STATUS_TYPE))
            .cloned();
        Snapshot {
            now_utime,
            channels,
            status,
        }
    }

    /// The numeric field histories of `channel` (for sparklines).
    pub fn history(&self, channel: &str) -> Option<&FieldHistory> {
        self.channels.get(channel).map(|c| &c.history)
    }
}

/// The entry of `name`, created on first sight (without allocating the name again after).
fn channel_entry<'a>(
    channels: &'a mut BTreeMap<String, Channel>,
    window_us: i64,
    name: &str,
) -> &'a mut Channel {
    if !channels.contains_key(name) {
        channels.insert(
            name.to_owned(),
            Channel {
                stats: ChannelStats::new(window_us),
                fingerprint: None,
                type_name: None,
                undecodable: 0,
                last_error: None,
                last: None,
                history: FieldHistory::default(),
                history_utime: None,
            },
        );
    }
    match channels.get_mut(name) {
        Some(c) => c,
        None => unreachable!("inserted just above"),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hsc_lcmtypes::Message;
    use hsc_lcmtypes::hsc;

    fn monitor() -> Monitor {
        let reg = Registry::hsc().unwrap_or_default();
        assert!(reg.by_name(STATUS_TYPE).is_some(), "embedded schemas load");
        Monitor::new(reg, DEFAULT_WINDOW_US)
    }

    fn status(seq: i64) -> Vec<u8> {
        let s = hsc::status_t {
            seq,
            state: hsc::status_t::STATE_RUNNING,
            driver: "sim".into(),
            ..Default::default()
        };
        s.encode().unwrap_or_default()
    }

    #[test]
    fn types_counts_and_undecodable() {
        let mut m = monitor();
        for i in 0..20 {
            m.ingest(names::STATUS, &status(i), 1_000_000 + i * 100_000);
        }
        let unknown = [0xde, 0xad, 0xbe, 0xef, 0, 0, 0, 1, 42];
        for i in 0..5 {
            m.ingest("ODD", &unknown, 1_000_000 + i * 50_000);
        }
        // A known fingerprint with a truncated body.
        let cut = status(0);
        m.ingest("CUT", &cut[..12], 1_500_000);
        m.ingest("TINY", &[1, 2], 1_500_000);
        let snap = m.snapshot(2_900_000);
        let names: Vec<&str> = snap.channels.iter().map(|c| c.channel.as_str()).collect();
        assert_eq!(names, ["CUT", "HSC_STATUS", "ODD", "TINY"]);
        let st = &snap.channels[1];
        assert_eq!(st.type_name.as_deref(), Some(STATUS_TYPE));
        assert_eq!(st.fingerprint, Some(hsc::status_t::FINGERPRINT));
        assert_eq!(st.figures.count, 20);
        assert_eq!(st.undecodable, 0);
        assert!((st.figures.rate_hz - 10.0).abs() < 1e-9, "{:?}", st.figures);
        let odd = &snap.channels[2];
        assert_eq!(odd.type_name, None);
        assert_eq!(odd.fingerprint, Some(0xdead_beef_0000_0001));
        assert_eq!((odd.figures.count, odd.undecodable), (5, 5));
        assert!(odd.last.is_none());
        assert!(
            odd.last_error
                .as_deref()
                .is_some_and(|e| e.contains("unknown fingerprint"))
        );
        let cut = &snap.channels[0];
        assert_eq!(cut.type_name.as_deref(), Some(STATUS_TYPE));
        assert_eq!(cut.undecodable, 1);
        assert_eq!(snap.channels[3].fingerprint, None);
        assert_eq!(snap.channels[3].undecodable, 1);
        // The newest status is decoded.
        let s = snap.status.as_ref().and_then(Value::as_struct);
        assert_eq!(
            s.and_then(|s| s.get("seq")).and_then(Value::as_i64),
            Some(19)
        );
        assert_eq!(
            s.and_then(|s| s.get("state")).and_then(Value::as_i64),
            Some(3)
        );
        // The history grew one sample per decoded status.
        let h = m.history(names::STATUS).and_then(|h| h.series("seq"));
        assert_eq!(h.map(|s| s.len()), Some(20));
    }

    #[test]
    fn histories_are_decimated_on_fast_channels() {
        let mut m = monitor();
        // 1 kHz for 1 s: one history sample per 50 ms, but every message is the newest value.
        for i in 0..1000 {
            m.ingest(names::STATUS, &status(i), 1_000_000 + i * 1000);
        }
        let h = m.history(names::STATUS).and_then(|h| h.series("seq"));
        let h: Vec<f64> = h.map(|s| s.iter().copied().collect()).unwrap_or_default();
        assert_eq!(h.len(), 20);
        assert_eq!(h[..3], [0.0, 50.0, 100.0]);
        let snap = m.snapshot(2_000_000);
        let last = snap.status.as_ref().and_then(Value::as_struct);
        assert_eq!(
            last.and_then(|s| s.get("seq")).and_then(Value::as_i64),
            Some(999)
        );
    }

    #[test]
    fn status_of_another_type_is_not_the_status() {
        let mut m = monitor();
        let w = hsc::estop_t::default().encode().unwrap_or_default();
        m.ingest(names::STATUS, &w, 1);
        assert!(m.snapshot(2).status.is_none());
    }
}
