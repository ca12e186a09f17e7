//! Fixtures shared by the modules.

use std::sync::{Mutex, MutexGuard};

/// One lock for the CPU-heavy tests of every module (daemons, emulators, whole protocols):
/// when each tool had its own test binary, cargo ran them one after another, so two heavy
/// tests of different tools never overlapped on the 2-CPU CI machine; this keeps it so.
static HEAVY: Mutex<()> = Mutex::new(());

/// Holds [`HEAVY`] for the caller's test (a panicking holder does not poison it for the rest).
pub fn serial() -> MutexGuard<'static, ()> {
    HEAVY.lock().unwrap_or_else(|p| p.into_inner())
}
