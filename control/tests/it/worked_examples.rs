//! Spec §6 worked examples, to their stated tolerance.
#![allow(clippy::unwrap_used, clippy::expect_used)] // test helpers may panic

use hsc_control::{Controller, ControllerConfig, Impedance};

fn th_h(t: f64) -> f64 {
    0.3 * (2.0 * std::f64::consts::PI * t / 14.0).sin()
}

fn previews(k: usize, c: f64) -> (Vec<f64>, Vec<f64>) {
    let h: Vec<f64> = (k..=k + 20).map(|j| th_h(j as f64 * 0.1)).collect();
    let a = h.iter().map(|v| c * v).collect();
    (h, a)
}

#[test]
fn k0_cooperative_first_step() {
    let mut ctl = Controller::new(ControllerConfig::default()).unwrap();
    let (h, a) = previews(0, 1.0);
    let z = Impedance::new(0.01, 1.0);
    let out = ctl.step(z, z, &h, &a).unwrap();
    eprintln!("{out:?}");
    assert!(
        (out.z_a_next.b_nms_per_rad - 0.270875).abs() < 1e-5,
        "{:?}",
        out.z_a_next
    );
    assert!(
        (out.z_a_next.k_nm_per_rad - 1.006011).abs() < 1e-5,
        "{:?}",
        out.z_a_next
    );
    assert!(out.converged);
}

#[test]
fn k100_non_cooperative_everything_active_and_clamped() {
    let mut ctl = Controller::new(ControllerConfig::default()).unwrap();
    let (h, a) = previews(100, -1.0);
    let out = ctl
        .step(Impedance::new(0.0, 0.0), Impedance::new(0.01, 0.05), &h, &a)
        .unwrap();
    eprintln!("{out:?}");
    let u = out.unconstrained_first_block;
    assert!((u.b_nms_per_rad - -0.014297).abs() < 1e-5, "{u:?}");
    assert!((u.k_nm_per_rad - -0.168080).abs() < 1e-5, "{u:?}");
    assert_eq!(out.z_a_next, Impedance::new(0.0, 0.0));
    assert_eq!(out.active_set_size, 20);
}

/// Spec alternative (README): with a passive human (Z_H = 0) the spec's s_n = +1 asks for +eps
/// even where the automation's intent is negative, which the clamped impedance cannot give; the
/// `HumanElseAutomation` rule lets the floor act along the automation's own intent.
#[test]
fn sign_rule_alternative_for_a_passive_human() {
    use hsc_control::SignRule;
    let h: Vec<f64> = (0..=20).map(|j| 0.3 * (j as f64 * 0.1).sin()).collect();
    let a: Vec<f64> = h.iter().map(|v| -v - 0.05).collect();
    let z_a = Impedance::new(0.01, 1.0);
    let spec = Controller::new(ControllerConfig::default())
        .unwrap()
        .step(z_a, Impedance::default(), &h, &a)
        .unwrap();
    let alt = Controller::new(ControllerConfig {
        sign_rule: SignRule::HumanElseAutomation,
        ..ControllerConfig::default()
    })
    .unwrap()
    .step(z_a, Impedance::default(), &h, &a)
    .unwrap();
    // Spec: the floor points against this automation's intent, so it stays largely unmet.
    // Alternative: the floor works along the automation's intent (traded only against the
    // disagreement term, which asks for zero torque from a passive human).
    assert!(spec.cost.safety_floor > 0.1, "{:?}", spec.cost);
    assert!(
        alt.cost.safety_floor < 0.1 * spec.cost.safety_floor,
        "{:?}",
        alt.cost
    );
    assert!(alt.z_a_next.k_nm_per_rad > spec.z_a_next.k_nm_per_rad);
}
