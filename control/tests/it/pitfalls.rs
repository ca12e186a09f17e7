//! Spec §7: every pitfall pinned by a test that fails if it comes back.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers may panic

use hsc_control::scenario::Profile;
use hsc_control::{
    Controller, ControllerConfig, Impedance, Sample, SimOptions, paper_run, simulate,
};

fn sim(sc: &hsc_control::Scenario) -> Vec<Sample> {
    simulate(sc, &SimOptions::default()).unwrap().samples
}

fn mean_k_a(s: &[Sample], from_s: f64, to_s: f64) -> f64 {
    let v: Vec<f64> = s
        .iter()
        .filter(|x| x.t_s >= from_s - 1e-9 && x.t_s < to_s - 1e-9)
        .map(|x| x.k_a)
        .collect();
    v.iter().sum::<f64>() / v.len() as f64
}

/// Clamping Gamma >= 0 would make Z(k+1) >= a~ Z(k) >= Z(k): an impedance could never fall.
#[test]
fn clamp_acts_on_z_not_gamma() {
    let s = sim(&paper_run("fig3_eps0.1").unwrap());
    let biggest_drop = s
        .windows(2)
        .map(|w| w[1].k_a - w[0].k_a)
        .fold(0.0, f64::min);
    assert!(
        biggest_drop < -0.2,
        "K_A must be able to fall, largest drop {biggest_drop}"
    );
    assert!(
        s.iter().any(|x| x.gamma_k < 0.0),
        "falling impedance needs Gamma < 0"
    );
    assert!(mean_k_a(&s, 8.0, 20.0) < 0.5 * mean_k_a(&s, 0.0, 8.0));
}

/// Clamping the paper's row vector Omega = [B/Ts + K, -B/Ts] would force B = 0.
#[test]
fn clamp_is_not_applied_to_omega() {
    let s = sim(&paper_run("fig3_eps0.1").unwrap());
    let b_max = s.iter().map(|x| x.b_a).fold(0.0, f64::max);
    assert!(b_max > 0.1, "B_A must be free to rise, max {b_max}");
    assert!(s.iter().all(|x| x.b_a >= 0.0 && x.k_a >= 0.0));
}

/// Z_A(k+1) computed at t_k acts from t_{k+1}: a K_H step at k = 80 reaches the wheel at k = 80
/// and is answered from k = 81, not earlier.
#[test]
fn one_sample_computation_delay() {
    let switched = sim(&paper_run("fig3_eps0.1").unwrap());
    let mut sc = paper_run("fig3_eps0.1").unwrap();
    sc.k_h = Profile::constant(1.0);
    let constant = sim(&sc);
    for k in 0..=80 {
        assert_eq!(
            (switched[k].b_a, switched[k].k_a),
            (constant[k].b_a, constant[k].k_a),
            "k {k}"
        );
    }
    assert_eq!(
        switched[80].k_h, 0.05,
        "the step reaches the wheel at k = 80"
    );
    assert_ne!(switched[80].tau_h_nm, constant[80].tau_h_nm);
    assert_ne!(
        switched[81].k_a, constant[81].k_a,
        "and is answered from k = 81"
    );
}

/// The cost uses intent torques and never the wheel state: the impedance series must not depend
/// on the wheel at all.
#[test]
fn cost_never_reads_the_wheel() {
    let base = paper_run("fig4").unwrap();
    let mut heavy = base.clone();
    heavy.wheel.j_sw_kgm2 = 1.0;
    heavy.wheel.b_sw_nms_per_rad = 0.5;
    let (a, b) = (sim(&base), sim(&heavy));
    assert!(
        a.iter()
            .zip(&b)
            .any(|(x, y)| (x.theta_s_rad - y.theta_s_rad).abs() > 1e-3)
    );
    for (x, y) in a.iter().zip(&b) {
        assert_eq!(
            (x.b_a, x.k_a, x.tau_a_nm),
            (y.b_a, y.k_a, y.tau_a_nm),
            "k {}",
            x.k
        );
    }
}

/// The tie-break keeps an impedance that already explains the human's torque. Min-norm Gamma
/// (Gamma = 0 when possible) would drift on the unstable mode a~ = 1.11 instead.
#[test]
fn tie_break_holds_a_matching_impedance() {
    let mut sc = paper_run("fig3_eps0.1").unwrap();
    sc.k_h = Profile::constant(1.0);
    let s = sim(&sc);
    for x in &s {
        assert!(
            (x.k_a - 1.0).abs() < 0.2,
            "K_A drifted to {} at k {}",
            x.k_a,
            x.k
        );
    }
    let mean = s.iter().map(|x| x.k_a).sum::<f64>() / s.len() as f64;
    assert!((mean - 1.0).abs() < 0.03, "mean K_A {mean}");
    // Gamma = 0 would give Z(k+1) = a~ Z(k): the tie-break must not.
    assert!(s.iter().filter(|x| x.gamma_k.abs() < 1e-9).count() < 3);
}

/// pinv on Omega decouples the horizon; the tie-break couples it, so the far end of the preview
/// must still influence Z_A(k+1).
#[test]
fn horizon_stays_coupled() {
    let mut ctl = Controller::new(ControllerConfig::default()).unwrap();
    let th: Vec<f64> = (0..=20)
        .map(|j| 0.3 * (j as f64 * 0.1 * std::f64::consts::TAU / 14.0).sin())
        .collect();
    let z = Impedance::new(0.01, 1.0);
    let a = ctl.step(z, z, &th, &th).unwrap().z_a_next;
    let mut th_far = th.clone();
    th_far[20] += 0.05;
    let b = ctl.step(z, z, &th, &th_far).unwrap().z_a_next;
    assert!(
        (a.k_nm_per_rad - b.k_nm_per_rad).abs() + (a.b_nms_per_rad - b.b_nms_per_rad).abs() > 1e-6
    );
}

/// The literal squared printed cost gives tau_A = sgn·eps/2 whatever the human does; its
/// cooperative K_A phase means come out near 0.37 / 0.27 / 0.36. Ours follow K_H.
#[test]
fn not_the_literal_squared_cost() {
    let s = sim(&paper_run("fig3_eps0.1").unwrap());
    let (p1, p2, p3) = (
        mean_k_a(&s, 0.0, 8.0),
        mean_k_a(&s, 8.0, 20.0),
        mean_k_a(&s, 20.0, 30.1),
    );
    assert!((p1 - 1.0).abs() < 0.05, "P1 {p1}");
    assert!((p3 - 0.75).abs() < 0.05, "P3 {p3}");
    assert!(p2 < 0.35, "P2 {p2}");
}

/// At zero crossings of th_A the regressor is nearly zero: bounded bumps, never NaN.
#[test]
fn zero_crossings_bounded_never_nan() {
    for sc in hsc_control::paper_runs() {
        let s = sim(&sc);
        assert_eq!(s.len(), 301);
        for x in &s {
            let all = [
                x.b_a,
                x.k_a,
                x.theta_s_rad,
                x.omega_s_rad_s,
                x.tau_h_nm,
                x.tau_a_nm,
                x.d_nm,
                x.gamma_b,
                x.gamma_k,
                x.tau_h_int_nm,
                x.tau_a_int_nm,
            ];
            assert!(
                all.iter().all(|v| v.is_finite()),
                "{} k {}: {x:?}",
                sc.name,
                x.k
            );
            assert!(
                x.k_a <= 2.0 && x.b_a <= 3.0,
                "{} k {}: unbounded bump {x:?}",
                sc.name,
                x.k
            );
        }
        // Exactly zero intent at a sample (t = 0, 7, 14, 21, 28 s) must not break the step.
        assert!(s[70].theta_h_rad.abs() < 1e-12);
    }
}
