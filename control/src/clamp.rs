//! The `clamp` solver (spec §4 steps 4–6): hinge active set over stacked least squares, then the
//! paper's "modified least squares" clamp z = max(z, 0).
//!
//! M z = y is never formed: every D and S row touches a single 2-column block and the R rows are
//! fixed, so MᵀM (block-tridiagonal, lower bandwidth 3) and Mᵀy are accumulated directly into
//! preallocated storage and solved with an in-place banded Cholesky. `stacked_system` builds the
//! literal M and y for tests that cross-check this against a dense QR.

use nalgebra::{DMatrix, DVector};

use crate::horizon::Horizon;
use crate::linalg::{
    NotPositiveDefinite, cholesky_banded_in_place, cholesky_banded_solve_in_place,
};

/// Tolerance of the active-set test x_n < eps - 1e-12 (spec §4 step 5).
pub(crate) const ACTIVE_TOL: f64 = 1e-12;
/// Lower bandwidth of MᵀM: block n (columns 2n-2, 2n-1) couples to block n+1 (up to 2n+1).
const BANDWIDTH: usize = 3;

/// What one clamp solve produced (z itself stays in the solver's buffer).
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct ClampReport {
    pub active_set_size: usize,
    pub iterations: usize,
    /// First block before the clamp.
    pub unconstrained_first: [f64; 2],
    /// The active set settled (A' = A) before the iteration cap.
    pub converged: bool,
}

#[derive(Debug, Clone)]
pub(crate) struct ClampSolver {
    normal: DMatrix<f64>,
    /// Holds Mᵀy, then the solution z after the solve, then the clamped z.
    pub z: DVector<f64>,
    active: Vec<bool>,
    max_iterations: usize,
}

impl ClampSolver {
    pub fn new(np: usize, max_iterations: usize) -> Self {
        Self {
            normal: DMatrix::zeros(2 * np, 2 * np),
            z: DVector::zeros(2 * np),
            active: vec![false; np],
            max_iterations,
        }
    }

    /// Least squares with the current active set; result in `self.z`.
    fn solve_with_active_set(&mut self, hz: &Horizon) -> Result<(), NotPositiveDefinite> {
        let np = hz.np;
        let nv = 2 * np;
        let lam = hz.lambda;
        let (a, b) = (&mut self.normal, &mut self.z);
        // Only the band of the lower triangle is read by the factorisation; clear exactly that.
        for j in 0..nv {
            for i in j..(j + BANDWIDTH + 1).min(nv) {
                a[(i, j)] = 0.0;
            }
            b[j] = 0.0;
        }
        // R rows: λ RᵀR has 2λI on every diagonal block but the last (λI), -λI between
        // neighbours; Rᵀy puts λ Z_A(k) on block 1.
        for n in 0..np {
            let d = if n + 1 < np { 2.0 * lam } else { lam };
            a[(2 * n, 2 * n)] += d;
            a[(2 * n + 1, 2 * n + 1)] += d;
            if n + 1 < np {
                a[(2 * n + 2, 2 * n)] -= lam;
                a[(2 * n + 3, 2 * n + 1)] -= lam;
            }
        }
        b[0] += lam * hz.z0.b_nms_per_rad;
        b[1] += lam * hz.z0.k_nm_per_rad;
        // D rows (g_n, rhs h_n) and S rows (s_n g_n, rhs eps - s_n h_n); s_n² = 1.
        for n in 0..np {
            let g = hz.g[n];
            let (g0, g1) = (g.rate_rad_s, g.angle_rad);
            let weight = if self.active[n] { 2.0 } else { 1.0 };
            let mut rhs = hz.h[n];
            if self.active[n] {
                rhs += hz.s[n] * (hz.eps_nm - hz.s[n] * hz.h[n]);
            }
            let c = 2 * n;
            a[(c, c)] += weight * g0 * g0;
            a[(c + 1, c)] += weight * g1 * g0;
            a[(c + 1, c + 1)] += weight * g1 * g1;
            b[c] += g0 * rhs;
            b[c + 1] += g1 * rhs;
        }
        cholesky_banded_in_place(a, nv, BANDWIDTH)?;
        cholesky_banded_solve_in_place(a, nv, BANDWIDTH, b);
        Ok(())
    }

    /// Spec §4 steps 5–6. Leaves the clamped horizon in `self.z`.
    pub fn solve(&mut self, hz: &Horizon) -> Result<ClampReport, NotPositiveDefinite> {
        self.active.iter_mut().for_each(|a| *a = false);
        let mut iterations = 0;
        let converged = loop {
            self.solve_with_active_set(hz)?;
            iterations += 1;
            let mut changed = false;
            for n in 1..=hz.np {
                let now = hz.floor_margin(&self.z, n) < hz.eps_nm - ACTIVE_TOL;
                changed |= now != self.active[n - 1];
            }
            if !changed || iterations >= self.max_iterations {
                break !changed;
            }
            for n in 1..=hz.np {
                self.active[n - 1] = hz.floor_margin(&self.z, n) < hz.eps_nm - ACTIVE_TOL;
            }
        };
        let report = ClampReport {
            active_set_size: self.active.iter().filter(|a| **a).count(),
            iterations,
            unconstrained_first: [self.z[0], self.z[1]],
            converged,
        };
        self.z.iter_mut().for_each(|v| *v = v.max(0.0));
        Ok(report)
    }
}

/// The literal stacked system of spec §4 step 4 for a given active set (rows D, then S in
/// increasing n, then R). Allocates: for tests and diagnostics, not for the 1 kHz path.
pub fn stacked_system(
    h: &[f64],
    s: &[f64],
    g: &[[f64; 2]],
    z0: [f64; 2],
    eps_nm: f64,
    lambda: f64,
    active: &[bool],
) -> (DMatrix<f64>, DVector<f64>) {
    let np = h.len();
    let n_s = active.iter().filter(|a| **a).count();
    let rows = np + n_s + 2 * np;
    let mut m = DMatrix::zeros(rows, 2 * np);
    let mut y = DVector::zeros(rows);
    for n in 0..np {
        m[(n, 2 * n)] = g[n][0];
        m[(n, 2 * n + 1)] = g[n][1];
        y[n] = h[n];
    }
    let mut r = np;
    for n in (0..np).filter(|n| active[*n]) {
        m[(r, 2 * n)] = s[n] * g[n][0];
        m[(r, 2 * n + 1)] = s[n] * g[n][1];
        y[r] = eps_nm - s[n] * h[n];
        r += 1;
    }
    let sl = lambda.sqrt();
    for n in 0..np {
        for c in 0..2 {
            m[(r + 2 * n + c, 2 * n + c)] = sl;
            if n > 0 {
                m[(r + 2 * n + c, 2 * n - 2 + c)] = -sl;
            }
        }
    }
    y[r] = sl * z0[0];
    y[r + 1] = sl * z0[1];
    (m, y)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Impedance;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    #[test]
    fn normal_equations_match_dense_qr_of_the_stacked_system() {
        let mut rng = ChaCha8Rng::seed_from_u64(5);
        for trial in 0..100 {
            let np = 1 + trial % 20;
            let mut hz = Horizon::new(np, rng.random_range(0.0..0.3), 1e-6);
            let th: Vec<f64> = (0..=np).map(|_| rng.random_range(-0.4..0.4)).collect();
            let ta: Vec<f64> = th
                .iter()
                .map(|v| -v + rng.random_range(-0.1..0.1))
                .collect();
            let zh = Impedance::new(0.01, rng.random_range(0.0..1.0));
            hz.fill(0.1, Impedance::new(0.01, 1.0), zh, &th, &ta);
            let mut solver = ClampSolver::new(np, 20);
            for n in 0..np {
                solver.active[n] = rng.random_bool(0.5);
            }
            solver.solve_with_active_set(&hz).unwrap();
            let g: Vec<[f64; 2]> = hz.g.iter().map(|r| [r.rate_rad_s, r.angle_rad]).collect();
            let (m, y) = stacked_system(
                &hz.h,
                &hz.s,
                &g,
                [0.01, 1.0],
                hz.eps_nm,
                1e-6,
                &solver.active,
            );
            let qr = m.clone().qr();
            let qty = qr.q().transpose() * &y;
            let z_qr = qr.r().solve_upper_triangular(&qty).unwrap();
            let scale = 1.0 + z_qr.amax();
            let e1 = (&solver.z - &z_qr).amax();
            // Random regressors are harsher than the paper's (cond(MᵀM) up to ~1e8 with
            // lambda = 1e-6), so allow 1e-8 here; the paper's data is held to 1e-10 below.
            assert!(e1 < 1e-8 * scale, "trial {trial}: cholesky vs qr {e1:e}");
        }
    }

    #[test]
    fn paper_data_agrees_to_1e10() {
        let np = 20;
        for (k, c) in [(0usize, 1.0), (100, -1.0), (37, -1.0), (250, 1.0)] {
            let th: Vec<f64> = (k..=k + np)
                .map(|j| 0.3 * (j as f64 * 0.1 * std::f64::consts::TAU / 14.0).sin())
                .collect();
            let ta: Vec<f64> = th.iter().map(|v| c * v).collect();
            let mut hz = Horizon::new(np, 0.1, 1e-6);
            hz.fill(
                0.1,
                Impedance::new(0.01, 1.0),
                Impedance::new(0.01, 0.05),
                &th,
                &ta,
            );
            let mut solver = ClampSolver::new(np, 20);
            solver
                .active
                .iter_mut()
                .enumerate()
                .for_each(|(n, a)| *a = n % 3 == 0);
            solver.solve_with_active_set(&hz).unwrap();
            let g: Vec<[f64; 2]> = hz.g.iter().map(|r| [r.rate_rad_s, r.angle_rad]).collect();
            let (m, y) = stacked_system(&hz.h, &hz.s, &g, [0.01, 1.0], 0.1, 1e-6, &solver.active);
            let z_svd = m.svd(true, true).solve(&y, 1e-15).unwrap();
            let e = (&solver.z - &z_svd).amax();
            assert!(e < 1e-10, "k {k}: {e:e}");
        }
    }

    #[test]
    fn active_set_reaches_a_fixed_point() {
        // After solve, recomputing A from the unclamped solution reproduces A (converged case).
        let np = 20;
        let mut hz = Horizon::new(np, 0.1, 1e-6);
        let th: Vec<f64> = (100..=120)
            .map(|j| 0.3 * (j as f64 * 0.1 * std::f64::consts::TAU / 14.0).sin())
            .collect();
        let ta: Vec<f64> = th.iter().map(|v| -v).collect();
        hz.fill(
            0.1,
            Impedance::new(0.0, 0.0),
            Impedance::new(0.01, 0.05),
            &th,
            &ta,
        );
        let mut s = ClampSolver::new(np, 20);
        let r = s.solve(&hz).unwrap();
        assert!(r.converged);
        let active = s.active.clone();
        s.solve_with_active_set(&hz).unwrap();
        for n in 1..=np {
            assert_eq!(
                hz.floor_margin(&s.z, n) < hz.eps_nm - ACTIVE_TOL,
                active[n - 1]
            );
        }
    }
}
