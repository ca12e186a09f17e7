//! Property tests: for random inputs, including zero and near-zero regressors, huge and tiny
//! eps and K_H = 0, every output is finite and every impedance non-negative (and within Z_max
//! for `bounded`).
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers may panic

use hsc_control::{Controller, ControllerConfig, Impedance, Solver};
use proptest::prelude::*;

fn eps_strategy() -> impl Strategy<Value = f64> {
    prop_oneof![
        Just(0.0),
        Just(1e-300),
        1e-15..1e-9f64,
        0.0..1.0f64,
        1e3..1e6f64,
    ]
}

/// Intent previews: random, all zero, near zero, constant (zero rate), or tiny wiggles.
fn preview_strategy(len: usize) -> impl Strategy<Value = Vec<f64>> {
    prop_oneof![
        prop::collection::vec(-1.0..1.0f64, len),
        Just(vec![0.0; len]),
        prop::collection::vec(-1e-12..1e-12f64, len),
        (-1.0..1.0f64).prop_map(move |c| vec![c; len]),
        prop::collection::vec(prop_oneof![Just(0.0), -1e-300..1e-300f64], len),
    ]
}

fn impedance_strategy() -> impl Strategy<Value = Impedance> {
    let entry = prop_oneof![Just(0.0), 1e-12..1e-6f64, 0.0..10.0f64];
    (entry.clone(), entry).prop_map(|(b, k)| Impedance::new(b, k))
}

fn case() -> impl Strategy<Value = (usize, f64, f64, Impedance, Impedance, Vec<f64>, Vec<f64>)> {
    (1usize..25, 0.01..0.2f64, eps_strategy()).prop_flat_map(|(np, ts, eps)| {
        (
            Just(np),
            Just(ts),
            Just(eps),
            impedance_strategy(),
            // K_H = 0 and B_H = 0 are in the impedance strategy.
            impedance_strategy(),
            preview_strategy(np + 1),
            preview_strategy(np + 1),
        )
    })
}

fn check(z: Impedance, upper: Option<Impedance>) -> Result<(), TestCaseError> {
    prop_assert!(z.is_finite(), "{z:?}");
    prop_assert!(z.b_nms_per_rad >= 0.0 && z.k_nm_per_rad >= 0.0, "{z:?}");
    if let Some(u) = upper {
        prop_assert!(z.b_nms_per_rad <= u.b_nms_per_rad && z.k_nm_per_rad <= u.k_nm_per_rad);
    }
    Ok(())
}

proptest! {
    #![proptest_config(crate::common::persist_beside_module(ProptestConfig {
        cases: 400,
        ..ProptestConfig::default()
    }))]

    #[test]
    fn clamp_outputs_finite_and_non_negative((np, ts, eps, z_a, z_h, th_h, th_a) in case()) {
        let cfg = ControllerConfig { np, ts_s: ts, eps_nm: eps, ..ControllerConfig::default() };
        let mut ctl = Controller::new(cfg).unwrap();
        let out = ctl.step(z_a, z_h, &th_h, &th_a).unwrap();
        check(out.z_a_next, None)?;
        prop_assert!(out.gamma.is_finite());
        prop_assert!(out.unconstrained_first_block.is_finite());
        let c = out.cost;
        for v in [c.disagreement, c.safety_floor, c.tie_break, c.total] {
            prop_assert!(v.is_finite() && v >= 0.0, "{c:?}");
        }
        prop_assert!(out.active_set_size <= np && out.iterations >= 1 && out.iterations <= 20);
    }

    #[test]
    fn bounded_outputs_finite_within_box((np, ts, eps, z_a, z_h, th_h, th_a) in case()) {
        let z_max = Impedance::new(3.0, 8.0);
        let cfg = ControllerConfig {
            np, ts_s: ts, eps_nm: eps, solver: Solver::Bounded, z_max: Some(z_max),
            compare_solvers: true, ..ControllerConfig::default()
        };
        let mut ctl = Controller::new(cfg).unwrap();
        let out = ctl.step(z_a, z_h, &th_h, &th_a).unwrap();
        check(out.z_a_next, Some(z_max))?;
        prop_assert!(out.converged);
        prop_assert!(out.cost.total.is_finite() && out.cost.total >= 0.0);
        let alt = out.alt_solver_cost.unwrap();
        prop_assert!(alt.is_finite());
        check(out.alt_z_a_next.unwrap(), None)?;
    }
}

proptest! {
    #![proptest_config(crate::common::persist_beside_module(ProptestConfig {
        cases: 40,
        ..ProptestConfig::default()
    }))]

    /// Whole short runs: random eps, c, K_H (including 0), Ts and Np stay finite, Z_A >= 0.
    #[test]
    fn short_simulations_stay_finite(
        eps in eps_strategy(),
        c in prop_oneof![Just(1.0), Just(-1.0), -2.0..2.0f64],
        k_h in prop_oneof![Just(0.0), 0.0..2.0f64],
        ts in 0.02..0.2f64,
        np in 1.0..25.0f64,
    ) {
        let mut sc = hsc_control::paper_run("fig4").unwrap();
        sc.set_param("steps", 30.0).unwrap();
        sc.set_param("eps", eps).unwrap();
        sc.set_param("c", c).unwrap();
        sc.set_param("ts", ts).unwrap();
        sc.set_param("np", np.floor()).unwrap();
        sc.k_h = hsc_control::scenario::Profile::constant(k_h);
        let r = match hsc_control::simulate(&sc, &hsc_control::SimOptions::default()) {
            Ok(r) => r,
            // Huge eps with tiny regressors can ask for impedances no explicit integrator can
            // carry; that must be a clear error, never NaN.
            Err(hsc_control::SimError::TooStiff { .. }) if eps > 1.0 => return Ok(()),
            Err(e) => return Err(TestCaseError::fail(e.to_string())),
        };
        for s in &r.samples {
            check(Impedance::new(s.b_a, s.k_a), None)?;
            for v in [s.theta_s_rad, s.omega_s_rad_s, s.tau_h_nm, s.tau_a_nm, s.d_nm, s.gamma_b, s.gamma_k, s.tau_h_int_nm, s.tau_a_int_nm] {
                prop_assert!(v.is_finite(), "{s:?}");
            }
        }
    }
}
