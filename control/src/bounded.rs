//! The `bounded` solver: the same objective J with 0 ≤ Z_A(k+n) ≤ Z_max, solved exactly.
//!
//! The hinge max(0, eps - x_n)² equals min over t_n ≥ 0 of (x_n - eps - t_n)², so adding one
//! non-negative slack per horizon step turns J into a plain bounded-variable least squares in
//! x = [B_1, K_1, t_1, B_2, K_2, t_2, …] (3Np unknowns, interleaved so that MᵀM keeps lower
//! bandwidth 3). It is solved by a primal active-set method for the strictly convex box QP
//! min ½xᵀHx - fᵀx: fix the variables of a working set at their bounds, solve for the rest,
//! step back to the box if the solution leaves it, release the bound with the most negative
//! multiplier otherwise. The method terminates finitely at the exact optimum (KKT checked in the
//! tests); every matrix is preallocated.

use nalgebra::{DMatrix, DVector};

use crate::Impedance;
use crate::horizon::Horizon;
use crate::linalg::{
    NotPositiveDefinite, cholesky_banded_in_place, cholesky_banded_solve_in_place,
};

const BANDWIDTH: usize = 3;

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
enum Bound {
    Free,
    Lower,
    Upper,
}

#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct BoundedReport {
    /// Variables (impedances and slacks) held at a bound at the optimum.
    pub active_bounds: usize,
    pub iterations: usize,
    pub converged: bool,
}

#[derive(Debug, Clone)]
pub(crate) struct BoundedSolver {
    np: usize,
    /// Lower band of H = MᵀM (unfactored).
    h: DMatrix<f64>,
    f: DVector<f64>,
    /// Reduced system and its factor.
    work: DMatrix<f64>,
    p: DVector<f64>,
    x: DVector<f64>,
    upper: DVector<f64>,
    state: Vec<Bound>,
    /// The horizon impedances of the optimum, in the clamp layout [B_1, K_1, …].
    pub z: DVector<f64>,
    max_iterations: usize,
}

impl BoundedSolver {
    pub fn new(np: usize, z_max: Impedance, max_iterations: usize) -> Self {
        let nv = 3 * np;
        let upper = DVector::from_fn(nv, |i, _| match i % 3 {
            0 => z_max.b_nms_per_rad,
            1 => z_max.k_nm_per_rad,
            _ => f64::INFINITY,
        });
        Self {
            np,
            h: DMatrix::zeros(nv, nv),
            f: DVector::zeros(nv),
            work: DMatrix::zeros(nv, nv),
            p: DVector::zeros(nv),
            x: DVector::zeros(nv),
            upper,
            state: vec![Bound::Free; nv],
            z: DVector::zeros(2 * np),
            max_iterations,
        }
    }

    fn h_at(&self, i: usize, j: usize) -> f64 {
        let (r, c) = if i >= j { (i, j) } else { (j, i) };
        if r - c > BANDWIDTH {
            0.0
        } else {
            self.h[(r, c)]
        }
    }

    fn band(&self, i: usize) -> std::ops::Range<usize> {
        i.saturating_sub(BANDWIDTH)..(i + BANDWIDTH + 1).min(3 * self.np)
    }

    fn build_normal_equations(&mut self, hz: &Horizon) {
        let (np, lam) = (self.np, hz.lambda);
        let nv = 3 * np;
        for j in 0..nv {
            for i in j..(j + BANDWIDTH + 1).min(nv) {
                self.h[(i, j)] = 0.0;
            }
            self.f[j] = 0.0;
        }
        for n in 0..np {
            let (b, k, t) = (3 * n, 3 * n + 1, 3 * n + 2);
            let g = hz.g[n];
            let (g0, g1, s) = (g.rate_rad_s, g.angle_rad, hz.s[n]);
            let d = if n + 1 < np { 2.0 * lam } else { lam };
            // D row and S row both contribute g gᵀ on the impedance block (s² = 1).
            self.h[(b, b)] += 2.0 * g0 * g0 + d;
            self.h[(k, b)] += 2.0 * g1 * g0;
            self.h[(k, k)] += 2.0 * g1 * g1 + d;
            // S row: [s g0, s g1, -1].
            self.h[(t, b)] -= s * g0;
            self.h[(t, k)] -= s * g1;
            self.h[(t, t)] += 1.0;
            if n + 1 < np {
                self.h[(b + 3, b)] -= lam;
                self.h[(k + 3, k)] -= lam;
            }
            let y_s = hz.eps_nm - s * hz.h[n];
            self.f[b] += g0 * hz.h[n] + s * g0 * y_s;
            self.f[k] += g1 * hz.h[n] + s * g1 * y_s;
            self.f[t] -= y_s;
        }
        self.f[0] += lam * hz.z0.b_nms_per_rad;
        self.f[1] += lam * hz.z0.k_nm_per_rad;
    }

    fn bound_value(&self, i: usize) -> f64 {
        match self.state[i] {
            Bound::Upper => self.upper[i],
            _ => 0.0,
        }
    }

    /// Solve H_FF p_F = f_F - H_FW x_W with the working set W held at its bounds.
    fn solve_reduced(&mut self) -> Result<(), NotPositiveDefinite> {
        let nv = 3 * self.np;
        for j in 0..nv {
            for i in j..(j + BANDWIDTH + 1).min(nv) {
                let both_free = self.state[i] == Bound::Free && self.state[j] == Bound::Free;
                self.work[(i, j)] = if both_free {
                    self.h[(i, j)]
                } else if i == j {
                    1.0
                } else {
                    0.0
                };
            }
        }
        for i in 0..nv {
            if self.state[i] == Bound::Free {
                let mut r = self.f[i];
                for j in self.band(i) {
                    if self.state[j] != Bound::Free {
                        r -= self.h_at(i, j) * self.x[j];
                    }
                }
                self.p[i] = r;
            } else {
                self.p[i] = self.x[i];
            }
        }
        cholesky_banded_in_place(&mut self.work, nv, BANDWIDTH)?;
        cholesky_banded_solve_in_place(&self.work, nv, BANDWIDTH, &mut self.p);
        Ok(())
    }

    /// Component i of the gradient H x - f.
    fn gradient(&self, i: usize) -> f64 {
        let mut g = -self.f[i];
        for j in self.band(i) {
            g += self.h_at(i, j) * self.x[j];
        }
        g
    }

    /// Solve from a feasible warm start (the clamp solution, clipped to the box).
    pub fn solve(
        &mut self,
        hz: &Horizon,
        warm_z: &DVector<f64>,
    ) -> Result<BoundedReport, NotPositiveDefinite> {
        self.build_normal_equations(hz);
        let np = self.np;
        let nv = 3 * np;
        for n in 0..np {
            for c in 0..2 {
                let i = 3 * n + c;
                self.x[i] = warm_z[2 * n + c].clamp(0.0, self.upper[i]);
            }
            // Best slack for these impedances: t = max(0, x_n - eps).
            let tau = hz.g[n].rate_rad_s * self.x[3 * n] + hz.g[n].angle_rad * self.x[3 * n + 1];
            self.x[3 * n + 2] = (hz.s[n] * (hz.h[n] + tau) - hz.eps_nm).max(0.0);
        }
        for i in 0..nv {
            self.state[i] = if self.x[i] <= 0.0 {
                Bound::Lower
            } else if self.x[i] >= self.upper[i] {
                Bound::Upper
            } else {
                Bound::Free
            };
        }
        let fscale = 1.0 + self.f.amax();
        let mult_tol = 1e-12 * fscale;
        let mut iterations = 0;
        let mut converged = false;
        while iterations < self.max_iterations {
            iterations += 1;
            self.solve_reduced()?;
            // Longest step from x towards p that stays in the box.
            let mut alpha = 1.0;
            let mut blocking = None;
            for i in 0..nv {
                if self.state[i] != Bound::Free {
                    continue;
                }
                let (xi, pi) = (self.x[i], self.p[i]);
                if pi < 0.0 && xi - pi > 0.0 {
                    let a = xi / (xi - pi);
                    if a < alpha {
                        alpha = a;
                        blocking = Some((i, Bound::Lower));
                    }
                } else if pi > self.upper[i] && pi - xi > 0.0 {
                    let a = (self.upper[i] - xi) / (pi - xi);
                    if a < alpha {
                        alpha = a;
                        blocking = Some((i, Bound::Upper));
                    }
                }
            }
            for i in 0..nv {
                if self.state[i] == Bound::Free {
                    let v = self.x[i] + alpha * (self.p[i] - self.x[i]);
                    self.x[i] = v.clamp(0.0, self.upper[i]);
                }
            }
            if let Some((i, b)) = blocking {
                self.state[i] = b;
                self.x[i] = self.bound_value(i);
                continue;
            }
            // Full step taken: x minimises over the free set. Check the fixed multipliers.
            let mut worst: Option<(usize, f64)> = None;
            for i in 0..nv {
                let g = self.gradient(i);
                let violation = match self.state[i] {
                    Bound::Free => 0.0,
                    Bound::Lower => -g,
                    Bound::Upper => g,
                };
                if violation > mult_tol && worst.is_none_or(|(_, w)| violation > w) {
                    worst = Some((i, violation));
                }
            }
            match worst {
                Some((i, _)) => self.state[i] = Bound::Free,
                None => {
                    converged = true;
                    break;
                }
            }
        }
        for n in 0..np {
            self.z[2 * n] = self.x[3 * n];
            self.z[2 * n + 1] = self.x[3 * n + 1];
        }
        Ok(BoundedReport {
            active_bounds: self.state.iter().filter(|s| **s != Bound::Free).count(),
            iterations,
            converged,
        })
    }

    /// Largest violation of the KKT conditions at the current x (0 at an exact optimum),
    /// relative to the scale of f. For tests.
    #[cfg(test)]
    pub fn kkt_violation(&self) -> f64 {
        let scale = 1.0 + self.f.amax();
        let mut worst: f64 = 0.0;
        for i in 0..3 * self.np {
            let g = self.gradient(i) / scale;
            let (x, u) = (self.x[i], self.upper[i]);
            let v = if x <= 0.0 {
                (-g).max(0.0)
            } else if x >= u {
                g.max(0.0)
            } else {
                g.abs()
            };
            worst = worst.max(v).max((-x).max(0.0)).max((x - u).max(0.0));
        }
        worst
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::clamp::ClampSolver;
    use crate::regressor::Regressor;
    use rand::{RngExt, SeedableRng};
    use rand_chacha::ChaCha8Rng;

    fn random_horizon(rng: &mut ChaCha8Rng, np: usize) -> Horizon {
        let mut hz = Horizon::new(np, rng.random_range(0.0..0.5), 1e-6);
        let th: Vec<f64> = (0..=np).map(|_| rng.random_range(-0.4..0.4)).collect();
        let c = if rng.random_bool(0.5) { 1.0 } else { -1.0 };
        let ta: Vec<f64> = th
            .iter()
            .map(|v| c * v + rng.random_range(-0.05..0.05))
            .collect();
        let zh = Impedance::new(rng.random_range(0.0..0.1), rng.random_range(0.0..1.5));
        let za = Impedance::new(rng.random_range(0.0..0.5), rng.random_range(0.0..1.5));
        hz.fill(0.1, za, zh, &th, &ta);
        hz
    }

    #[test]
    fn kkt_holds_and_never_worse_than_feasible_clamp() {
        let mut rng = ChaCha8Rng::seed_from_u64(7);
        let np = 20;
        let z_max = Impedance::new(2.0, 5.0);
        let mut clamp = ClampSolver::new(np, 20);
        let mut b = BoundedSolver::new(np, z_max, 2000);
        for _ in 0..200 {
            let hz = random_horizon(&mut rng, np);
            clamp.solve(&hz).unwrap();
            let r = b.solve(&hz, &clamp.z).unwrap();
            assert!(r.converged, "{r:?}");
            assert!(b.kkt_violation() < 1e-9, "kkt {}", b.kkt_violation());
            // The slack form must report the same J as the hinge form at the optimum.
            let mut t_cost = 0.0;
            for n in 1..=np {
                let x = hz.floor_margin(&b.z, n);
                t_cost += (x - hz.eps_nm - b.x[3 * n - 1]).powi(2);
            }
            let c = hz.cost(&b.z);
            assert!((t_cost - c.safety_floor).abs() < 1e-12 * (1.0 + c.safety_floor));
            // Any point of the box is feasible; the clamp answer clipped to it is one.
            let mut clipped = clamp.z.clone();
            for i in 0..2 * np {
                let u = if i % 2 == 0 {
                    z_max.b_nms_per_rad
                } else {
                    z_max.k_nm_per_rad
                };
                clipped[i] = clipped[i].min(u);
            }
            assert!(c.total <= hz.cost(&clipped).total * (1.0 + 1e-9) + 1e-15);
            for i in 0..2 * np {
                assert!(b.z[i] >= 0.0 && b.z[i] <= if i % 2 == 0 { 2.0 } else { 5.0 });
            }
        }
    }

    #[test]
    fn optimum_beats_random_feasible_points() {
        // Exactness check independent of the KKT code: no random box point does better.
        let mut rng = ChaCha8Rng::seed_from_u64(11);
        let np = 4;
        let mut clamp = ClampSolver::new(np, 20);
        let mut b = BoundedSolver::new(np, Impedance::new(1.0, 2.0), 200);
        for _ in 0..20 {
            let hz = random_horizon(&mut rng, np);
            clamp.solve(&hz).unwrap();
            b.solve(&hz, &clamp.z).unwrap();
            let best = hz.cost(&b.z).total;
            for _ in 0..2000 {
                let mut z = b.z.clone();
                for i in 0..2 * np {
                    let u = if i % 2 == 0 { 1.0 } else { 2.0 };
                    z[i] = (z[i] + rng.random_range(-0.05..0.05)).clamp(0.0, u);
                }
                assert!(hz.cost(&z).total >= best - 1e-12);
            }
        }
    }

    #[test]
    fn zero_regressor_keeps_current_impedance() {
        let np = 5;
        let mut hz = Horizon::new(np, 0.1, 1e-6);
        hz.fill(
            0.1,
            Impedance::new(0.2, 0.7),
            Impedance::new(0.01, 1.0),
            &[0.0; 6],
            &[0.0; 6],
        );
        assert!(hz.g.iter().all(|g| *g == Regressor::default()));
        let mut clamp = ClampSolver::new(np, 20);
        clamp.solve(&hz).unwrap();
        let mut b = BoundedSolver::new(np, Impedance::new(1.0, 1.0), 100);
        b.solve(&hz, &clamp.z).unwrap();
        for n in 0..np {
            assert!((b.z[2 * n] - 0.2).abs() < 1e-9 && (b.z[2 * n + 1] - 0.7).abs() < 1e-9);
        }
    }
}
