//! Simulated participants: a driver who follows their own path through Z_H.
//!
//! Each participant steers toward the planner's command on their path, seen through their own
//! look-ahead (`preview_s`), scaled by their `gain`, late by their `reaction_delay_s`, and
//! disturbed by motor noise (an Ornstein–Uhlenbeck process: smooth, of standard deviation
//! `noise_rad` and time constant `noise_time_constant_s`); their hands act on the wheel
//! through K_H (a profile along s, e.g. stiffening before an obstacle) and B_H.
//!
//! What a participant steers toward is *not* what the controller is told: the controller's θ_H
//! is the pre-designed path's preview (the planner on the nominal path, no delay, no noise,
//! unit gain), exactly as on the real rig, where the participant's true intent is unknown.
//! The two travel on different channels (HSC_HUMAN_INTENT and the sim-only HSC_SIM_HUMAN).

use crate::path::Path;
use crate::planner::{self, PlannerParams, Road};
use crate::profile::Profile;
use crate::rng::Rng;
use crate::track::Projection;
use crate::vehicle::VehicleState;

/// One participant's parameters.
#[derive(Debug, Clone, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ParticipantParams {
    /// Look-ahead time of their steering, s.
    pub preview_s: f64,
    /// Steering gain on the planner's command (1: as planned; < 1 under-steers).
    pub gain: f64,
    /// Reaction delay, s.
    pub reaction_delay_s: f64,
    /// Motor noise on the hands' target angle: standard deviation, rad.
    pub noise_rad: f64,
    /// Motor noise time constant, s.
    pub noise_time_constant_s: f64,
    /// Stiffness K_H, N·m/rad, where no `k_h_along` knot says otherwise.
    pub k_h_nm_per_rad: f64,
    /// K_H along the track, (s_m, K_H) knots, piecewise linear (empty: constant).
    pub k_h_along: Vec<KhKnot>,
    /// Damping B_H, N·m·s/rad.
    pub b_h_nms_per_rad: f64,
}

/// A K_H knot along the track.
#[derive(Debug, Clone, Copy, PartialEq, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields)]
pub struct KhKnot {
    /// Arc length along the track, m.
    pub s_m: f64,
    /// K_H there, N·m/rad.
    pub k_h_nm_per_rad: f64,
}

impl Default for ParticipantParams {
    fn default() -> Self {
        Self {
            preview_s: 1.0,
            gain: 1.0,
            reaction_delay_s: 0.2,
            noise_rad: 0.005,
            noise_time_constant_s: 0.5,
            // A driver's grip, not the paper's K_H = 1, B_H = 0.01: with the paper's light
            // wheel (J 0.1 kg·m², B_SW 0.01) those leave the wheel ringing at ζ ≈ 0.04 and
            // the vehicle weaving (measured: 60-100 steering reversals/min, lane RMS up to
            // 1.7 m on the curvy example); K_H 2, B_H 0.2 give ζ ≈ 0.3 and lane RMS 0.1-0.45 m.
            k_h_nm_per_rad: 2.0,
            k_h_along: Vec::new(),
            b_h_nms_per_rad: 0.2,
        }
    }
}

/// Why a participant is refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("participant.{key}: {reason}")]
pub struct ParticipantError {
    /// The offending key under `participant.`.
    pub key: &'static str,
    /// What is wrong with its value.
    pub reason: String,
}

impl ParticipantParams {
    /// Checks every value is finite and in range.
    pub fn validate(&self) -> Result<(), ParticipantError> {
        let ranges: [(&'static str, f64, f64, f64); 7] = [
            ("preview_s", self.preview_s, 0.05, 10.0),
            ("gain", self.gain, 0.0, 5.0),
            ("reaction_delay_s", self.reaction_delay_s, 0.0, 2.0),
            ("noise_rad", self.noise_rad, 0.0, 1.0),
            (
                "noise_time_constant_s",
                self.noise_time_constant_s,
                0.001,
                60.0,
            ),
            ("k_h_nm_per_rad", self.k_h_nm_per_rad, 0.0, 1e3),
            ("b_h_nms_per_rad", self.b_h_nms_per_rad, 0.0, 1e2),
        ];
        for (key, v, lo, hi) in ranges {
            if !(v.is_finite() && v >= lo && v <= hi) {
                return Err(ParticipantError {
                    key,
                    reason: format!("must be in [{lo}, {hi}], got {v}"),
                });
            }
        }
        self.k_h_profile().validate().map_err(|e| ParticipantError {
            key: "k_h_along",
            reason: e.to_string(),
        })
    }

    /// K_H along the track.
    pub fn k_h_profile(&self) -> Profile {
        if self.k_h_along.is_empty() {
            Profile::Constant(self.k_h_nm_per_rad)
        } else {
            Profile::AlongTrack(
                self.k_h_along
                    .iter()
                    .map(|k| (k.s_m, k.k_h_nm_per_rad))
                    .collect(),
            )
        }
    }
}

/// How participants differ: the standard deviation of each parameter around the protocol's
/// nominal participant (0: everyone alike). Draws are normal, clamped into the valid range.
#[derive(Debug, Clone, Copy, PartialEq, Default, serde::Deserialize, serde::Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct ParticipantSpread {
    /// Standard deviation of `preview_s`, s.
    pub preview_s: f64,
    /// Standard deviation of `gain`.
    pub gain: f64,
    /// Standard deviation of `reaction_delay_s`, s.
    pub reaction_delay_s: f64,
    /// Standard deviation of `noise_rad`, rad.
    pub noise_rad: f64,
    /// Standard deviation of `k_h_nm_per_rad`, N·m/rad.
    pub k_h_nm_per_rad: f64,
}

impl ParticipantSpread {
    /// A standard deviation that is not finite and non-negative, by name.
    pub fn invalid_key(&self) -> Option<&'static str> {
        [
            ("preview_s", self.preview_s),
            ("gain", self.gain),
            ("reaction_delay_s", self.reaction_delay_s),
            ("noise_rad", self.noise_rad),
            ("k_h_nm_per_rad", self.k_h_nm_per_rad),
        ]
        .into_iter()
        .find(|(_, v)| !(v.is_finite() && *v >= 0.0))
        .map(|(k, _)| k)
    }

    /// Participant `index` of a protocol seeded with `seed`: the same on every run, and
    /// independent of how many participants there are.
    pub fn draw(&self, nominal: &ParticipantParams, seed: u64, index: u64) -> ParticipantParams {
        let mut rng = Rng::substream(seed, index);
        let mut p = nominal.clone();
        let mut vary = |v: &mut f64, sd: f64, lo: f64, hi: f64| {
            let z = rng.normal();
            *v = (*v + sd * z).clamp(lo, hi);
        };
        vary(&mut p.preview_s, self.preview_s, 0.2, 5.0);
        vary(&mut p.gain, self.gain, 0.3, 2.0);
        vary(&mut p.reaction_delay_s, self.reaction_delay_s, 0.05, 1.0);
        vary(&mut p.noise_rad, self.noise_rad, 0.0, 0.2);
        let k_before = p.k_h_nm_per_rad;
        vary(&mut p.k_h_nm_per_rad, self.k_h_nm_per_rad, 0.05, 20.0);
        // A K_H profile scales with the participant's own stiffness.
        let scale = if k_before > 0.0 {
            p.k_h_nm_per_rad / k_before
        } else {
            1.0
        };
        for k in &mut p.k_h_along {
            k.k_h_nm_per_rad *= scale;
        }
        p
    }
}

/// What the simulated hands do on one tick.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct HandsTarget {
    /// The angle the hands pull the wheel toward (delayed, scaled, noisy), rad.
    pub angle_rad: f64,
    /// Its rate, rad/s (the damping term's reference).
    pub rate_rad_s: f64,
    /// The grip stiffness K_H at the vehicle's station, N·m/rad.
    pub k_h_nm_per_rad: f64,
    /// The grip damping B_H, N·m·s/rad.
    pub b_h_nms_per_rad: f64,
}

/// A participant while driving: the delay line and the noise state. Allocates once, at
/// construction (the delay line); stepping is allocation-free.
#[derive(Debug, Clone)]
pub struct Participant {
    params: ParticipantParams,
    planner: PlannerParams,
    k_h: Profile,
    dt_s: f64,
    /// Past commands, a ring of `reaction_delay_s / dt_s` + 1 ticks.
    delay: Vec<f64>,
    head: usize,
    filled: usize,
    noise: f64,
    noise_a: f64,
    noise_b: f64,
    rng: Rng,
    last: HandsTarget,
    projection: Option<Projection>,
}

impl Participant {
    /// `dt_s`: the world's step (the daemon's tick period). `seed`: the motor noise stream.
    pub fn new(params: &ParticipantParams, planner: &PlannerParams, dt_s: f64, seed: u64) -> Self {
        let delay_ticks = (params.reaction_delay_s / dt_s).round() as usize;
        let a = (-dt_s / params.noise_time_constant_s).exp();
        Self {
            planner: PlannerParams {
                look_ahead_s: params.preview_s,
                ..*planner
            },
            k_h: params.k_h_profile(),
            params: params.clone(),
            dt_s,
            delay: vec![0.0; delay_ticks + 1],
            head: 0,
            filled: 0,
            noise: 0.0,
            noise_a: a,
            noise_b: params.noise_rad * (1.0 - a * a).sqrt(),
            rng: Rng::new(seed),
            last: HandsTarget::default(),
            projection: None,
        }
    }

    /// The parameters it was built with.
    pub fn params(&self) -> &ParticipantParams {
        &self.params
    }

    /// Advances one world step: what the hands aim at now, given the vehicle state now and
    /// the participant's own path.
    pub fn step(&mut self, road: &Road<'_>, path: &Path, state: &VehicleState) -> HandsTarget {
        let (command, proj) =
            planner::steer(road, &self.planner, path, state, self.projection.as_ref());
        self.projection = Some(proj);
        // Delay line: write the newest, read the oldest (the first ticks repeat the first
        // command, as a driver who had been holding it).
        let n = self.delay.len();
        if self.filled == 0 {
            self.delay.fill(command);
        }
        self.delay[self.head] = command;
        self.head = (self.head + 1) % n;
        self.filled = (self.filled + 1).min(n);
        let delayed = self.delay[self.head % n];
        self.noise = self.noise_a * self.noise + self.noise_b * self.rng.normal();
        let angle = self.params.gain * delayed + self.noise;
        let s = road.track.wrap_s(proj.station.s_m);
        let target = HandsTarget {
            angle_rad: angle,
            rate_rad_s: if self.filled > 1 {
                (angle - self.last.angle_rad) / self.dt_s
            } else {
                0.0
            },
            k_h_nm_per_rad: self.k_h.at(s),
            b_h_nms_per_rad: self.params.b_h_nms_per_rad,
        };
        self.last = target;
        target
    }

    /// The last target.
    pub fn last(&self) -> HandsTarget {
        self.last
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn draws_are_seeded_differ_and_stay_valid() {
        let spread = ParticipantSpread {
            preview_s: 0.3,
            gain: 0.1,
            reaction_delay_s: 0.05,
            noise_rad: 0.002,
            k_h_nm_per_rad: 0.3,
        };
        let nominal = ParticipantParams::default();
        let a = spread.draw(&nominal, 9, 0);
        let b = spread.draw(&nominal, 9, 1);
        assert_eq!(a, spread.draw(&nominal, 9, 0));
        assert_ne!(a, b);
        a.validate().expect("valid");
        b.validate().expect("valid");
        assert_eq!(ParticipantSpread::default().draw(&nominal, 9, 5), nominal);
    }

    #[test]
    fn validation_names_the_key() {
        let p = ParticipantParams {
            reaction_delay_s: -1.0,
            ..ParticipantParams::default()
        };
        assert_eq!(p.validate().unwrap_err().key, "reaction_delay_s");
    }
}
