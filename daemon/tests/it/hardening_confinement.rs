//! Multicast confinement: hscd refuses a ttl above 0 unless the config allows it, and
//! `hscd --doctor` reports the interface, route and ttl the bus would use (inside the private
//! namespace `scripts/test` sets up: lo up with MULTICAST and 224.0.0.0/4 via lo).
//!
//! Nothing here sends a datagram: the doctor only `connect`s a UDP socket, and the ttl=1 runs
//! are refused before any socket is opened, or use `--print-config`/`--doctor`.

use std::path::Path;
use std::process::{Command, Output};

fn hscd(args: &[&str], config: Option<&Path>) -> Output {
    let mut c = Command::new(env!("CARGO_BIN_EXE_hscd"));
    if let Some(p) = config {
        c.arg("--config").arg(p);
    }
    c.args(args)
        .env_remove("LCM_DEFAULT_URL")
        .env_remove("HSCD_CONFIG")
        .output()
        .unwrap_or_else(|e| panic!("running hscd: {e}"))
}

fn text(o: &Output) -> (String, String) {
    (
        String::from_utf8_lossy(&o.stdout).into_owned(),
        String::from_utf8_lossy(&o.stderr).into_owned(),
    )
}

const TTL1: &str = "udpm://239.255.76.67:17790?ttl=1";

#[test]
fn ttl_above_zero_refused_at_start_unless_allowed() {
    let _bus = crate::common::bus_shared();
    // Should the refusal ever regress, hscd would publish with ttl=1: only where nothing can
    // leave (the namespace has nothing but lo).
    crate::common::require_netns();
    // Flag, config file and environment: each is refused with exit 3 (invalid input: the
    // config) and a message naming the ttl and the key that allows it. The refusal comes before any socket is opened.
    let o = hscd(&["--lcm-url", TTL1, "--duration", "0.1"], None);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(3), "stdout {out}\nstderr {err}");
    assert!(
        err.contains("ttl=1") && err.contains("allow_ttl_above_zero"),
        "{err}"
    );
    assert!(!out.contains("hscd_summary"), "{out}");

    let (_dir, cfg) = crate::common::config_file(&format!("[lcm]\nurl = \"{TTL1}\"\n"));
    let o = hscd(&["--duration", "0.1"], Some(&cfg));
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(err.contains("lcm.url") && err.contains("ttl=1"), "{err}");

    let o = Command::new(env!("CARGO_BIN_EXE_hscd"))
        .args(["--duration", "0.1"])
        .env("LCM_DEFAULT_URL", TTL1)
        .output()
        .unwrap_or_else(|e| panic!("running hscd: {e}"));
    let (_, err) = text(&o);
    assert_eq!(o.status.code(), Some(3), "{err}");
    assert!(
        err.contains("LCM_DEFAULT_URL") && err.contains("ttl=1"),
        "{err}"
    );

    // Allowed by the config: accepted (shown by --print-config, which opens no socket).
    let (_dir, cfg) = crate::common::config_file(&format!(
        "[lcm]\nurl = \"{TTL1}\"\nallow_ttl_above_zero = true\n"
    ));
    let o = hscd(&["--print-config"], Some(&cfg));
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "{err}");
    assert!(out.contains(TTL1), "{out}");
}

#[test]
fn doctor_reports_the_namespace_bus() {
    let _bus = crate::common::bus_shared();
    crate::common::require_netns();
    let o = hscd(&["--doctor", "--lcm-url", &crate::common::url(17791)], None);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "stdout {out}\nstderr {err}");
    for line in [
        "lcm url: udpm://239.255.76.67:17791?ttl=0",
        "group: 239.255.76.67\n",
        "port: 17791\n",
        "ttl: 0\n",
        "ttl above zero refused: n/a (ttl is 0)",
        "route: 224.0.0.0/4 dev lo",
        "interface: lo\n",
        "multicast route: yes",
        "leaves this machine: no",
        "verdict: OK",
    ] {
        assert!(out.contains(line), "missing `{line}` in\n{out}");
    }
    // lo carries MULTICAST in the namespace (scripts/test sets it).
    assert!(
        out.lines()
            .any(|l| l.starts_with("lo: UP,LOOPBACK,MULTICAST")),
        "{out}"
    );
}

#[test]
fn doctor_flags_ttl_above_zero_and_reports_the_allowed_case() {
    let _bus = crate::common::bus_shared();
    crate::common::require_netns();
    // Not allowed: exit 4 (--doctor's own code; 2 is a usage error) and the reason; the URL
    // is reported rather than refused outright.
    let o = hscd(&["--doctor", "--lcm-url", TTL1], None);
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(4), "stdout {out}\nstderr {err}");
    assert!(out.starts_with("config: built-in defaults"), "{out}");
    assert!(out.contains("ttl: 1\n"), "{out}");
    assert!(out.contains("ttl above zero refused: yes"), "{out}");
    assert!(out.contains("verdict: WOULD LEAVE THE MACHINE"), "{out}");

    // Same URL from a config that allows it: the route is lo here, so it stays on the host.
    let (_dir, cfg) = crate::common::config_file(&format!(
        "[lcm]\nurl = \"{TTL1}\"\nallow_ttl_above_zero = true\n"
    ));
    let o = hscd(&["--doctor"], Some(&cfg));
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(0), "stdout {out}\nstderr {err}");
    assert!(out.contains("(from lcm.url / --lcm-url)"), "{out}");
    assert!(
        out.contains("ttl above zero refused: no (allowed by config)"),
        "{out}"
    );
    assert!(
        out.contains("leaves this machine: no (loopback interface)"),
        "{out}"
    );
}

#[test]
fn doctor_without_a_multicast_route_is_unusable() {
    let _bus = crate::common::bus_shared();
    crate::common::require_netns();
    // A namespace of its own with lo down and no routes: nothing to route the group through.
    let exe = env!("CARGO_BIN_EXE_hscd");
    let o = Command::new("unshare")
        .args(["-n", exe, "--doctor"])
        .env_remove("LCM_DEFAULT_URL")
        .output()
        .unwrap_or_else(|e| panic!("unshare: {e}"));
    let (out, err) = text(&o);
    assert_eq!(o.status.code(), Some(1), "stdout {out}\nstderr {err}");
    assert!(out.contains("route: none"), "{out}");
    assert!(out.contains("problem: no route to 239.255.76.67"), "{out}");
    assert!(out.contains("verdict: UNUSABLE"), "{out}");
}
