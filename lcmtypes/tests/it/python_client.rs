//! `examples/python_client.py --self-test` works with the official lcm-gen and `lcm` module:
//! it publishes a human intent and a trial command and reads both back over UDP multicast.
//! (The end-to-end run against hscd comes with the daemon.)

use crate::common::{generate_python, lcm_python, run_ok};
use std::path::Path;
use std::process::Command;

/// Multicast only inside the private network namespace scripts/test creates.
fn require_netns() {
    if std::env::var("HSC_NETNS").as_deref() != Ok("1") {
        panic!(
            "this test opens UDP multicast sockets and must run in a private network namespace \
             with HSC_NETNS=1. Run `scripts/test`, or:\n  HSC_NETNS=1 unshare -n bash -c 'ip link \
             set lo up && ip link set lo multicast on && ip route add 224.0.0.0/4 dev lo && \
             cargo test -p hsc-lcmtypes --offline'"
        );
    }
}

#[test]
fn python_client_self_test_round_trips_over_the_bus() {
    let _heavy = crate::common::serial();
    require_netns();
    let python = lcm_python();
    let tmp = tempfile::tempdir().expect("temp dir");
    generate_python(tmp.path());
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/python_client.py");
    let out = run_ok(
        Command::new(&python)
            .arg(&script)
            .arg("--types")
            .arg(tmp.path())
            .arg("--self-test")
            // A port of its own, always ttl=0: nothing leaves the namespace.
            .args(["--url", "udpm://239.255.76.67:7741?ttl=0"]),
        "python_client.py --self-test",
    );
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        stdout.contains("self-test ok: human_intent_t") && stdout.contains("21 preview samples"),
        "unexpected output: {stdout}"
    );
}

#[test]
fn python_client_explains_missing_types() {
    let python = lcm_python();
    let tmp = tempfile::tempdir().expect("temp dir");
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("examples/python_client.py");
    let out = Command::new(&python)
        .arg(&script)
        .arg("--types")
        .arg(tmp.path())
        .arg("--self-test")
        .env_remove("PYTHONPATH")
        .output()
        .expect("start python");
    assert!(!out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert!(stderr.contains("lcm-gen -p --ppath"), "stderr: {stderr}");
}
