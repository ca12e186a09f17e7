//! Stage 0: reject inputs that must never reach the torque computation. Runs in every state, so
//! the loop also learns which fault conditions are present (needed to acknowledge a fault).

use super::limits::{MAX_DT_S, SafetyLimits};
use super::types::SafetyInput;
use crate::fault::{FaultKind, FaultSet};

/// The fault conditions present in `input`. `prev_now_s` is the previous tick's time, if any.
pub fn check_inputs(
    input: &SafetyInput,
    prev_now_s: Option<f64>,
    limits: &SafetyLimits,
) -> FaultSet {
    let mut faults = FaultSet::EMPTY;
    let values = [
        input.now_s,
        input.dt_s,
        input.z_a.b_nms_per_rad,
        input.z_a.k_nm_per_rad,
        input.theta_a_rad,
        input.theta_a_rate_rad_s,
        input.wheel_angle_rad,
        input.wheel_rate_rad_s,
        input.road_torque_nm,
    ];
    if values.iter().any(|v| !v.is_finite()) {
        faults.insert(FaultKind::NanInput);
    }
    // Ages may be +inf ("never received"), never NaN.
    let ages = [input.intent_age_s, input.encoder_age_s];
    if ages.iter().any(|a| a.is_nan()) {
        faults.insert(FaultKind::NanInput);
    }
    let dt_bad = input.dt_s.is_finite() && !(input.dt_s > 0.0 && input.dt_s <= MAX_DT_S);
    let time_backwards = prev_now_s.is_some_and(|p| input.now_s.is_finite() && input.now_s < p);
    let age_negative = ages.iter().any(|a| *a < 0.0);
    if dt_bad || time_backwards || age_negative {
        faults.insert(FaultKind::InvalidInput);
    }
    // Before the loop is up the sensors have not been read yet; from Idle on they must be live.
    if input.sensors_live {
        if input.encoder_age_s > limits.encoder_timeout_s {
            faults.insert(FaultKind::EncoderTimeout);
        }
        if input.wheel_angle_rad.abs() > limits.angle_fault_rad {
            faults.insert(FaultKind::AngleLimit);
        }
    }
    faults
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::safety::types::tests_support::{default_limits, in_state, running_input};
    use crate::state::DaemonState;

    #[test]
    fn clean_input_has_no_fault() {
        let l = default_limits();
        assert!(check_inputs(&running_input(), Some(0.0), &l).is_empty());
    }

    #[test]
    fn every_non_finite_field_trips_nan_input() {
        let l = default_limits();
        let setters: [fn(&mut SafetyInput, f64); 10] = [
            |i, v| i.now_s = v,
            |i, v| i.dt_s = v,
            |i, v| i.z_a.b_nms_per_rad = v,
            |i, v| i.z_a.k_nm_per_rad = v,
            |i, v| i.theta_a_rad = v,
            |i, v| i.theta_a_rate_rad_s = v,
            |i, v| i.wheel_angle_rad = v,
            |i, v| i.wheel_rate_rad_s = v,
            |i, v| i.intent_age_s = v,
            |i, v| i.encoder_age_s = v,
        ];
        for (n, set) in setters.iter().enumerate() {
            let mut input = running_input();
            set(&mut input, f64::NAN);
            assert!(
                check_inputs(&input, None, &l).contains(FaultKind::NanInput),
                "field {n} NaN"
            );
            if n < 8 {
                let mut input = running_input();
                set(&mut input, f64::NEG_INFINITY);
                let f = check_inputs(&input, None, &l);
                assert!(f.contains(FaultKind::NanInput), "field {n} -inf");
            }
        }
    }

    #[test]
    fn infinite_intent_age_means_never_received_not_a_fault() {
        let l = default_limits();
        let mut input = running_input();
        input.intent_age_s = f64::INFINITY;
        assert!(check_inputs(&input, None, &l).is_empty());
    }

    #[test]
    fn impossible_timing_is_invalid_input() {
        let l = default_limits();
        for dt in [0.0, -0.001, MAX_DT_S * 2.0] {
            let mut input = running_input();
            input.dt_s = dt;
            assert_eq!(
                check_inputs(&input, None, &l),
                FaultSet::only(FaultKind::InvalidInput)
            );
        }
        let input = running_input();
        let f = check_inputs(&input, Some(input.now_s + 1.0), &l);
        assert_eq!(f, FaultSet::only(FaultKind::InvalidInput));
        let mut input = running_input();
        input.intent_age_s = -1.0;
        assert_eq!(
            check_inputs(&input, None, &l),
            FaultSet::only(FaultKind::InvalidInput)
        );
    }

    #[test]
    fn sensor_conditions_apply_from_idle_on() {
        let l = default_limits();
        let mut input = running_input();
        input.encoder_age_s = l.encoder_timeout_s * 2.0;
        input.wheel_angle_rad = -(l.angle_fault_rad + 0.1);
        let want =
            FaultSet::only(FaultKind::EncoderTimeout).union(FaultSet::only(FaultKind::AngleLimit));
        for state in [
            DaemonState::Idle,
            DaemonState::Faulted,
            DaemonState::Running,
        ] {
            let input = in_state(input, state);
            assert_eq!(check_inputs(&input, None, &l), want, "{state}");
        }
        assert!(check_inputs(&in_state(input, DaemonState::Init), None, &l).is_empty());
    }
}
