//! Stage 1: stale-input fallback.
//!
//! "Damping only" means precisely: when the intent is older than `intent_stale_s`, the request
//! becomes Z = [stale_damping, 0] against a stationary reference (thetadot_A = 0), i.e.
//! tau = -B_stale * thetadot_S. The stiffness term is dropped because theta_A is no longer
//! known; the rate term toward zero speed is kept so a released wheel slows down. The next stage
//! rate-limits the move to this impedance, so going stale (and recovering) is smooth.

use hsc_control::Impedance;

/// The impedance request and the reference rate it acts against.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Request {
    /// Requested Z_A.
    pub z: Impedance,
    /// Reference rate thetadot_A, rad/s.
    pub theta_a_rate_rad_s: f64,
}

/// Returns the request to render and whether the fallback is active.
pub fn stale_fallback(
    request: Request,
    intent_age_s: f64,
    intent_stale_s: f64,
    stale_damping_nms_per_rad: f64,
) -> (Request, bool) {
    if intent_age_s > intent_stale_s {
        let z = Impedance::new(stale_damping_nms_per_rad, 0.0);
        (
            Request {
                z,
                theta_a_rate_rad_s: 0.0,
            },
            true,
        )
    } else {
        (request, false)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const REQ: Request = Request {
        z: Impedance::new(0.3, 2.0),
        theta_a_rate_rad_s: 1.5,
    };

    #[test]
    fn fresh_intent_passes_unchanged() {
        assert_eq!(stale_fallback(REQ, 0.1, 0.25, 0.05), (REQ, false));
        assert_eq!(stale_fallback(REQ, 0.25, 0.25, 0.05), (REQ, false));
    }

    #[test]
    fn stale_intent_becomes_damping_toward_rest() {
        let (r, active) = stale_fallback(REQ, 0.26, 0.25, 0.05);
        assert!(active);
        assert_eq!(
            r,
            Request {
                z: Impedance::new(0.05, 0.0),
                theta_a_rate_rad_s: 0.0
            }
        );
        let (_, active) = stale_fallback(REQ, f64::INFINITY, 0.25, 0.05);
        assert!(active, "never-received intent is stale");
    }
}
