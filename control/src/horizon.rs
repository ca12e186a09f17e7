//! The per-step horizon data (spec §4 step 1) and the true objective J evaluated on a horizon.
//!
//! Both solvers read the same `Horizon`, so the costs they report are comparable term by term.

use nalgebra::DVector;
use serde::Serialize;

use crate::Impedance;
use crate::regressor::Regressor;

/// The objective's three terms at one horizon vector z, and their sum.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct CostTerms {
    /// Σ (tau_n - h_n)²
    pub disagreement: f64,
    /// Σ max(0, eps - s_n (h_n + tau_n))²
    pub safety_floor: f64,
    /// lambda Σ ||z_n - z_{n-1}||²
    pub tie_break: f64,
    /// The sum of the three: J.
    pub total: f64,
}

/// Horizon quantities for n = 1..Np (stored at index n-1), preallocated once.
#[derive(Debug, Clone)]
pub(crate) struct Horizon {
    pub np: usize,
    pub eps_nm: f64,
    pub lambda: f64,
    /// Human intent torque h_n = Theta_H(k+n) · Z_H(k).
    pub h: Vec<f64>,
    /// s_n = +1 if h_n >= 0 else -1.
    pub s: Vec<f64>,
    /// Automation regressor g_n = Theta_A(k+n).
    pub g: Vec<Regressor>,
    /// z_0 = Z_A(k).
    pub z0: Impedance,
    pub sign_rule: SignRule,
}

/// How s_n (the direction the safety floor measures torque in) is chosen.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, serde::Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum SignRule {
    /// The spec: s_n = +1 if h_n >= 0 else -1. A human torque of exactly 0 (K_H = B_H = 0, or
    /// a motionless intent at 0) counts as positive, so the floor demands +eps in an arbitrary
    /// direction.
    #[default]
    HumanTorque,
    /// As the spec while h_n != 0; at h_n = 0 use the sign of the automation's own torque with
    /// its current impedance, g_n · Z_A(k) (then +1 if that is 0 too): a passive human lets the
    /// floor work along the automation's intent.
    HumanElseAutomation,
}

impl Horizon {
    pub fn new(np: usize, eps_nm: f64, lambda: f64) -> Self {
        Self {
            np,
            eps_nm,
            lambda,
            h: vec![0.0; np],
            s: vec![1.0; np],
            g: vec![Regressor::default(); np],
            z0: Impedance::default(),
            sign_rule: SignRule::HumanTorque,
        }
    }

    /// Fill from previews at samples k..=k+Np (index 0 = sample k).
    pub fn fill(&mut self, ts_s: f64, z_a: Impedance, z_h: Impedance, th_h: &[f64], th_a: &[f64]) {
        self.z0 = z_a;
        for n in 1..=self.np {
            let h = Regressor::from_samples(th_h[n - 1], th_h[n], ts_s).torque_nm(&z_h);
            self.h[n - 1] = h;
            let g = Regressor::from_samples(th_a[n - 1], th_a[n], ts_s);
            let direction = match self.sign_rule {
                SignRule::HumanElseAutomation if h == 0.0 => g.torque_nm(&z_a),
                _ => h,
            };
            self.s[n - 1] = if direction >= 0.0 { 1.0 } else { -1.0 };
            self.g[n - 1] = g;
        }
    }

    /// Automation torque tau_n = g_n · z_n for a horizon vector z = [B_1, K_1, …].
    pub fn tau(&self, z: &DVector<f64>, n: usize) -> f64 {
        let g = &self.g[n - 1];
        g.rate_rad_s * z[2 * n - 2] + g.angle_rad * z[2 * n - 1]
    }

    /// x_n = s_n (h_n + tau_n): the total torque measured along the human's direction.
    pub fn floor_margin(&self, z: &DVector<f64>, n: usize) -> f64 {
        self.s[n - 1] * (self.h[n - 1] + self.tau(z, n))
    }

    /// The true objective J(z) of spec §4 step 3 (one-sided floor, not the active-set surrogate).
    pub fn cost(&self, z: &DVector<f64>) -> CostTerms {
        let mut c = CostTerms::default();
        let (mut prev_b, mut prev_k) = (self.z0.b_nms_per_rad, self.z0.k_nm_per_rad);
        for n in 1..=self.np {
            let tau = self.tau(z, n);
            c.disagreement += (tau - self.h[n - 1]).powi(2);
            c.safety_floor += (self.eps_nm - self.floor_margin(z, n)).max(0.0).powi(2);
            let (b, k) = (z[2 * n - 2], z[2 * n - 1]);
            c.tie_break += (b - prev_b).powi(2) + (k - prev_k).powi(2);
            (prev_b, prev_k) = (b, k);
        }
        c.tie_break *= self.lambda;
        c.total = c.disagreement + c.safety_floor + c.tie_break;
        c
    }
}
