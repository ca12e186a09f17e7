//! The paper's claims (section IV), measured on the 12 built-in runs. README "Claims" lists
//! what the paper says next to these numbers; run with `--nocapture` to print the table.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers may panic

use hsc_control::scenario::PAPER_RUN_NAMES;
use hsc_control::{Metrics, SimOptions, WindowMetrics, metrics, paper_run, simulate};

fn run(name: &str) -> Metrics {
    let sc = paper_run(name).unwrap();
    let r = simulate(&sc, &SimOptions::default()).unwrap();
    metrics(&r, &sc.windows)
}

fn win<'a>(m: &'a Metrics, w: &str) -> &'a WindowMetrics {
    m.window(w).unwrap()
}

#[test]
fn print_table() {
    for name in PAPER_RUN_NAMES {
        for w in &run(name).windows {
            eprintln!(
                "{name:22} {:4} n={:3} K_A={:.4} B_A={:.4} d_mean={:.4} d_rms={:.4} thS_rms={:.4} share={:.3}",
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

/// Fig 3: "automation tries to match its impedance with the human driver".
#[test]
fn fig3_cooperative_k_a_follows_k_h() {
    let m = run("fig3_eps0.1");
    let (p1, p2, p3) = (win(&m, "P1"), win(&m, "P2"), win(&m, "P3"));
    assert_eq!((p1.samples, p2.samples, p3.samples), (80, 120, 101));
    assert!((p1.k_a.mean - 1.0).abs() < 0.05, "{}", p1.k_a.mean);
    assert!((p3.k_a.mean - 0.75).abs() < 0.05, "{}", p3.k_a.mean);
    // In P2 the human's torque alone is below eps, so the floor keeps K_A above K_H = 0.05.
    assert!(p2.k_a.mean > 0.1 && p2.k_a.mean < 0.4, "{}", p2.k_a.mean);
    assert!(p1.k_a.mean > p3.k_a.mean && p3.k_a.mean > p2.k_a.mean);
    // Without the floor the match is tight in every phase.
    let m0 = run("fig3_eps0");
    let q = |w: &str| win(&m0, w).k_a.mean;
    assert!(
        (q("P1") - 1.0).abs() < 0.02
            && (q("P2") - 0.05).abs() < 0.03
            && (q("P3") - 0.75).abs() < 0.05
    );
    // Equal stiffness: shared authority around one half in P1.
    assert!((p1.authority_share.mean - 0.5).abs() < 0.02);
}

/// Fig 4: "the automation system adopts a smaller stiffness"; "B_A also remains low it still
/// changes at the instances of conflict".
#[test]
fn fig4_non_cooperative_yields_stiffness() {
    let m = run("fig4");
    let q2 = win(&m, "Q2");
    assert_eq!(q2.samples, 170);
    assert!(q2.k_a.mean < 0.05, "{}", q2.k_a.mean);
    assert!(q2.authority_share.mean < 0.1);
    assert!(
        q2.b_a.mean > 0.01,
        "B_A moves at conflicts: {}",
        q2.b_a.mean
    );
}

/// Fig 5: "higher values for eps … result in a bigger differential torque".
#[test]
fn fig5_differential_torque_grows_with_eps() {
    let d: Vec<f64> = [
        "fig5_eps0",
        "fig5_eps0.05",
        "fig5_eps0.1",
        "fig5_eps0.2",
        "fig5_eps0.5",
    ]
    .iter()
    .map(|n| win(&run(n), "Q2").differential_torque_nm.mean)
    .collect();
    for w in d.windows(2) {
        assert!(w[1] > w[0], "not increasing: {d:?}");
    }
}

/// Fig 6: fixed impedance cancels (th_S ≈ 0) and fights; adaptive moves the wheel and fights
/// much less.
#[test]
fn fig6_adaptive_beats_fixed() {
    let fixed = run("fig6_khconst_fixed");
    let adaptive = run("fig6_khconst_adaptive");
    let (f, a) = (win(&fixed, "all"), win(&adaptive, "all"));
    assert!(
        f.theta_s_rad.rms < 1e-3,
        "fixed, equal impedances: {}",
        f.theta_s_rad.rms
    );
    assert!(a.theta_s_rad.rms > 0.1, "adaptive: {}", a.theta_s_rad.rms);
    let ratio = a.differential_torque_nm.mean / f.differential_torque_nm.mean;
    assert!(ratio < 0.5, "K_H constant: adaptive/fixed mean d = {ratio}");
    let ratio4 = win(&run("fig6_khfig4_adaptive"), "Q2")
        .differential_torque_nm
        .mean
        / win(&run("fig6_khfig4_fixed"), "Q2")
            .differential_torque_nm
            .mean;
    assert!(
        ratio4 < 0.5,
        "Fig 4 profile: adaptive/fixed mean d = {ratio4}"
    );
}

#[test]
fn metrics_serialise_to_json() {
    let m = run("fig3_eps0.1");
    let v: serde_json::Value = serde_json::to_value(&m).unwrap();
    assert_eq!(v["scenario"], "fig3_eps0.1");
    assert_eq!(v["windows"][0]["name"], "all");
    assert_eq!(v["windows"][0]["samples"], 301);
    assert!(v["windows"][1]["k_a"]["mean"].as_f64().unwrap() > 0.9);
}
