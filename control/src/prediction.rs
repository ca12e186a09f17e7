//! The paper's prediction form (spec §6, paper eqs. 10–15), kept as an independent check.
//!
//! With Z_A(k+n) = a~^n Z_A(k) + Σ_{i=1..n} a~^(n-i) b~ Gamma(k+i), the stacked horizon is
//! F Z_A(k) + G Gamma, and the predicted automation torques are Theta_bar (F Z_A(k) + G Gamma).
//! The controller itself works in Z coordinates (Gamma is free, so every Z is reachable); these
//! matrices are for analysis and for pinning the equivalence with the paper's Phi/Psi/Omega
//! recursion. They allocate and are not used on the 1 kHz path.

use nalgebra::{DMatrix, DVector};

use crate::regressor::Regressor;
use crate::{Impedance, ImpedanceDynamics};

/// F (2Np×2): block n is a~^n I.
pub fn f_matrix(d: &ImpedanceDynamics, np: usize) -> DMatrix<f64> {
    DMatrix::from_fn(2 * np, 2, |r, c| {
        if r % 2 == c {
            d.a_tilde.powi((r / 2 + 1) as i32)
        } else {
            0.0
        }
    })
}

/// G (2Np×2Np): block lower-triangular, block (n, i) = a~^(n-i) b~ I for i ≤ n.
pub fn g_matrix(d: &ImpedanceDynamics, np: usize) -> DMatrix<f64> {
    DMatrix::from_fn(2 * np, 2 * np, |r, c| {
        let (n, i) = (r / 2, c / 2);
        if r % 2 == c % 2 && i <= n {
            d.a_tilde.powi((n - i) as i32) * d.b_tilde
        } else {
            0.0
        }
    })
}

/// Theta_bar (Np×2Np): block-diagonal, row n holds Theta_A(k+n) in columns (2n-2, 2n-1).
pub fn theta_bar(regressors: &[Regressor]) -> DMatrix<f64> {
    let np = regressors.len();
    let mut m = DMatrix::zeros(np, 2 * np);
    for (n, g) in regressors.iter().enumerate() {
        m[(n, 2 * n)] = g.rate_rad_s;
        m[(n, 2 * n + 1)] = g.angle_rad;
    }
    m
}

/// Stack Gamma(k+1..=k+Np) as [Gamma_B(k+1), Gamma_K(k+1), …].
pub fn stack(gammas: &[Impedance]) -> DVector<f64> {
    DVector::from_iterator(
        2 * gammas.len(),
        gammas
            .iter()
            .flat_map(|g| [g.b_nms_per_rad, g.k_nm_per_rad]),
    )
}

/// The paper's row vectors acting on [th(j); th(j-1)]: for an impedance-like Z,
/// [B/Ts + K, -B/Ts]. Phi(k) is this for a~ Z(k-1), Psi(k) for b~ Gamma(k).
pub fn omega_row(z: Impedance, ts_s: f64) -> [f64; 2] {
    [
        z.b_nms_per_rad / ts_s + z.k_nm_per_rad,
        -z.b_nms_per_rad / ts_s,
    ]
}

/// Predicted torques Z_A(k+n)·Theta_A(k+n), n = 1..Np, by the paper's recursion
/// Omega_n = a~^n Delta(k) + a~^(n-1) Psi(k+1) + … + Psi(k+n), Delta(k) = Phi(k) + Psi(k),
/// applied to the index-corrected [th_A(k+n); th_A(k+n-1)] (the paper prints [th(k); th(k-1)]).
///
/// `z_prev` is Z_A(k-1), `gamma_k` is Gamma(k), `gammas` is Gamma(k+1..=k+Np) and `th_a` holds
/// the automation intent at samples k..=k+Np.
pub fn paper_recursion_torques(
    d: &ImpedanceDynamics,
    ts_s: f64,
    z_prev: Impedance,
    gamma_k: Impedance,
    gammas: &[Impedance],
    th_a: &[f64],
) -> Vec<f64> {
    let scale = |z: Impedance, s: f64| Impedance::new(z.b_nms_per_rad * s, z.k_nm_per_rad * s);
    let phi = omega_row(scale(z_prev, d.a_tilde), ts_s);
    let psi_k = omega_row(scale(gamma_k, d.b_tilde), ts_s);
    let mut omega = [phi[0] + psi_k[0], phi[1] + psi_k[1]];
    gammas
        .iter()
        .enumerate()
        .map(|(i, g)| {
            let psi = omega_row(scale(*g, d.b_tilde), ts_s);
            omega = [d.a_tilde * omega[0] + psi[0], d.a_tilde * omega[1] + psi[1]];
            let n = i + 1;
            omega[0] * th_a[n] + omega[1] * th_a[n - 1]
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn matrix_form_equals_paper_recursion_on_random_data() {
        let mut rng = ChaCha8Rng::seed_from_u64(3);
        for trial in 0..200 {
            let np = 1 + trial % 25;
            let ts = rng.random_range(0.01..0.2);
            let d =
                ImpedanceDynamics::new(ts, rng.random_range(-2.0..2.0), rng.random_range(0.2..2.0))
                    .unwrap();
            let mut imp =
                || Impedance::new(rng.random_range(-1.0..1.0), rng.random_range(-1.0..1.0));
            let z_prev = imp();
            let gamma_k = imp();
            let gammas: Vec<Impedance> = (0..np).map(|_| imp()).collect();
            let th: Vec<f64> = (0..=np).map(|_| rng.random_range(-0.5..0.5)).collect();
            let z_k = d.advance(z_prev, gamma_k);
            let regs: Vec<Regressor> = (1..=np)
                .map(|n| Regressor::from_samples(th[n - 1], th[n], ts))
                .collect();
            let z0 = DVector::from_row_slice(&[z_k.b_nms_per_rad, z_k.k_nm_per_rad]);
            let horizon = f_matrix(&d, np) * z0 + g_matrix(&d, np) * stack(&gammas);
            let matrix = theta_bar(&regs) * &horizon;
            let paper = paper_recursion_torques(&d, ts, z_prev, gamma_k, &gammas, &th);
            for n in 0..np {
                let err = (matrix[n] - paper[n]).abs();
                assert!(
                    err <= 1e-12 * (1.0 + paper[n].abs()),
                    "trial {trial} n {n}: {err:e}"
                );
            }
            // The stacked horizon must also equal stepping the dynamics one block at a time.
            let mut z = z_k;
            for (n, g) in gammas.iter().enumerate() {
                z = d.advance(z, *g);
                assert!(
                    (horizon[2 * n] - z.b_nms_per_rad).abs()
                        <= 1e-12 * (1.0 + z.b_nms_per_rad.abs())
                );
                assert!(
                    (horizon[2 * n + 1] - z.k_nm_per_rad).abs()
                        <= 1e-12 * (1.0 + z.k_nm_per_rad.abs())
                );
            }
        }
    }

    #[test]
    fn paper_unindexed_regressor_is_not_equivalent() {
        // Pin the index correction: using [th(k); th(k-1)] at every n (as printed) disagrees.
        let d = ImpedanceDynamics::new(0.1, 1.0, 1.0).unwrap();
        let th: Vec<f64> = (0..=5).map(|j| (j as f64 * 0.3).sin()).collect();
        let gammas = vec![Impedance::new(0.1, 0.2); 5];
        let paper = paper_recursion_torques(
            &d,
            0.1,
            Impedance::new(0.0, 1.0),
            Impedance::default(),
            &gammas,
            &th,
        );
        let z_k = d.advance(Impedance::new(0.0, 1.0), Impedance::default());
        let mut z = z_k;
        z = d.advance(z, gammas[0]);
        z = d.advance(z, gammas[1]);
        let printed = Regressor::from_samples(th[0], th[1], 0.1).torque_nm(&z);
        assert!((paper[1] - printed).abs() > 1e-3);
    }
}
