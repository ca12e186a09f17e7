//! Messages published by the official `lcm.jar` reach our subscriber intact. lcm.jar frames
//! differently from liblcm (spec 1.3): the short-message threshold is `channel + payload <=
//! 64000` (NUL not counted) and fragments carry up to 64000 bytes, so a receiver that assumes
//! liblcm's 65487-byte fragments misplaces the data.

use crate::support::{self, ChildGuard, PEER_TIMEOUT};
use lcm::{Lcm, SubscribeOptions};
use std::path::PathBuf;
use std::process::Command;

/// `javac` from `JAVA_HOME` or `PATH`; panics (never skips) when there is none.
fn javac() -> PathBuf {
    if let Ok(home) = std::env::var("JAVA_HOME") {
        let p = PathBuf::from(home).join("bin/javac");
        if p.exists() {
            return p;
        }
    }
    let path = std::env::var_os("PATH").unwrap_or_default();
    std::env::split_paths(&path)
        .map(|d| d.join("javac"))
        .find(|p| p.exists())
        .unwrap_or_else(|| {
            panic!("javac not found (JAVA_HOME or PATH): the lcm.jar conformance tests need a JDK")
        })
}

/// Compiles `peers/JavaPub.java` against lcm.jar into a fresh directory.
fn compile_java_pub() -> tempfile::TempDir {
    let dir = tempfile::tempdir().unwrap_or_else(|e| panic!("tempdir: {e}"));
    let mut cmd = Command::new(javac());
    cmd.arg("-cp")
        .arg(support::lcm_jar())
        .arg("-d")
        .arg(dir.path())
        .arg(support::peer_file("JavaPub.java"));
    support::run_to_completion("javac JavaPub.java", cmd, PEER_TIMEOUT * 3);
    dir
}

#[test]
fn lcm_jar_fragments_are_reassembled() {
    let (_, url) = support::netns_url();
    let classes = compile_java_pub();
    let ours = Lcm::new(&url).unwrap_or_else(|e| panic!("Lcm::new: {e}"));
    let sub = ours
        .subscribe("JAVA", SubscribeOptions::unlimited())
        .unwrap_or_else(|e| panic!("subscribe: {e}"));

    let classpath = format!(
        "{}:{}",
        support::lcm_jar().display(),
        classes.path().display()
    );
    let mut cmd = Command::new("java");
    cmd.arg("-cp").arg(classpath).arg("JavaPub").arg(&url);
    support::peer_env(&mut cmd);
    let mut peer = ChildGuard::spawn("java JavaPub", cmd);

    // With the 4-byte channel "JAVA": 63996 is lcm.jar's largest short payload, 63997 its
    // smallest fragmented one; 64000-byte fragments put later data at offsets 63995, 127995, ...
    let sizes = [
        0usize,
        10,
        63_996,
        63_997,
        64_000,
        100_000,
        300_000,
        1 << 20,
    ];
    let mut earlier = Vec::new();
    for (i, &size) in sizes.iter().enumerate() {
        let salt = 120 + i as u8;
        support::expect_pattern_message(&sub, "JAVA", size, salt, &earlier, || {
            peer.send_line(&format!("JAVA {salt} {size}"));
            assert_eq!(
                peer.line(PEER_TIMEOUT * 2),
                "SENT",
                "JavaPub did not publish"
            );
        });
        earlier.push(("JAVA".to_owned(), size, salt));
    }
    peer.wait_success(PEER_TIMEOUT);
    let stats = ours.stats();
    assert_eq!(
        stats.malformed, 0,
        "lcm.jar datagrams counted as malformed: {stats:?}"
    );
}
