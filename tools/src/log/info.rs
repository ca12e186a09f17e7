//! `hsc-log info`: what is in a session. The [`Summary`] is accumulated event by event (pure)
//! and rendered as a table or JSON.

use std::collections::BTreeMap;
use std::path::PathBuf;
use std::process::ExitCode;

use anyhow::Context;
use lcm::log::{LogEvent, LogReadStats, LogReader};
use serde::Serialize;

use super::args::InfoArgs;
use super::input::{log_files, registry};
use crate::schema::Registry;

/// Longest list of session-wide gaps reported.
const MAX_LISTED_GAPS: usize = 100;
/// Distinct fingerprints tracked per channel; the rest are counted under `"other"` (untyped
/// raw data would otherwise make every message its own "type").
const MAX_TYPES_PER_CHANNEL: usize = 16;

/// What `hsc-log info` reports of a session (its `--json` output).
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Summary {
    /// Each file read, in order.
    pub files: Vec<FileSummary>,
    /// Events in all files.
    pub events: u64,
    /// Data bytes in all files (messages only, no event headers).
    pub bytes: u64,
    /// Receive time of the first event, µs since the Unix epoch.
    pub first_utime: Option<i64>,
    /// Receive time of the last event, µs since the Unix epoch.
    pub last_utime: Option<i64>,
    /// From the first to the last event.
    pub duration_s: f64,
    /// `--gap-ms`: a longer silence is a gap.
    pub gap_threshold_ms: f64,
    /// Silences of the whole log longer than the threshold (at most 100 listed).
    pub gaps: Vec<Gap>,
    /// Silences of the whole log longer than the threshold, all of them.
    pub gaps_total: u64,
    /// Per channel.
    pub channels: BTreeMap<String, ChannelSummary>,
    /// Events whose timestamp is earlier than the one before (clock steps, merged logs).
    pub backwards_timestamps: u64,
}

/// One file of the session.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct FileSummary {
    /// As given.
    pub path: String,
    /// Events read.
    pub events: u64,
    /// Times the reader lost the event framing and searched for the next event.
    pub resyncs: u64,
    /// Bytes passed over while resynchronising.
    pub skipped_bytes: u64,
    /// Offset of a cut-short final event, if any.
    pub truncated_tail: Option<u64>,
}

/// One silence longer than the threshold.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct Gap {
    /// Receive time of the event before the silence, µs since the Unix epoch.
    pub start_utime: i64,
    /// How long nothing arrived.
    pub length_ms: f64,
}

/// One channel of the session.
#[derive(Debug, Clone, Serialize, PartialEq, Default)]
pub struct ChannelSummary {
    /// Events.
    pub count: u64,
    /// Data bytes (messages only, no event headers).
    pub bytes: u64,
    /// Receive time of the first event, µs since the Unix epoch.
    pub first_utime: i64,
    /// Receive time of the last event, µs since the Unix epoch.
    pub last_utime: i64,
    /// (count - 1) / (last - first); 0 with fewer than two events or no time between them.
    pub rate_hz: f64,
    /// The longest silence on the channel.
    pub max_gap_ms: f64,
    /// Silences on the channel longer than the threshold.
    pub gaps: u64,
    /// By fingerprint (`0x…` hex; `"short"` for messages under 8 bytes; `"other"` once 16
    /// distinct fingerprints were seen on the channel).
    pub types: BTreeMap<String, TypeCount>,
    /// The last event's fingerprint and the key it was counted under.
    #[serde(skip)]
    pub last_type: Option<(Option<u64>, String)>,
}

/// Messages of one type on a channel.
#[derive(Debug, Clone, Serialize, PartialEq)]
pub struct TypeCount {
    /// The type name, `null` when the fingerprint is not in the registry.
    pub name: Option<String>,
    /// Messages.
    pub count: u64,
}

impl Summary {
    /// An empty summary with gaps longer than `gap_threshold_ms`.
    pub fn new(gap_threshold_ms: f64) -> Self {
        Self {
            files: Vec::new(),
            events: 0,
            bytes: 0,
            first_utime: None,
            last_utime: None,
            duration_s: 0.0,
            gap_threshold_ms,
            gaps: Vec::new(),
            gaps_total: 0,
            channels: BTreeMap::new(),
            backwards_timestamps: 0,
        }
    }

    fn gap_us(&self) -> i64 {
        (self.gap_threshold_ms * 1000.0) as i64
    }

    /// Counts one event.
    pub fn add(&mut self, ev: &LogEvent, reg: &Registry) {
        self.add_parts(ev.timestamp_us, &ev.channel, &ev.data, reg);
    }

    /// [`Summary::add`] of an event borrowed from the reader (`channel` as
    /// [`lcm::log::EventRef::channel_lossy`] gives it).
    pub fn add_parts(&mut self, t: i64, channel: &str, data: &[u8], reg: &Registry) {
        let gap_us = self.gap_us();
        if let Some(prev) = self.last_utime {
            if t < prev {
                self.backwards_timestamps += 1;
            } else if t - prev > gap_us {
                self.gaps_total += 1;
                if self.gaps.len() < MAX_LISTED_GAPS {
                    self.gaps.push(Gap {
                        start_utime: prev,
                        length_ms: (t - prev) as f64 / 1000.0,
                    });
                }
            }
        }
        self.events += 1;
        self.bytes += data.len() as u64;
        self.first_utime = Some(self.first_utime.map_or(t, |f| f.min(t)));
        self.last_utime = Some(t);
        let c = match self.channels.get_mut(channel) {
            Some(c) => c,
            None => self
                .channels
                .entry(channel.to_owned())
                .or_insert(ChannelSummary {
                    first_utime: t,
                    last_utime: t,
                    ..ChannelSummary::default()
                }),
        };
        if c.count > 0 {
            let dt = t - c.last_utime;
            if dt > gap_us {
                c.gaps += 1;
            }
            c.max_gap_ms = c.max_gap_ms.max(dt as f64 / 1000.0);
        }
        c.count += 1;
        c.bytes += data.len() as u64;
        c.last_utime = t;
        let fp = data
            .get(..8)
            .and_then(|h| <[u8; 8]>::try_from(h).ok())
            .map(u64::from_be_bytes);
        // The same fingerprint as the last event of the channel (the usual case): no key text.
        if let Some((last, key)) = &c.last_type {
            if *last == fp {
                if let Some(entry) = c.types.get_mut(key) {
                    entry.count += 1;
                    return;
                }
            }
        }
        let key = match fp {
            Some(fp) => format!("{fp:#018x}"),
            None => "short".to_owned(),
        };
        let key = if c.types.len() >= MAX_TYPES_PER_CHANNEL && !c.types.contains_key(&key) {
            "other".to_owned()
        } else {
            key
        };
        c.last_type = Some((fp, key.clone()));
        let entry = c.types.entry(key).or_insert_with_key(|k| TypeCount {
            name: u64::from_str_radix(k.trim_start_matches("0x"), 16)
                .ok()
                .and_then(|fp| reg.by_fingerprint(fp))
                .map(|t| t.name.to_string()),
            count: 0,
        });
        entry.count += 1;
    }

    /// Adds a file's read statistics (after its events).
    pub fn add_file(&mut self, path: &str, stats: &LogReadStats) {
        self.files.push(FileSummary {
            path: path.to_owned(),
            events: stats.events,
            resyncs: stats.resyncs,
            skipped_bytes: stats.skipped_bytes,
            truncated_tail: stats.truncated_tail,
        });
    }

    /// Derived figures, once every event is in.
    pub fn finish(&mut self) {
        if let (Some(a), Some(b)) = (self.first_utime, self.last_utime) {
            self.duration_s = (b.max(a) - a) as f64 / 1e6;
        }
        for c in self.channels.values_mut() {
            let span = c.last_utime - c.first_utime;
            c.rate_hz = if c.count > 1 && span > 0 {
                (c.count - 1) as f64 * 1e6 / span as f64
            } else {
                0.0
            };
        }
    }

    /// The human table.
    pub fn render(&self) -> String {
        use std::fmt::Write as _;
        let mut s = String::new();
        for f in &self.files {
            let tail = f
                .truncated_tail
                .map_or("none".to_owned(), |o| format!("at offset {o}"));
            let _ = writeln!(
                s,
                "file {}: {} events, truncated tail {tail}, {} resyncs ({} bytes skipped)",
                f.path, f.events, f.resyncs, f.skipped_bytes
            );
        }
        let _ = writeln!(
            s,
            "events {}, data {} bytes, duration {:.3} s, {} channels",
            self.events,
            self.bytes,
            self.duration_s,
            self.channels.len()
        );
        if let (Some(a), Some(b)) = (self.first_utime, self.last_utime) {
            let _ = writeln!(s, "first {a} us, last {b} us (Unix epoch)");
        }
        let _ = writeln!(
            s,
            "gaps > {} ms: {}{}",
            self.gap_threshold_ms,
            self.gaps_total,
            if self.backwards_timestamps > 0 {
                format!(", {} backwards timestamps", self.backwards_timestamps)
            } else {
                String::new()
            }
        );
        for g in self.gaps.iter().take(10) {
            let _ = writeln!(s, "  at {} us: {:.1} ms", g.start_utime, g.length_ms);
        }
        let w = self
            .channels
            .keys()
            .map(String::len)
            .max()
            .unwrap_or(7)
            .max(7);
        let _ = writeln!(
            s,
            "{:<w$}  {:>9}  {:>10}  {:>12}  {:>11}  {:>5}  type (fingerprint)",
            "channel", "count", "rate_hz", "bytes", "max_gap_ms", "gaps"
        );
        for (name, c) in &self.channels {
            let unknown: u64 = c
                .types
                .values()
                .filter(|t| t.name.is_none())
                .map(|t| t.count)
                .sum();
            let mut types: Vec<String> = c
                .types
                .iter()
                .filter(|(_, t)| t.name.is_some())
                .map(|(fp, t)| {
                    let n = t.name.as_deref().unwrap_or("unknown");
                    if c.types.len() > 1 {
                        format!("{n} ({fp}) x{}", t.count)
                    } else {
                        format!("{n} ({fp})")
                    }
                })
                .collect();
            if unknown > 0 {
                types.push(format!("unknown type x{unknown}"));
            }
            let _ = writeln!(
                s,
                "{name:<w$}  {:>9}  {:>10.2}  {:>12}  {:>11.1}  {:>5}  {}",
                c.count,
                c.rate_hz,
                c.bytes,
                c.max_gap_ms,
                c.gaps,
                types.join(", ")
            );
        }
        s
    }
}

/// `hsc-log info`: the summary as text or JSON.
pub fn run(args: &InfoArgs) -> anyhow::Result<ExitCode> {
    let reg = registry(args.types.types.as_deref())?;
    let files: Vec<PathBuf> = log_files(&args.logs);
    let mut summary = Summary::new(args.gap_ms);
    for path in &files {
        let mut reader =
            LogReader::open_bulk(path).with_context(|| format!("opening {}", path.display()))?;
        while let Some(ev) = reader
            .next_event_ref()
            .with_context(|| format!("reading {}", path.display()))?
        {
            summary.add_parts(ev.timestamp_us, &ev.channel_lossy(), ev.data, &reg);
        }
        summary.add_file(&path.display().to_string(), reader.stats());
    }
    summary.finish();
    if args.json {
        println!("{}", serde_json::to_string(&summary)?);
    } else {
        print!("{}", summary.render());
    }
    Ok(ExitCode::SUCCESS)
}

#[cfg(test)]
mod tests {
    use super::*;
    use hsc_lcmtypes::hsc;
    use lcm::Message;

    fn ev(t: i64, ch: &str, data: Vec<u8>) -> LogEvent {
        LogEvent {
            eventnum: 0,
            timestamp_us: t,
            channel: ch.into(),
            data,
        }
    }

    #[test]
    fn counts_rates_gaps_and_types() {
        let reg = Registry::hsc().unwrap();
        let ws = hsc::wheel_state_t::default().encode().unwrap();
        let mut s = Summary::new(100.0);
        // 11 wheel states at 100 Hz with one 500 ms hole, one unknown message.
        for i in 0..5 {
            s.add(&ev(i * 10_000, "W", ws.clone()), &reg);
        }
        for i in 5..11 {
            s.add(&ev(500_000 + i * 10_000, "W", ws.clone()), &reg);
        }
        s.add(&ev(700_000, "X", vec![1, 2, 3]), &reg);
        s.finish();
        let w = &s.channels["W"];
        assert_eq!(w.count, 11);
        assert_eq!(w.gaps, 1);
        assert!((w.max_gap_ms - 510.0).abs() < 1e-9);
        assert!((w.rate_hz - 10.0 / 0.6).abs() < 1e-9);
        let fp = format!("{:#018x}", hsc::wheel_state_t::FINGERPRINT);
        assert_eq!(w.types[&fp].name.as_deref(), Some("hsc.wheel_state_t"));
        assert_eq!(s.channels["X"].types["short"].name, None);
        assert_eq!(s.events, 12);
        assert_eq!(s.gaps_total, 1);
        assert_eq!(s.gaps[0].start_utime, 40_000);
        assert!((s.duration_s - 0.7).abs() < 1e-12);
        // Raw data: every message its own "fingerprint", capped at 16 kept apart.
        for i in 0..40u8 {
            s.add(&ev(800_000, "R", vec![i; 9]), &reg);
        }
        assert_eq!(s.channels["R"].types.len(), 17);
        assert_eq!(s.channels["R"].types["other"].count, 24);
        let text = s.render();
        assert!(text.contains("hsc.wheel_state_t"), "{text}");
        assert!(text.contains("unknown type x40"), "{text}");
    }
}
