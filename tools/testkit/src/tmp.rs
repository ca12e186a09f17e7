//! Directories for fixtures that live as long as the test process. A fixture kept in a static
//! (`OnceLock`) is never dropped, so a `tempfile::TempDir` in one is never removed: every run
//! left its bundles in /tmp. These live under the test's target dir instead
//! (`env!("CARGO_TARGET_TMPDIR")`, which cargo sets for integration tests), one folder per
//! process, and the first call of a process removes the folders of processes that are gone.

use std::path::{Path, PathBuf};
use std::sync::Once;

static SWEPT: Once = Once::new();

/// A fresh, empty directory `<tmpdir>/hsc-fixtures/<pid>/<name>` for a process-lifetime
/// fixture (`tmpdir`: the caller's `env!("CARGO_TARGET_TMPDIR")`). The first call of a process
/// removes `<tmpdir>/hsc-fixtures/<pid>` of every process no longer running (`/proc/<pid>`
/// gone): their fixtures are of no use to anyone, and a test binary running beside this one
/// (another package's, in the shared target dir) keeps its own.
pub fn process_dir(tmpdir: &str, name: &str) -> PathBuf {
    let base = Path::new(tmpdir).join("hsc-fixtures");
    SWEPT.call_once(|| sweep(&base));
    let dir = base.join(std::process::id().to_string()).join(name);
    // (A folder of the same name is a leftover of a reused pid: start from nothing.)
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap_or_else(|e| panic!("{}: {e}", dir.display()));
    dir
}

/// Removes the folders of `base` named after a process that is gone.
fn sweep(base: &Path) {
    let Ok(entries) = std::fs::read_dir(base) else {
        return; // none yet
    };
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(pid) = name.to_str().and_then(|n| n.parse::<u32>().ok()) else {
            continue; // not ours
        };
        if pid != std::process::id() && !Path::new("/proc").join(pid.to_string()).exists() {
            let _ = std::fs::remove_dir_all(e.path());
        }
    }
}
