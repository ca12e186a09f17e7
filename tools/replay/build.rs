//! Embeds the git commit this build was made from (`HSC_GIT_COMMIT`, for the bundles hsc-replay
//! writes), or "unknown" where there is no git or no repository (a source tarball).

use std::process::Command;

fn main() {
    let commit = Command::new("git")
        .args(["rev-parse", "HEAD"])
        .output()
        .ok()
        .filter(|o| o.status.success())
        .and_then(|o| String::from_utf8(o.stdout).ok())
        .map(|s| s.trim().to_string())
        .filter(|s| !s.is_empty())
        .unwrap_or_else(|| "unknown".to_string());
    println!("cargo:rustc-env=HSC_GIT_COMMIT={commit}");
    // Rebuilt when this crate changes (not on every commit elsewhere, which would rebuild it
    // for every helper on the shared tree): the commit is that of the last build of this crate.
    println!("cargo:rerun-if-changed=build.rs");
    println!("cargo:rerun-if-changed=src");
}
