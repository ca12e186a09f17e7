//! The safety envelope check (pure): the daemon's torque and impedance limits, and every
//! condition's values, must lie within what the ethics approval allows.
//!
//! How the daemon's limits are known: hsc-trial reads the daemon's config file (the one it
//! generated with `--start-daemon`, or `--daemon-config FILE` for a daemon already running) and
//! checks that its hash equals `status_t.config_hash` on HSC_STATUS, so the file checked is the
//! config the daemon actually runs. No daemon change or extra command is needed.

use hsc_daemon_config::Config;

use hsc_control::Condition;

use super::protocol::{Envelope, Protocol};

/// The limits of a daemon config that the envelope bounds.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct DaemonLimits {
    /// The daemon's wheel torque limit, N·m.
    pub torque_max_nm: f64,
    /// The daemon's K_A limit, N·m/rad.
    pub k_a_max_nm_per_rad: f64,
    /// The daemon's B_A limit, N·m·s/rad.
    pub b_a_max_nms_per_rad: f64,
}

impl DaemonLimits {
    /// The limits `cfg` runs with.
    pub fn of(cfg: &Config) -> Self {
        let l = cfg.limits();
        Self {
            torque_max_nm: l.torque_max_nm,
            k_a_max_nm_per_rad: l.k_a_max_nm_per_rad,
            b_a_max_nms_per_rad: l.b_a_max_nms_per_rad,
        }
    }
}

/// Every way the daemon or the protocol exceeds the envelope (empty: within it).
pub fn violations(env: &Envelope, daemon: &DaemonLimits, p: &Protocol) -> Vec<String> {
    let mut out = Vec::new();
    let mut check = |what: &str, have: f64, max: f64| {
        if have > max {
            out.push(format!("{what} = {have} exceeds the envelope's {max}"));
        }
    };
    check(
        "daemon limits.torque_max_nm",
        daemon.torque_max_nm,
        env.torque_max_nm,
    );
    check(
        "daemon limits.k_a_max_nm_per_rad",
        daemon.k_a_max_nm_per_rad,
        env.k_a_max_nm_per_rad,
    );
    check(
        "daemon limits.b_a_max_nms_per_rad",
        daemon.b_a_max_nms_per_rad,
        env.b_a_max_nms_per_rad,
    );
    for c in &p.conditions {
        check(
            &format!("condition {} K_A", c.name),
            c.z_a.k_nm_per_rad,
            env.k_a_max_nm_per_rad,
        );
        check(
            &format!("condition {} B_A", c.name),
            c.z_a.b_nms_per_rad,
            env.b_a_max_nms_per_rad,
        );
        if c.kind == Condition::Adaptive {
            check(
                &format!("condition {} eps", c.name),
                c.eps_nm,
                env.torque_max_nm,
            );
        }
    }
    out
}

/// `status_t.config_hash` of a config, as hscd publishes it.
pub fn config_hash(cfg: &Config) -> String {
    format!("{:016x}", cfg.hash())
}
