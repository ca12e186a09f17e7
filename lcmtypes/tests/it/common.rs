//! Shared helpers for the tests that drive the official LCM 1.5.3 tools.
//!
//! The official peer is found only through the `HSC_LCM_*` variables `scripts/test` exports; a
//! missing variable is a broken test setup, so it panics with instructions instead of skipping.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::{Mutex, MutexGuard};

/// One lock for the heavy tests (gcc, javac and Python on every schema; the Python self-test on
/// the bus, which gives up after 5 s): when each file was its own test binary, cargo ran them
/// one after another, so they never overlapped on the 2-CPU CI machine; this keeps it so.
static HEAVY: Mutex<()> = Mutex::new(());

/// Holds [`HEAVY`] for the caller's test (a panicking holder does not poison it for the rest).
pub fn serial() -> MutexGuard<'static, ()> {
    HEAVY.lock().unwrap_or_else(|p| p.into_inner())
}

/// The schemas, one per channel of design.md section 5, in channel-table order (a test checks
/// the list against `hsc/*.lcm`, so a new schema cannot miss the official checks).
pub const SCHEMAS: [(&str, &str); 11] = [
    ("HSC_WHEEL_STATE", "wheel_state_t"),
    ("HSC_AUTHORITY", "authority_t"),
    ("HSC_STATUS", "status_t"),
    ("HSC_EVENT", "event_t"),
    ("HSC_HUMAN_INTENT", "human_intent_t"),
    ("HSC_AUTOMATION_INTENT", "automation_intent_t"),
    ("HSC_TRIAL_CMD", "trial_cmd_t"),
    ("HSC_ESTOP", "estop_t"),
    ("HSC_VEHICLE_STATE", "vehicle_state_t"),
    ("HSC_ROAD_TORQUE", "road_torque_t"),
    ("HSC_SIM_HUMAN", "sim_human_t"),
];

/// The value of a required environment variable, as a path that must exist.
pub fn required_path(var: &str) -> PathBuf {
    let Some(value) = std::env::var_os(var) else {
        panic!(
            "{var} is not set: this test needs the official LCM 1.5.3 peer. Run it through \
             scripts/test, or set HSC_LCM_BIN, HSC_LCM_JAR, HSC_LCM_INCLUDE and HSC_LCM_PYTHON \
             yourself (locally: HSC_LCM_BIN=/tmp/lcmvenv/bin \
             HSC_LCM_PYTHON=/tmp/lcmvenv/bin/python \
             HSC_LCM_JAR=/tmp/lcmvenv/lib/python3.11/site-packages/share/java/lcm.jar \
             HSC_LCM_INCLUDE=/tmp/lcmvenv/lib/python3.11/site-packages/include)"
        );
    };
    let path = PathBuf::from(value);
    assert!(path.exists(), "{var}={} does not exist", path.display());
    path
}

/// `$HSC_LCM_BIN/lcm-gen`.
pub fn lcm_gen() -> PathBuf {
    let bin = required_path("HSC_LCM_BIN").join("lcm-gen");
    assert!(bin.exists(), "{} does not exist", bin.display());
    bin
}

/// The official Python interpreter with the `lcm` module.
pub fn lcm_python() -> PathBuf {
    required_path("HSC_LCM_PYTHON")
}

/// `lcmtypes/hsc/<name>.lcm`.
pub fn schema_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("hsc")
        .join(format!("{name}.lcm"))
}

/// Runs a command and returns its output, panicking with stdout/stderr when it fails.
pub fn run_ok(cmd: &mut Command, what: &str) -> Output {
    let out = cmd
        .output()
        .unwrap_or_else(|e| panic!("{what}: could not start {cmd:?}: {e}"));
    assert!(
        out.status.success(),
        "{what} failed ({}): {cmd:?}\n--- stdout\n{}\n--- stderr\n{}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// Generates Python for every schema into `dir` (one lcm-gen call per file: the `package`
/// directive leaks across files within one call).
pub fn generate_python(dir: &Path) {
    for (_, name) in SCHEMAS {
        run_ok(
            Command::new(lcm_gen())
                .arg("-p")
                .arg("--ppath")
                .arg(dir)
                .arg(schema_path(name)),
            &format!("lcm-gen -p {name}"),
        );
    }
}
