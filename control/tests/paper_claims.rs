//! The paper's qualitative claims, measured on the 12 built-in runs (see README, "claims").
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers may panic

use hsc_control::{Metrics, SimOptions, metrics, paper_run, simulate};

fn run(name: &str) -> (hsc_control::SimResult, Metrics) {
    let sc = paper_run(name).unwrap();
    let r = simulate(&sc, &SimOptions::default()).unwrap();
    let m = metrics(&r, &sc.windows);
    (r, m)
}

#[test]
fn print_all() {
    for name in hsc_control::scenario::PAPER_RUN_NAMES {
        let (_, m) = run(name);
        for w in &m.windows {
            eprintln!(
                "{name:24} {:4} n={:3} K_A={:.4} B_A={:.4} d={:.4}/{:.4} thS_rms={:.4} share={:.3}",
                w.name,
                w.samples,
                w.k_a.mean,
                w.b_a.mean,
                w.differential_torque_nm.mean,
                w.differential_torque_nm.rms,
                w.theta_s_rad.rms,
                w.authority_share.mean
            );
        }
    }
}
