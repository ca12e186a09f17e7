//! `DIR/progress.json`: which trials are done or failed, written atomically (temp file,
//! fsync, rename) after every change, so a restart continues with the next unfinished trial.
//! A trial marked `running` when hsc-trial starts was interrupted: its folder is moved aside
//! (`<folder>.interrupted-N`) and it is run again from its start.

use std::collections::BTreeMap;
use std::io::Write;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use serde::{Deserialize, Serialize};

/// Where one trial is.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum TrialState {
    /// Started and not finished (at start-up: interrupted; it is run again).
    Running,
    /// Ran to its end.
    Done,
    /// Ended by a fault, E-stop, rejected command or error (not retried).
    Failed,
}

/// One trial's line in progress.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct TrialEntry {
    /// Its state.
    pub state: TrialState,
    /// How many times the trial was started (1 unless it was interrupted).
    pub attempts: u32,
}

/// progress.json.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Progress {
    /// [`FORMAT`].
    pub format: String,
    /// Protocol text hash: a resume with a changed protocol is refused.
    pub protocol_hash: String,
    /// Trial id → entry (trials not started yet are absent).
    pub trials: BTreeMap<u32, TrialEntry>,
}

/// `format` of a [`Progress`].
pub const FORMAT: &str = "hsc-trial-progress/1";

/// `DIR/progress.json`.
pub fn path(dir: &Path) -> PathBuf {
    dir.join("progress.json")
}

impl Progress {
    /// No trial started yet.
    pub fn new(protocol_hash: &str) -> Self {
        Self {
            format: FORMAT.to_string(),
            protocol_hash: protocol_hash.to_string(),
            trials: BTreeMap::new(),
        }
    }

    /// Loads DIR/progress.json, or a new record when there is none.
    pub fn load_or_new(dir: &Path, protocol_hash: &str) -> anyhow::Result<Self> {
        let p = path(dir);
        if !p.exists() {
            return Ok(Self::new(protocol_hash));
        }
        let text =
            std::fs::read_to_string(&p).with_context(|| format!("reading {}", p.display()))?;
        let prog: Progress =
            serde_json::from_str(&text).with_context(|| format!("parsing {}", p.display()))?;
        if prog.protocol_hash != protocol_hash {
            bail!(
                "{} belongs to another protocol (hash {} here, {} in the file): use a new --out",
                p.display(),
                protocol_hash,
                prog.protocol_hash
            );
        }
        Ok(prog)
    }

    /// Trial `id`'s state (None: never started).
    pub fn state(&self, id: u32) -> Option<TrialState> {
        self.trials.get(&id).map(|e| e.state)
    }

    /// Done or failed: a resume skips it.
    pub fn is_finished(&self, id: u32) -> bool {
        matches!(self.state(id), Some(TrialState::Done | TrialState::Failed))
    }

    /// Record a state (in memory; the caller saves); `Running` counts an attempt.
    pub fn set(&mut self, id: u32, state: TrialState) {
        let e = self
            .trials
            .entry(id)
            .or_insert(TrialEntry { state, attempts: 0 });
        if state == TrialState::Running {
            e.attempts += 1;
        }
        e.state = state;
    }

    /// Writes DIR/progress.json atomically.
    pub fn save(&self, dir: &Path) -> anyhow::Result<()> {
        write_atomic(&path(dir), serde_json::to_string_pretty(self)?.as_bytes())
    }
}

/// Temp file in the same folder, fsync, rename, fsync the folder.
pub fn write_atomic(path: &Path, bytes: &[u8]) -> anyhow::Result<()> {
    let tmp = path.with_extension("tmp");
    {
        let mut f =
            std::fs::File::create(&tmp).with_context(|| format!("creating {}", tmp.display()))?;
        f.write_all(bytes)?;
        f.sync_all()?;
    }
    std::fs::rename(&tmp, path).with_context(|| format!("renaming to {}", path.display()))?;
    if let Some(dir) = path.parent() {
        if let Ok(d) = std::fs::File::open(dir) {
            let _ = d.sync_all();
        }
    }
    Ok(())
}

/// Moves a partial trial folder aside as `<folder>.interrupted-N` (first free N); returns the
/// new name, or None when there was no folder.
pub fn move_aside(folder: &Path) -> anyhow::Result<Option<PathBuf>> {
    if !folder.exists() {
        return Ok(None);
    }
    for n in 1.. {
        let mut name = folder.as_os_str().to_owned();
        name.push(format!(".interrupted-{n}"));
        let target = PathBuf::from(name);
        if !target.exists() {
            std::fs::rename(folder, &target)
                .with_context(|| format!("moving {} aside", folder.display()))?;
            return Ok(Some(target));
        }
    }
    Ok(None)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_and_counts_attempts() -> anyhow::Result<()> {
        let dir = tempfile::tempdir()?;
        let mut p = Progress::new("abc");
        p.set(0, TrialState::Running);
        p.set(0, TrialState::Done);
        p.set(1, TrialState::Running);
        p.set(1, TrialState::Running);
        p.save(dir.path())?;
        let q = Progress::load_or_new(dir.path(), "abc")?;
        assert_eq!(q, p);
        assert!(q.is_finished(0) && !q.is_finished(1));
        assert_eq!(q.trials[&1].attempts, 2);
        assert!(Progress::load_or_new(dir.path(), "other").is_err());
        Ok(())
    }

    #[test]
    fn move_aside_picks_a_free_name() -> anyhow::Result<()> {
        let dir = tempfile::tempdir()?;
        let t = dir.path().join("trial-000");
        std::fs::create_dir(&t)?;
        assert_eq!(
            move_aside(&t)?,
            Some(dir.path().join("trial-000.interrupted-1"))
        );
        std::fs::create_dir(&t)?;
        assert_eq!(
            move_aside(&t)?,
            Some(dir.path().join("trial-000.interrupted-2"))
        );
        assert_eq!(move_aside(&t)?, None);
        Ok(())
    }
}
