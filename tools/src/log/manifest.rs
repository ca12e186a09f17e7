//! The JSON manifest beside each log part (`<log>.manifest.json`): who, what condition, which
//! software and daemon configuration, when, and how many messages per channel. Written when the
//! part opens (`end_utime: null`), rewritten when it closes (rotation or exit). The counting is
//! pure; [`write_atomic`] is the only I/O.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use serde::{Deserialize, Serialize};

use super::input::MANIFEST_SUFFIX;

/// Identifies the format for scripts reading manifests.
pub const MANIFEST_FORMAT: &str = "hsc-log-manifest/1";

/// The manifest of one log part.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Manifest {
    /// [`MANIFEST_FORMAT`].
    pub format: String,
    /// The log file's name (no directory: the manifest sits beside it).
    pub log_file: String,
    /// 0 for the first part (or the only file without rotation).
    pub part: u32,
    /// The next part's file name once this one was closed by rotation.
    pub next_part: Option<String>,
    /// Who wrote the log.
    pub software: Software,
    /// From the latest `HSC_STATUS` seen before the manifest was written; `null` if none.
    pub daemon: Option<DaemonInfo>,
    /// Who, which condition and trial, from where: the same in every part (its fields stand
    /// in the JSON at this place, as fields of the manifest itself).
    #[serde(flatten)]
    pub session: SessionInfo,
    /// Wall time the part was opened / closed, µs since the Unix epoch; `end_utime` is `null`
    /// while the part is being written.
    pub start_utime: i64,
    /// Wall time the part was closed, µs since the Unix epoch; `null` while open.
    pub end_utime: Option<i64>,
    /// `"signal"`, `"duration"`, `"rotated"` or `"error: ..."` once closed.
    pub end_reason: Option<String>,
    /// Receive times of the first and last event in the part.
    pub first_event_utime: Option<i64>,
    /// Receive time of the last event in the part.
    pub last_event_utime: Option<i64>,
    /// Events in the part.
    pub events: u64,
    /// Bytes of the file: 28 + channel + data per event.
    pub bytes: u64,
    /// Per channel: events and data bytes.
    pub channels: BTreeMap<String, ChannelCount>,
    /// Messages the subscription lost since recording started (must stay 0).
    pub dropped: u64,
}

/// The recording software.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Software {
    /// hsc-log's version.
    pub hsc_log: String,
}

/// The daemon, from its `HSC_STATUS`.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct DaemonInfo {
    /// hscd's version.
    pub version: String,
    /// The hash of hscd's configuration.
    pub config_hash: String,
    /// The driver hscd runs.
    pub driver: String,
    /// `status_t.utime` of the status it came from.
    pub status_utime: i64,
}

/// The rotation limits as given (`null`: none).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RotationInfo {
    /// `--max-size-mb` in bytes.
    pub max_size_bytes: Option<u64>,
    /// `--max-duration-s`.
    pub max_duration_s: Option<f64>,
}

/// Events on one channel.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize)]
pub struct ChannelCount {
    /// Events.
    pub count: u64,
    /// Data bytes (messages only, no event headers).
    pub bytes: u64,
}

/// Everything that stays the same across the parts of one recording.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SessionInfo {
    /// `--participant`, if given.
    pub participant: Option<String>,
    /// `--condition`, if given.
    pub condition: Option<String>,
    /// `--trial`, if given.
    pub trial: Option<String>,
    /// The LCM URL recorded from.
    pub lcm_url: String,
    /// `--channel`: the channels recorded.
    pub channel_regex: String,
    /// The rotation limits.
    pub rotation: RotationInfo,
}

impl Manifest {
    /// A fresh manifest for a part opened at `start_utime`.
    pub fn open(session: &SessionInfo, log_path: &Path, part: u32, start_utime: i64) -> Self {
        Self {
            format: MANIFEST_FORMAT.into(),
            log_file: log_path
                .file_name()
                .map(|n| n.to_string_lossy().into_owned())
                .unwrap_or_default(),
            part,
            next_part: None,
            software: Software {
                hsc_log: env!("CARGO_PKG_VERSION").into(),
            },
            daemon: None,
            session: session.clone(),
            start_utime,
            end_utime: None,
            end_reason: None,
            first_event_utime: None,
            last_event_utime: None,
            events: 0,
            bytes: 0,
            channels: BTreeMap::new(),
            dropped: 0,
        }
    }

    /// Counts one event written to the part.
    pub fn count(&mut self, channel: &str, event_bytes: u64, recv_utime: i64) {
        self.events += 1;
        self.bytes += event_bytes;
        self.first_event_utime.get_or_insert(recv_utime);
        self.last_event_utime = Some(recv_utime);
        let c = match self.channels.get_mut(channel) {
            Some(c) => c,
            None => self.channels.entry(channel.to_owned()).or_default(),
        };
        c.count += 1;
        c.bytes += event_bytes;
    }

    /// Marks the part closed.
    pub fn close(&mut self, end_utime: i64, reason: &str, next_part: Option<String>) {
        self.end_utime = Some(end_utime);
        self.end_reason = Some(reason.to_owned());
        self.next_part = next_part;
    }
}

/// `<log>.manifest.json`.
pub fn manifest_path(log: &Path) -> PathBuf {
    let mut s = log.as_os_str().to_owned();
    s.push(MANIFEST_SUFFIX);
    PathBuf::from(s)
}

/// Writes the manifest beside `log` so a reader never sees half of it: a temporary file,
/// fsynced, renamed over the old one.
pub fn write_atomic(log: &Path, m: &Manifest) -> std::io::Result<()> {
    let path = manifest_path(log);
    let mut tmp = path.as_os_str().to_owned();
    tmp.push(".tmp");
    let tmp = PathBuf::from(tmp);
    let mut f = std::fs::File::create(&tmp)?;
    serde_json::to_writer_pretty(&mut f, m)?;
    f.write_all(b"\n")?;
    f.sync_all()?;
    std::fs::rename(&tmp, &path)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn session() -> SessionInfo {
        SessionInfo {
            participant: Some("P07".into()),
            condition: Some("adaptive".into()),
            trial: Some("3".into()),
            lcm_url: "memq://".into(),
            channel_regex: ".*".into(),
            rotation: RotationInfo {
                max_size_bytes: None,
                max_duration_s: None,
            },
        }
    }

    #[test]
    fn counts_per_channel_and_times() {
        let mut m = Manifest::open(&session(), Path::new("/x/s.lcm.00"), 0, 100);
        assert_eq!(m.log_file, "s.lcm.00");
        m.count("A", 40, 5);
        m.count("B", 50, 7);
        m.count("A", 41, 9);
        assert_eq!(m.events, 3);
        assert_eq!(m.bytes, 131);
        assert_eq!(
            m.channels["A"],
            ChannelCount {
                count: 2,
                bytes: 81
            }
        );
        assert_eq!(
            (m.first_event_utime, m.last_event_utime),
            (Some(5), Some(9))
        );
        assert_eq!(m.end_utime, None);
        m.close(200, "rotated", Some("s.lcm.01".into()));
        assert_eq!(m.end_reason.as_deref(), Some("rotated"));
    }

    #[test]
    fn written_atomically_and_reads_back() {
        let dir = tempfile::tempdir().unwrap();
        let log = dir.path().join("s.lcm");
        let m = Manifest::open(&session(), &log, 0, 1);
        write_atomic(&log, &m).unwrap();
        let text = std::fs::read_to_string(dir.path().join("s.lcm.manifest.json")).unwrap();
        let back: Manifest = serde_json::from_str(&text).unwrap();
        assert_eq!(back, m);
        // Only the manifest: no temporary file is left behind.
        assert_eq!(std::fs::read_dir(dir.path()).unwrap().count(), 1);
    }

    #[test]
    fn session_fields_stand_in_place_in_the_json() {
        let m = Manifest::open(&session(), Path::new("s.lcm"), 0, 1);
        let text = serde_json::to_string_pretty(&m).unwrap();
        // Top-level keys only (two-space indent), in the order scripts have always seen.
        let keys: Vec<&str> = text
            .lines()
            .filter_map(|l| l.strip_prefix("  \""))
            .filter_map(|l| l.split_once('"').map(|(k, _)| k))
            .collect();
        assert_eq!(
            keys,
            [
                "format",
                "log_file",
                "part",
                "next_part",
                "software",
                "daemon",
                "participant",
                "condition",
                "trial",
                "lcm_url",
                "channel_regex",
                "rotation",
                "start_utime",
                "end_utime",
                "end_reason",
                "first_event_utime",
                "last_event_utime",
                "events",
                "bytes",
                "channels",
                "dropped"
            ]
        );
        assert!(text.contains("\n  \"participant\": \"P07\",\n"), "{text}");
    }
}
