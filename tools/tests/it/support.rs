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

/// Bus tests run only inside a private network namespace (`scripts/test` makes one and sets
/// `HSC_NETNS=1`); anywhere else they fail, on purpose, with how to run them.
pub fn require_netns() {
    assert!(
        std::env::var("HSC_NETNS").as_deref() == Ok("1"),
        "this test opens UDP multicast sockets and must run inside a private network namespace \
         with HSC_NETNS=1: run scripts/test, or HSC_NETNS=1 unshare -n bash -c 'ip link set lo up \
         && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo && cargo test -p \
         hsc-tools --test it MODULE:: --offline'"
    );
}

/// The test bus on `port`: the test group, ttl=0 (nothing leaves the namespace).
pub fn bus_url(port: u16) -> String {
    format!("udpm://239.255.76.67:{port}?ttl=0")
}

/// The workspace's `hscd`, beside the tools' binaries (`cargo build --workspace`, as
/// scripts/test does, or `cargo build -p hsc-daemon`); a dev-dependency would build only its
/// library.
pub fn hscd_bin() -> std::path::PathBuf {
    let bin = std::path::Path::new(env!("CARGO_BIN_EXE_hsc-trial")).with_file_name("hscd");
    assert!(
        bin.is_file(),
        "{} is missing: build it first (`cargo build -p hsc-daemon --bin hscd`; scripts/test does)",
        bin.display()
    );
    bin
}

/// The stdout of a run that must have succeeded (else its status, stdout and stderr).
pub fn check(out: &std::process::Output, what: &str) -> String {
    assert!(
        out.status.success(),
        "{what} failed ({}):\nstdout:\n{}\nstderr:\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    String::from_utf8_lossy(&out.stdout).into_owned()
}

/// Starts `cmd`'s process with SIGINT and SIGTERM at their defaults. A test run started in the
/// background (`scripts/test &`, nohup) has SIGINT ignored and children inherit that; the
/// official lcm-logger is a Python script, which then never ends on the SIGINT a test sends
/// (Python installs no handler for a signal ignored at start-up). Our own binaries install
/// their handlers whatever they inherit.
pub fn default_signals(cmd: &mut std::process::Command) -> &mut std::process::Command {
    use std::os::unix::process::CommandExt;
    // SAFETY: signal(2) is async-signal-safe, as pre_exec requires; nothing is allocated.
    unsafe {
        cmd.pre_exec(|| {
            libc::signal(libc::SIGINT, libc::SIG_DFL);
            libc::signal(libc::SIGTERM, libc::SIG_DFL);
            Ok(())
        })
    }
}
