//! What the reading subcommands share: a session of one or more log files read in order, the
//! channel filter, and the schema registry from `--types`.

use std::ops::ControlFlow;
use std::path::{Path, PathBuf};

use anyhow::Context;
use lcm::log::{LogEvent, LogReadStats, LogReader};
use regex::Regex;

use crate::cli::InvalidInput;
use crate::schema::Registry;

/// Suffix of the manifests `record` writes beside each log.
pub const MANIFEST_SUFFIX: &str = ".manifest.json";

/// The log files among `paths`, in order, without manifests (a shell glob `s.lcm*` matches
/// them too).
pub fn log_files(paths: &[PathBuf]) -> Vec<PathBuf> {
    paths
        .iter()
        .filter(|p| !p.to_string_lossy().ends_with(MANIFEST_SUFFIX))
        .cloned()
        .collect()
}

/// A channel regex anchored at both ends, as LCM subscriptions anchor theirs.
pub fn channel_filter(pattern: Option<&str>) -> anyhow::Result<Option<Regex>> {
    pattern
        .map(|p| {
            Regex::new(&format!("^(?:{p})$"))
                .map_err(|e| InvalidInput(format!("--channel {p:?} is not a valid regex: {e}")))
        })
        .transpose()
        .map_err(Into::into)
}

/// The built-in `hsc` types plus `--types DIR`.
pub fn registry(types: Option<&Path>) -> anyhow::Result<Registry> {
    let reg = match types {
        None => Registry::hsc(),
        Some(dir) => Registry::hsc_with_dir(dir),
    };
    // Schema problems are the user's file (file:line:col in the message).
    reg.map_err(|e| InvalidInput(format!("loading schemas: {e}")).into())
}

/// Calls `f(file_index, event)` for every event of every file in order; `f` may stop early.
/// Returns each file's reader statistics (resyncs, truncated tail).
pub fn for_each_event(
    files: &[PathBuf],
    mut f: impl FnMut(usize, &LogEvent) -> anyhow::Result<ControlFlow<()>>,
) -> anyhow::Result<Vec<LogReadStats>> {
    let mut stats = Vec::with_capacity(files.len());
    for (i, path) in files.iter().enumerate() {
        let mut reader =
            LogReader::open(path).with_context(|| format!("opening {}", path.display()))?;
        let mut stop = false;
        while let Some(ev) = reader
            .next_event()
            .with_context(|| format!("reading {}", path.display()))?
        {
            if f(i, &ev)?.is_break() {
                stop = true;
                break;
            }
        }
        stats.push(reader.stats().clone());
        if stop {
            break;
        }
    }
    Ok(stats)
}

/// Total size of the files, for progress bars.
pub fn total_bytes(files: &[PathBuf]) -> u64 {
    files
        .iter()
        .filter_map(|p| std::fs::metadata(p).ok())
        .map(|m| m.len())
        .sum()
}
