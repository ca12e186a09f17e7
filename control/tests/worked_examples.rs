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
