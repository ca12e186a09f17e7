//! The offline simulator: order, sampling, integration accuracy, fixed condition.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers may panic

use hsc_control::scenario::PAPER_RUN_NAMES;
use hsc_control::{Condition, SimOptions, paper_run, simulate};

#[test]
fn samples_zero_to_n() {
    let sc = paper_run("fig4").unwrap();
    let r = simulate(&sc, &SimOptions::default()).unwrap();
    assert_eq!(r.samples.len(), 301);
    assert_eq!((r.substeps_per_ts, r.max_substeps_per_ts), (100, 100));
    let s0 = r.samples[0];
    assert_eq!(
        (s0.theta_s_rad, s0.omega_s_rad_s, s0.gamma_b, s0.gamma_k),
        (0.0, 0.0, 0.0, 0.0)
    );
    assert_eq!((s0.b_a, s0.k_a), (0.01, 1.0));
    for (k, s) in r.samples.iter().enumerate() {
        assert_eq!(s.k, k);
        assert!((s.t_s - k as f64 * 0.1).abs() < 1e-12);
        assert_eq!(
            s.step.is_some(),
            k < 300,
            "diagnostics for the step computed at t_k"
        );
        // tau_H(k) uses Theta_H(k) = [(th(k) - th(k-1))/Ts, th(k)] and Z_H(k).
        let th = |t: f64| 0.3 * (std::f64::consts::TAU * t / 14.0).sin();
        let t = k as f64 * 0.1;
        let expect = s.b_h * (th(t) - th(t - 0.1)) / 0.1 + s.k_h * th(t);
        assert!((s.tau_h_nm - expect).abs() < 1e-12);
        assert!((s.d_nm - (s.tau_h_nm - s.tau_a_nm).abs()).abs() < 1e-15);
    }
}

#[test]
fn rk4_at_1ms_is_converged() {
    let sc = paper_run("fig3_eps0.1").unwrap();
    let a = simulate(&sc, &SimOptions::default()).unwrap();
    let b = simulate(
        &sc,
        &SimOptions {
            substep_s: 5e-4,
            ..SimOptions::default()
        },
    )
    .unwrap();
    let worst = a
        .samples
        .iter()
        .zip(&b.samples)
        .map(|(x, y)| (x.theta_s_rad - y.theta_s_rad).abs())
        .fold(0.0, f64::max);
    assert!(worst < 1e-9, "{worst:e}");
    // A coarse step really is different (the check above is not vacuous).
    let c = simulate(
        &sc,
        &SimOptions {
            substep_s: 0.05,
            ..SimOptions::default()
        },
    )
    .unwrap();
    let coarse = a
        .samples
        .iter()
        .zip(&c.samples)
        .map(|(x, y)| (x.theta_s_rad - y.theta_s_rad).abs())
        .fold(0.0, f64::max);
    assert!(coarse > 1e-6, "{coarse:e}");
}

#[test]
fn fixed_condition_holds_z_a_and_reports_its_gamma() {
    let sc = paper_run("fig6_khfig4_fixed").unwrap();
    assert_eq!(sc.condition, Condition::Fixed);
    let r = simulate(&sc, &SimOptions::default()).unwrap();
    for s in &r.samples[1..] {
        assert_eq!((s.b_a, s.k_a), (0.01, 1.0));
        // Gamma that holds Z: (1 - a~)/b~ Z = -Z for alpha = beta = 1.
        assert!((s.gamma_k + 1.0).abs() < 1e-12 && (s.gamma_b + 0.01).abs() < 1e-12);
        assert!(s.step.is_none());
    }
}

#[test]
fn deterministic() {
    for name in PAPER_RUN_NAMES.iter().take(3) {
        let sc = paper_run(name).unwrap();
        assert_eq!(
            simulate(&sc, &SimOptions::default()).unwrap(),
            simulate(&sc, &SimOptions::default()).unwrap()
        );
    }
}

#[test]
fn bounded_solver_runs_and_compares() {
    let mut sc = paper_run("fig4").unwrap();
    sc.controller.solver = hsc_control::Solver::Bounded;
    sc.controller.z_max = Some(hsc_control::Impedance::new(2.0, 5.0));
    let r = simulate(
        &sc,
        &SimOptions {
            compare_solvers: true,
            ..SimOptions::default()
        },
    )
    .unwrap();
    for s in &r.samples {
        assert!(s.b_a >= 0.0 && s.b_a <= 2.0 && s.k_a >= 0.0 && s.k_a <= 5.0);
        if let Some(d) = s.step {
            assert!(d.converged);
            let alt = d.alt_solver_cost.expect("clamp cost reported side by side");
            // The bounded optimum is never worse than clamp's (feasible when within z_max).
            if let Some(z) = d.alt_z_a_next {
                if z.b_nms_per_rad <= 2.0 && z.k_nm_per_rad <= 5.0 {
                    assert!(
                        d.cost.total <= alt * (1.0 + 1e-9) + 1e-15,
                        "k {}: {} > {alt}",
                        s.k,
                        d.cost.total
                    );
                }
            }
        }
    }
}

#[test]
fn live_use_of_a_scenario() {
    let sc = paper_run("fig4").unwrap();
    assert!((sc.human_intent_rad(3.5) - 0.3).abs() < 1e-15);
    assert!((sc.automation_intent_rad(3.5) + 0.3).abs() < 1e-15);
    assert!(sc.human_intent_rate_rad_s(3.5).abs() < 1e-15);
    assert_eq!(sc.z_h_at(30).k_nm_per_rad, 0.05);
    let (mut h, mut a) = (vec![0.0; 21], vec![0.0; 21]);
    sc.fill_previews(35, &mut h, &mut a);
    assert!((h[0] - 0.3).abs() < 1e-15 && (a[0] + 0.3).abs() < 1e-15);
}

#[test]
fn paper_runs_use_exactly_1ms_substeps() {
    for sc in hsc_control::paper_runs() {
        let r = simulate(&sc, &SimOptions::default()).unwrap();
        assert_eq!(r.max_substeps_per_ts, 100, "{}", sc.name);
    }
}

#[test]
fn stiff_impedances_refine_the_substep_instead_of_blowing_up() {
    let mut sc = paper_run("fig3_eps0.1").unwrap();
    sc.set_param("eps", 1000.0).unwrap();
    sc.set_param("ts", 0.02).unwrap();
    sc.set_param("np", 1.0).unwrap();
    sc.set_param("steps", 30.0).unwrap();
    sc.k_h = hsc_control::scenario::Profile::constant(0.0);
    let r = simulate(&sc, &SimOptions::default()).unwrap();
    assert!(r.max_substeps_per_ts > r.substeps_per_ts);
    assert!(
        r.samples
            .iter()
            .all(|s| s.theta_s_rad.is_finite() && s.omega_s_rad_s.is_finite())
    );
}
