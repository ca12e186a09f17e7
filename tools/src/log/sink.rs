//! The writing side of `record`: the open log part, its manifest, rotation into the next part,
//! fsync on rotate and on close. Owned by the writer thread; it is handed the receive time and
//! the wall time, and never reads a clock itself.

use std::fs::{File, OpenOptions};
use std::io::BufWriter;
use std::path::{Path, PathBuf};

use anyhow::Context;
use hsc_lcmtypes::hsc::status_t;
use lcm::Message;
use lcm::log::{HEADER_LEN, LogWriter};

use super::manifest::{DaemonInfo, Manifest, SessionInfo, write_atomic};
use super::rotation::{PartState, Rotation};

/// The daemon's status channel; its `version` and `config_hash` go into the manifest.
pub const STATUS_CHANNEL: &str = hsc_lcmtypes::channels::STATUS.name();

/// Write buffer of a part: 1 MiB keeps syscalls rare at 10 000 messages/s.
const WRITE_BUFFER: usize = 1024 * 1024;

/// The recording's files and counts so far.
#[derive(Debug)]
pub struct Sink {
    base: PathBuf,
    rotation: Rotation,
    session: SessionInfo,
    overwrite: bool,
    part_index: u32,
    path: PathBuf,
    writer: LogWriter<BufWriter<File>>,
    manifest: Manifest,
    part: PartState,
    daemon: Option<DaemonInfo>,
    files: Vec<PathBuf>,
    events: u64,
}

impl Sink {
    /// Opens the first part (refusing to overwrite unless `overwrite`) and writes its manifest.
    pub fn open(
        base: &Path,
        rotation: Rotation,
        session: SessionInfo,
        overwrite: bool,
        now_us: i64,
    ) -> anyhow::Result<Self> {
        let path = rotation.part_path(base, 0);
        let writer = create(&path, overwrite)?;
        let manifest = Manifest::open(&session, &path, 0, now_us);
        write_atomic(&path, &manifest)
            .with_context(|| format!("writing the manifest of {}", path.display()))?;
        Ok(Self {
            base: base.to_owned(),
            rotation,
            session,
            overwrite,
            part_index: 0,
            files: vec![path.clone()],
            path,
            writer,
            manifest,
            part: PartState {
                events: 0,
                bytes: 0,
                opened_us: now_us,
            },
            daemon: None,
            events: 0,
        })
    }

    /// Appends one received message, timestamped with its receive time as lcm-logger does,
    /// rotating first if the limits say so.
    pub fn write(
        &mut self,
        channel: &str,
        data: &[u8],
        recv_utime: i64,
        now_us: i64,
        dropped: u64,
    ) -> anyhow::Result<()> {
        let event_len = (HEADER_LEN + channel.len() + data.len()) as u64;
        if self
            .rotation
            .should_rotate(&self.part, recv_utime, event_len)
        {
            self.rotate(now_us, dropped)?;
        }
        self.writer
            .write_event(recv_utime, channel, data)
            .with_context(|| format!("writing {}", self.path.display()))?;
        self.manifest.count(channel, event_len, recv_utime);
        self.part.events += 1;
        self.part.bytes += event_len;
        self.events += 1;
        if channel == STATUS_CHANNEL {
            self.note_status(data);
        }
        Ok(())
    }

    /// Remembers the daemon's version and configuration hash from an `HSC_STATUS` message
    /// (anything that does not decode as `status_t` is ignored).
    pub fn note_status(&mut self, data: &[u8]) {
        if let Ok(s) = status_t::decode(data) {
            self.daemon = Some(DaemonInfo {
                version: s.version,
                config_hash: s.config_hash,
                driver: s.driver,
                status_utime: s.utime,
            });
        }
    }

    /// Pushes buffered events to the OS (not to disk), so a crash loses at most the buffer.
    pub fn flush(&mut self) -> anyhow::Result<()> {
        self.writer
            .flush()
            .with_context(|| format!("writing {}", self.path.display()))
    }

    fn close_part(
        &mut self,
        now_us: i64,
        reason: &str,
        next: Option<String>,
        dropped: u64,
    ) -> anyhow::Result<()> {
        self.writer
            .sync()
            .with_context(|| format!("syncing {}", self.path.display()))?;
        self.manifest.daemon = self.daemon.clone();
        self.manifest.dropped = dropped;
        self.manifest.close(now_us, reason, next);
        write_atomic(&self.path, &self.manifest)
            .with_context(|| format!("writing the manifest of {}", self.path.display()))
    }

    fn rotate(&mut self, now_us: i64, dropped: u64) -> anyhow::Result<()> {
        let next_index = self.part_index + 1;
        let next_path = self.rotation.part_path(&self.base, next_index);
        let next_name = next_path
            .file_name()
            .map(|n| n.to_string_lossy().into_owned());
        self.close_part(now_us, "rotated", next_name, dropped)?;
        self.writer = create(&next_path, self.overwrite)?;
        self.manifest = Manifest::open(&self.session, &next_path, next_index, now_us);
        self.manifest.daemon = self.daemon.clone();
        self.manifest.dropped = dropped;
        write_atomic(&next_path, &self.manifest)
            .with_context(|| format!("writing the manifest of {}", next_path.display()))?;
        self.part_index = next_index;
        self.part = PartState {
            events: 0,
            bytes: 0,
            opened_us: now_us,
        };
        self.files.push(next_path.clone());
        self.path = next_path;
        Ok(())
    }

    /// Flushes, fsyncs and writes the final manifest. Returns the files written.
    pub fn finish(
        mut self,
        now_us: i64,
        reason: &str,
        dropped: u64,
    ) -> anyhow::Result<Vec<PathBuf>> {
        self.close_part(now_us, reason, None, dropped)?;
        Ok(self.files)
    }

    /// Events written so far, all parts.
    pub fn events(&self) -> u64 {
        self.events
    }

    /// The part files opened so far, in order.
    pub fn files(&self) -> &[PathBuf] {
        &self.files
    }
}

fn create(path: &Path, overwrite: bool) -> anyhow::Result<LogWriter<BufWriter<File>>> {
    let mut opts = OpenOptions::new();
    opts.write(true);
    if overwrite {
        opts.create(true).truncate(true);
    } else {
        opts.create_new(true);
    }
    let file = opts.open(path).with_context(|| {
        format!(
            "creating {}{}",
            path.display(),
            if overwrite {
                ""
            } else {
                " (--force overwrites)"
            }
        )
    })?;
    Ok(LogWriter::new(BufWriter::with_capacity(WRITE_BUFFER, file)))
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::log::manifest::{RotationInfo, manifest_path};
    use lcm::log::LogReader;

    fn session() -> SessionInfo {
        SessionInfo {
            participant: None,
            condition: None,
            trial: None,
            lcm_url: "memq://".into(),
            channel_regex: ".*".into(),
            rotation: RotationInfo {
                max_size_bytes: Some(1000),
                max_duration_s: None,
            },
        }
    }

    fn read(path: &Path) -> Vec<(String, Vec<u8>, i64)> {
        let mut r = LogReader::open(path).unwrap();
        let mut out = Vec::new();
        while let Some(e) = r.next_event().unwrap() {
            out.push((e.channel, e.data, e.timestamp_us));
        }
        assert_eq!(r.stats().truncated_tail, None);
        assert_eq!(r.stats().resyncs, 0);
        out
    }

    #[test]
    fn rotates_into_complete_parts_with_manifests() {
        let dir = tempfile::tempdir().unwrap();
        let base = dir.path().join("s.lcm");
        let rot = Rotation {
            max_bytes: Some(1000),
            max_duration_us: None,
        };
        let mut sink = Sink::open(&base, rot, session(), false, 10).unwrap();
        let status = status_t {
            version: "hscd 9".into(),
            config_hash: "abc".into(),
            ..Default::default()
        }
        .encode()
        .unwrap();
        sink.write(STATUS_CHANNEL, &status, 11, 11, 0).unwrap();
        for i in 0..40u8 {
            sink.write("A", &[i; 100], 100 + i64::from(i), 200, 0)
                .unwrap();
        }
        let files = sink.finish(300, "signal", 0).unwrap();
        assert!(files.len() >= 5, "{files:?}");
        let mut all = Vec::new();
        for (i, f) in files.iter().enumerate() {
            assert_eq!(f, &dir.path().join(format!("s.lcm.{i:02}")));
            let events = read(f);
            assert!(std::fs::metadata(f).unwrap().len() <= 1000);
            let m: Manifest =
                serde_json::from_str(&std::fs::read_to_string(manifest_path(f)).unwrap()).unwrap();
            assert_eq!(m.events as usize, events.len());
            assert_eq!(m.part as usize, i);
            assert!(m.end_utime.is_some());
            assert_eq!(m.daemon.as_ref().unwrap().config_hash, "abc");
            let last = i + 1 == files.len();
            assert_eq!(
                m.end_reason.as_deref(),
                Some(if last { "signal" } else { "rotated" })
            );
            all.extend(events);
        }
        assert_eq!(all.len(), 41);
        assert_eq!(all[0], (STATUS_CHANNEL.to_string(), status, 11));
        for (i, (ch, data, ts)) in all[1..].iter().enumerate() {
            assert_eq!((ch.as_str(), data[0], *ts), ("A", i as u8, 100 + i as i64));
        }
    }

    #[test]
    fn rotates_by_time_from_the_part_opening() {
        let dir = tempfile::tempdir().unwrap();
        let base = dir.path().join("t.lcm");
        let rot = Rotation::from_args(None, Some(1.0));
        let mut sink = Sink::open(&base, rot, session(), false, 0).unwrap();
        // Events at 0.0, 0.5, ..., 3.5 s: a new part at 1.0, 2.0 and 3.0 s (each opened at the
        // wall time it rotated).
        for i in 0..8i64 {
            sink.write("T", &[i as u8], i * 500_000, i * 500_000, 0)
                .unwrap();
        }
        let files = sink.finish(4_000_000, "duration", 0).unwrap();
        let counts: Vec<usize> = files.iter().map(|f| read(f).len()).collect();
        assert_eq!(counts, [2, 2, 2, 2]);
        let m: Manifest =
            serde_json::from_str(&std::fs::read_to_string(manifest_path(&files[1])).unwrap())
                .unwrap();
        assert_eq!((m.start_utime, m.end_utime), (1_000_000, Some(2_000_000)));
        assert_eq!(m.next_part.as_deref(), Some("t.lcm.02"));
    }

    #[test]
    fn refuses_to_overwrite_without_force() {
        let dir = tempfile::tempdir().unwrap();
        let base = dir.path().join("s.lcm");
        std::fs::write(&base, b"keep").unwrap();
        let err = Sink::open(&base, Rotation::default(), session(), false, 0).unwrap_err();
        assert!(format!("{err:#}").contains("--force"), "{err:#}");
        assert_eq!(std::fs::read(&base).unwrap(), b"keep");
        Sink::open(&base, Rotation::default(), session(), true, 0)
            .unwrap()
            .finish(1, "duration", 0)
            .unwrap();
        assert_eq!(std::fs::read(&base).unwrap(), b"");
    }
}
