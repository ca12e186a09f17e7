//! Pipeline tests: stage order and the state/fault gating. Each stage is tested alone in its file.

use super::types::tests_support::{in_state, running_input};
use super::*;
use crate::state::DaemonState;
use hsc_control::Impedance;

/// Limits with every limiter out of the way unless a test sets it.
fn wide() -> SafetyLimits {
    SafetyLimits {
        z_max: Impedance::new(100.0, 1000.0),
        z_rate_max_per_s: Impedance::new(1e9, 1e9),
        torque_max_nm: 1000.0,
        slew_max_nm_per_s: 1e9,
        speed_max_rad_s: 1e6,
        speed_damping_nms_per_rad: 0.0,
        end_stop_angle_rad: 100.0,
        end_stop_stiffness_nm_per_rad: 0.0,
        end_stop_damping_nms_per_rad: 0.0,
        angle_fault_rad: 200.0,
        fade_in_s: 0.0,
        intent_stale_s: 1.0,
        stale_damping_nms_per_rad: 0.05,
        encoder_timeout_s: 0.01,
    }
}

/// Steps `n` ticks of `input` (advancing time), returning the last output.
fn run(stage: &mut SafetyStage, mut input: SafetyInput, n: usize) -> SafetyOutput {
    let mut out = stage.step(&input);
    for _ in 1..n {
        input.now_s += input.dt_s;
        out = stage.step(&input);
    }
    out
}

fn tracking_input(k: f64, b: f64, err_rad: f64) -> SafetyInput {
    SafetyInput {
        z_a: Impedance::new(b, k),
        theta_a_rad: err_rad,
        ..running_input()
    }
}

#[test]
fn unlimited_pipeline_renders_the_impedance_law() {
    let mut s = SafetyStage::new(wide());
    let mut input = tracking_input(2.0, 0.5, 0.3);
    input.theta_a_rate_rad_s = 1.0;
    input.wheel_rate_rad_s = -1.0;
    let out = s.step(&input);
    assert!(
        (out.torque_nm - (2.0 * 0.3 + 0.5 * 2.0)).abs() < 1e-12,
        "{out:?}"
    );
    assert_eq!(out.flags, LimiterFlags::NONE);
    assert_eq!(out.requested_torque_nm, out.torque_nm);
    assert_eq!(out.fade, 1.0);
}

#[test]
fn torque_is_exactly_zero_unless_armed_or_running() {
    for state in DaemonState::ALL {
        let mut s = SafetyStage::new(wide());
        let input = in_state(tracking_input(10.0, 1.0, 0.5), state);
        let out = s.step(&input);
        assert_eq!(
            out.torque_nm != 0.0,
            state.torque_enabled(),
            "{state}: {out:?}"
        );
    }
}

#[test]
fn stale_intent_renders_damping_only() {
    let mut s = SafetyStage::new(wide());
    let mut input = tracking_input(5.0, 0.5, 0.4);
    input.theta_a_rate_rad_s = 2.0;
    input.wheel_rate_rad_s = 1.0;
    input.intent_age_s = 2.0;
    let out = s.step(&input);
    assert!(out.flags.contains(LimiterFlags::STALE_FALLBACK));
    assert!((out.torque_nm - (-0.05 * 1.0)).abs() < 1e-12, "{out:?}");
    assert_eq!(out.z_a_applied, Impedance::new(0.05, 0.0));
    assert_eq!(s.counters().stale_ticks, 1);
}

#[test]
fn going_stale_moves_the_impedance_at_the_rate_limit_not_at_once() {
    let mut l = wide();
    l.z_rate_max_per_s = Impedance::new(2.0, 20.0);
    let mut s = SafetyStage::new(l);
    let fresh = tracking_input(1.0, 0.01, 0.2);
    let out = run(&mut s, fresh, 10);
    assert!((out.torque_nm - 0.2).abs() < 1e-12);
    let stale = SafetyInput {
        intent_age_s: 5.0,
        now_s: fresh.now_s + 0.01,
        ..fresh
    };
    let out = s.step(&stale);
    assert!(
        out.flags
            .contains(LimiterFlags::STALE_FALLBACK | LimiterFlags::IMPEDANCE_RATE)
    );
    // K drops by 20 * 0.001 per tick, so the stiffness term shrinks gradually.
    assert!(
        (out.z_a_applied.k_nm_per_rad - 0.98).abs() < 1e-12,
        "{out:?}"
    );
}

#[test]
fn impedance_limits_act_before_the_torque_is_computed() {
    let mut l = wide();
    l.z_max = Impedance::new(1.0, 2.0);
    let mut s = SafetyStage::new(l);
    let out = s.step(&tracking_input(50.0, -3.0, 0.1));
    assert!(out.flags.contains(LimiterFlags::IMPEDANCE_CLAMPED));
    assert_eq!(out.z_a_applied, Impedance::new(0.0, 2.0));
    assert!((out.torque_nm - 0.2).abs() < 1e-12);
    assert!(
        (out.requested_torque_nm - 5.0).abs() < 1e-12,
        "telemetry shows the raw request"
    );
}

#[test]
fn end_stop_adds_to_the_impedance_torque() {
    let mut l = wide();
    l.end_stop_angle_rad = 1.0;
    l.end_stop_stiffness_nm_per_rad = 10.0;
    let mut s = SafetyStage::new(l);
    let input = SafetyInput {
        wheel_angle_rad: 1.2,
        theta_a_rad: 1.2,
        ..tracking_input(1.0, 0.0, 0.0)
    };
    let out = s.step(&input);
    assert!(out.flags.contains(LimiterFlags::END_STOP));
    assert!((out.torque_nm - (-2.0)).abs() < 1e-12, "{out:?}");
}

#[test]
fn fade_scales_end_stop_too_and_restarts_after_disable() {
    let mut l = wide();
    l.fade_in_s = 1.0;
    l.end_stop_angle_rad = 1.0;
    l.end_stop_stiffness_nm_per_rad = 10.0;
    let mut s = SafetyStage::new(l);
    let mut input = SafetyInput {
        wheel_angle_rad: 1.2,
        ..tracking_input(0.0, 0.0, 0.0)
    };
    input.now_s = 0.0;
    assert_eq!(s.step(&input).torque_nm, 0.0);
    input.now_s = 0.5;
    let out = s.step(&input);
    assert!(
        (out.fade - 0.5).abs() < 1e-12 && (out.torque_nm + 1.0).abs() < 1e-12,
        "{out:?}"
    );
    assert!(out.flags.contains(LimiterFlags::FADE_IN));
    input.now_s = 1.5;
    assert!(!s.step(&input).flags.contains(LimiterFlags::FADE_IN));
    // Disarm, re-arm: a new fade.
    input.now_s = 2.0;
    let _ = s.step(&SafetyInput {
        ..in_state(input, DaemonState::Idle)
    });
    input.now_s = 2.001;
    let out = s.step(&input);
    assert_eq!(out.fade, 0.0);
    assert_eq!(out.torque_nm, 0.0);
}

#[test]
fn speed_limiter_acts_after_fade_so_braking_is_not_faded() {
    let mut l = wide();
    l.fade_in_s = 10.0;
    l.speed_max_rad_s = 5.0;
    l.speed_damping_nms_per_rad = 1.0;
    let mut s = SafetyStage::new(l);
    let input = SafetyInput {
        wheel_rate_rad_s: 7.0,
        ..tracking_input(1.0, 0.0, 1.0)
    };
    let out = s.step(&input);
    // Fade is 0 on the first tick, yet the limiter's braking torque gets through.
    assert_eq!(out.fade, 0.0);
    assert!(out.flags.contains(LimiterFlags::SPEED_LIMIT));
    assert!((out.torque_nm - (-2.0)).abs() < 1e-12, "{out:?}");
}

#[test]
fn slew_limits_from_the_last_commanded_torque() {
    let mut l = wide();
    l.slew_max_nm_per_s = 100.0;
    let mut s = SafetyStage::new(l);
    let out = s.step(&tracking_input(10.0, 0.0, 1.0));
    assert!(out.flags.contains(LimiterFlags::SLEW));
    assert!((out.torque_nm - 0.1).abs() < 1e-12);
    let out = run(
        &mut s,
        SafetyInput {
            now_s: 10.001,
            ..tracking_input(10.0, 0.0, 1.0)
        },
        99,
    );
    assert!((out.torque_nm - 10.0).abs() < 1e-9, "{out:?}");
}

#[test]
fn clip_comes_after_slew() {
    let mut l = wide();
    l.slew_max_nm_per_s = 100.0;
    l.torque_max_nm = 0.05;
    let mut s = SafetyStage::new(l);
    // Slew allows 0.1 on the first tick; the clip then cuts it to 0.05. Were the order reversed
    // (clip then slew), the clip would not act and the peak would be 0.05.
    let out = s.step(&tracking_input(10.0, 0.0, 1.0));
    assert_eq!(out.torque_nm, 0.05);
    assert!(out.flags.contains(LimiterFlags::SLEW | LimiterFlags::CLIP));
    assert_eq!(s.counters().clip_count, 1);
    assert!((s.counters().peak_abs_torque_nm - 0.1).abs() < 1e-12);
}

#[test]
fn slew_comes_after_speed_limiter() {
    let mut l = wide();
    l.slew_max_nm_per_s = 100.0;
    l.speed_max_rad_s = 5.0;
    l.speed_damping_nms_per_rad = 1.0;
    let mut s = SafetyStage::new(l);
    // Limiter braking torque -2 would appear at once if slew came first; it must be slewed.
    let out = s.step(&SafetyInput {
        wheel_rate_rad_s: 7.0,
        ..tracking_input(0.0, 0.0, 0.0)
    });
    assert!(
        out.flags
            .contains(LimiterFlags::SPEED_LIMIT | LimiterFlags::SLEW)
    );
    assert!((out.torque_nm + 0.1).abs() < 1e-12, "{out:?}");
}

#[test]
fn clip_counts_and_keeps_the_peak() {
    let mut l = wide();
    l.torque_max_nm = 1.0;
    let mut s = SafetyStage::new(l);
    let out = run(&mut s, tracking_input(10.0, 0.0, 0.3), 5);
    assert_eq!(out.torque_nm, 1.0);
    assert_eq!(s.counters().clip_count, 5);
    assert!((s.counters().peak_abs_torque_nm - 3.0).abs() < 1e-12);
    let _ = s.step(&SafetyInput {
        now_s: 20.0,
        ..tracking_input(10.0, 0.0, -0.5)
    });
    assert!((s.counters().peak_abs_torque_nm - 5.0).abs() < 1e-12);
    s.reset_counters();
    assert_eq!(s.counters(), SafetyCounters::default());
}

#[test]
fn fault_zeroes_at_once_and_holds_until_torque_is_disabled() {
    let mut l = wide();
    l.slew_max_nm_per_s = 1.0; // zeroing must not be slewed
    let mut s = SafetyStage::new(l);
    let good = tracking_input(10.0, 0.0, 1.0);
    let out = run(&mut s, good, 100);
    assert!(out.torque_nm > 0.09);
    let bad = SafetyInput {
        wheel_angle_rad: f64::NAN,
        now_s: 11.0,
        ..good
    };
    let out = s.step(&bad);
    assert_eq!(out.torque_nm, 0.0);
    assert_eq!(out.fault(), Some(FaultKind::NanInput));
    // The condition is gone, but the state machine has not seen Faulted yet: still 0.
    let out = s.step(&SafetyInput {
        now_s: 11.001,
        ..good
    });
    assert_eq!(out.torque_nm, 0.0);
    assert!(out.faults.is_empty());
    // Faulted → ack → Idle → Arm: torque again (from zero, slewed).
    let _ = s.step(&SafetyInput {
        now_s: 11.002,
        ..in_state(good, DaemonState::Faulted)
    });
    let out = s.step(&SafetyInput {
        now_s: 11.003,
        ..in_state(good, DaemonState::Armed)
    });
    assert!(
        out.torque_nm > 0.0 && out.torque_nm <= 0.001 + 1e-12,
        "{out:?}"
    );
}

#[test]
fn overflow_from_finite_inputs_is_a_fault_not_a_clipped_torque() {
    let mut s = SafetyStage::new(wide());
    let input = SafetyInput {
        theta_a_rad: f64::MAX,
        wheel_angle_rad: -150.0,
        ..tracking_input(1000.0, 0.0, 0.0)
    };
    let out = s.step(&input);
    assert_eq!(out.torque_nm, 0.0);
    assert!(out.faults.contains(FaultKind::NanOutput), "{out:?}");
}

#[test]
fn faults_are_reported_in_disabled_states_too() {
    let mut s = SafetyStage::new(wide());
    let input = SafetyInput {
        encoder_age_s: 1.0,
        ..in_state(running_input(), DaemonState::Idle)
    };
    let out = s.step(&input);
    assert_eq!(out.faults, FaultSet::only(FaultKind::EncoderTimeout));
    assert_eq!(out.torque_nm, 0.0);
}

#[test]
fn road_torque_is_added_before_the_limiters_which_bound_the_sum() {
    // Unlimited: tau_A + tau_V, and the request telemetry includes tau_V.
    let mut s = SafetyStage::new(wide());
    let input = SafetyInput {
        road_torque_nm: -0.25,
        ..tracking_input(2.0, 0.0, 0.3)
    };
    let out = s.step(&input);
    assert!((out.torque_nm - (0.6 - 0.25)).abs() < 1e-12, "{out:?}");
    assert!((out.requested_torque_nm - (0.6 - 0.25)).abs() < 1e-12);
    // A huge tau_V: slew-limited, then held at the hard clip, never beyond it.
    let l = SafetyLimits {
        torque_max_nm: 5.0,
        slew_max_nm_per_s: 200.0,
        ..wide()
    };
    let mut s = SafetyStage::new(l);
    let huge = SafetyInput {
        road_torque_nm: 1e6,
        ..tracking_input(1.0, 0.0, 0.0)
    };
    let first = s.step(&huge);
    assert!((first.torque_nm - 0.2).abs() < 1e-9, "slewed: {first:?}");
    assert!(first.flags.contains(LimiterFlags::SLEW));
    let out = run(&mut s, huge, 100);
    assert_eq!(out.torque_nm, 5.0);
    assert!(out.flags.contains(LimiterFlags::CLIP));
    assert_eq!(out.requested_torque_nm, 1e6);
    // The fade-in scales it like the rest of the command.
    let mut s = SafetyStage::new(SafetyLimits {
        fade_in_s: 1.0,
        ..wide()
    });
    let mut input = SafetyInput {
        road_torque_nm: 2.0,
        ..tracking_input(0.0, 0.0, 0.0)
    };
    let out = s.step(&input);
    assert_eq!(out.torque_nm, 0.0, "fade starts at 0: {out:?}");
    input.now_s += 0.5;
    let out = s.step(&input);
    assert!((out.torque_nm - 1.0).abs() < 1e-9, "{out:?}");
    // Torque disabled: 0, whatever tau_V.
    let mut s = SafetyStage::new(wide());
    let idle = SafetyInput {
        road_torque_nm: 3.0,
        ..in_state(running_input(), DaemonState::Idle)
    };
    assert_eq!(s.step(&idle).torque_nm, 0.0);
    // A non-finite tau_V is a NaN input fault, torque 0.
    let out = s.step(&SafetyInput {
        road_torque_nm: f64::NAN,
        ..running_input()
    });
    assert_eq!(out.torque_nm, 0.0);
    assert!(out.faults.contains(FaultKind::NanInput));
}
