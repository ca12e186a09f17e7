//! `Lcm::from_env` reads `LCM_DEFAULT_URL`. The environment is process-wide and this binary runs
//! every integration test of the crate on parallel threads, so the test never sets the variable
//! in its own process (`set_var` beside threads that read the environment is unsound): it runs
//! this same test binary again as a child, filtered to this one test, with the variable given
//! to the child by `Command::env`, and the child checks what `from_env` made of it.
//! memq URLs and a refused udpm URL only: nothing here opens a socket.

use std::process::Command;

use lcm::{Error, Lcm, LcmUrl, UrlError};

/// Tells the child which case it is; unset in the parent.
const CASE_VAR: &str = "HSC_LCM_FROM_ENV_CASE";
/// This test's name as libtest filters it (`--exact`).
const THIS_TEST: &str = "from_env::from_env_honours_lcm_default_url";

#[test]
fn from_env_honours_lcm_default_url() {
    match std::env::var(CASE_VAR).as_deref() {
        Err(_) => {
            for (case, url) in [
                ("memq", "memq://from-env"),
                ("typo", "udpm://239.255.76.67:7667?tll=0"),
            ] {
                run_child(case, url);
            }
        }
        Ok("memq") => {
            let lcm = Lcm::from_env().unwrap();
            assert_eq!(
                lcm.url(),
                &LcmUrl::Memq {
                    name: "from-env".into()
                }
            );
        }
        Ok("typo") => match Lcm::from_env() {
            Err(Error::Url(UrlError::UnknownOption { option })) => assert_eq!(option, "tll"),
            other => panic!("a typo in LCM_DEFAULT_URL must be refused, got {other:?}"),
        },
        Ok(other) => panic!("{CASE_VAR}={other}: unknown case"),
    }
}

/// Runs this test alone in a child process with `LCM_DEFAULT_URL=url`; it must pass, and it
/// must really have run (a filter that matched nothing would also exit 0).
fn run_child(case: &str, url: &str) {
    let exe = std::env::current_exe().unwrap_or_else(|e| panic!("current_exe: {e}"));
    let out = Command::new(&exe)
        .args([THIS_TEST, "--exact", "--test-threads=1"])
        .env(CASE_VAR, case)
        .env("LCM_DEFAULT_URL", url)
        .output()
        .unwrap_or_else(|e| panic!("running {}: {e}", exe.display()));
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "case {case} (LCM_DEFAULT_URL={url}) failed:\n{stdout}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        stdout.contains(&format!("test {THIS_TEST} ... ok")) && stdout.contains("1 passed"),
        "case {case}: the child did not run the test:\n{stdout}"
    );
}
