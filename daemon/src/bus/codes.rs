//! The daemon's enums as the `hsc` schemas number them (STATE_*, FAULT_*, LIMIT_*, REASON_*,
//! CONDITION_*, SOLVER_*). One place, so the loop's records and the published messages agree.

use hsc_control::{Condition, Solver};
use hsc_lcmtypes::hsc::{event_t, status_t, trial_cmd_t, wheel_state_t};

use crate::safety::{FaultKind, FaultSet, LimiterFlags};
use crate::state::{DaemonState, RejectCode};

/// status_t.STATE_*.
pub fn state_code(s: DaemonState) -> i8 {
    match s {
        DaemonState::Init => status_t::STATE_INIT,
        DaemonState::Idle => status_t::STATE_IDLE,
        DaemonState::Armed => status_t::STATE_ARMED,
        DaemonState::Running => status_t::STATE_RUNNING,
        DaemonState::Faulted => status_t::STATE_FAULTED,
        DaemonState::EStop => status_t::STATE_ESTOP,
    }
}

/// wheel_state_t.FAULT_* bit of a fault kind. Kinds without a bit of their own map to the
/// nearest documented one (INVALID_INPUT and BRIDGE_LOST are watchdog conditions; NAN_OUTPUT is
/// a NaN that reached the loop).
pub fn fault_bit(k: FaultKind) -> i32 {
    match k {
        FaultKind::NanInput | FaultKind::NanOutput => wheel_state_t::FAULT_NAN_INPUT,
        FaultKind::InvalidInput | FaultKind::BridgeLost => wheel_state_t::FAULT_WATCHDOG,
        FaultKind::EncoderTimeout => wheel_state_t::FAULT_ENCODER,
        FaultKind::AngleLimit => wheel_state_t::FAULT_ANGLE_LIMIT,
        FaultKind::GripTimeout => wheel_state_t::FAULT_GRIP,
        FaultKind::Driver => wheel_state_t::FAULT_DRIVER,
        FaultKind::Overrun => wheel_state_t::FAULT_OVERRUN,
    }
}

/// FAULT_* bits of a set.
pub fn fault_bits(set: FaultSet) -> i32 {
    set.iter().fold(0, |acc, k| acc | fault_bit(k))
}

/// wheel_state_t.LIMIT_* bits. The safety stage's flag bits are laid out in the same stage
/// order as LIMIT_*, which `limiter_bits_match_the_schema` checks bit by bit.
pub fn limiter_bits(f: LimiterFlags) -> i32 {
    i32::from(f.bits())
}

/// event_t.REASON_* for a state-machine refusal.
pub fn reject_reason(code: RejectCode) -> i16 {
    match code {
        RejectCode::TrialAlreadyRunning => event_t::REASON_TRIAL_ACTIVE,
        RejectCode::NoTrialRunning => event_t::REASON_NO_TRIAL,
        RejectCode::FaultLatched
        | RejectCode::FaultStillActive
        | RejectCode::FaultAlreadyLatched => event_t::REASON_FAULT_ACTIVE,
        RejectCode::EStopActive => event_t::REASON_ESTOP_ACTIVE,
        RejectCode::NotStarted
        | RejectCode::AlreadyStarted
        | RejectCode::AlreadyArmed
        | RejectCode::NotArmed
        | RejectCode::NoFault
        | RejectCode::AlreadyEStopped
        | RejectCode::NotEStopped => event_t::REASON_BAD_STATE,
    }
}

pub fn condition_code(c: Condition) -> i8 {
    match c {
        Condition::Adaptive => trial_cmd_t::CONDITION_ADAPTIVE,
        Condition::Fixed => trial_cmd_t::CONDITION_FIXED,
    }
}

pub fn condition_from_code(c: i8) -> Option<Condition> {
    match c {
        trial_cmd_t::CONDITION_ADAPTIVE => Some(Condition::Adaptive),
        trial_cmd_t::CONDITION_FIXED => Some(Condition::Fixed),
        _ => None,
    }
}

pub fn solver_code(s: Solver) -> i8 {
    match s {
        Solver::Clamp => trial_cmd_t::SOLVER_CLAMP,
        Solver::Bounded => trial_cmd_t::SOLVER_BOUNDED,
    }
}

pub fn solver_from_code(s: i8) -> Option<Solver> {
    match s {
        trial_cmd_t::SOLVER_CLAMP => Some(Solver::Clamp),
        trial_cmd_t::SOLVER_BOUNDED => Some(Solver::Bounded),
        _ => None,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limiter_bits_match_the_schema() {
        let pairs = [
            (
                LimiterFlags::STALE_FALLBACK,
                wheel_state_t::LIMIT_STALE_FALLBACK,
            ),
            (
                LimiterFlags::IMPEDANCE_CLAMPED,
                wheel_state_t::LIMIT_IMPEDANCE_RANGE,
            ),
            (
                LimiterFlags::IMPEDANCE_RATE,
                wheel_state_t::LIMIT_IMPEDANCE_RATE,
            ),
            (LimiterFlags::END_STOP, wheel_state_t::LIMIT_END_STOP),
            (LimiterFlags::FADE_IN, wheel_state_t::LIMIT_FADE_IN),
            (LimiterFlags::SPEED_LIMIT, wheel_state_t::LIMIT_SPEED),
            (LimiterFlags::SLEW, wheel_state_t::LIMIT_SLEW),
            (LimiterFlags::CLIP, wheel_state_t::LIMIT_CLIP),
        ];
        for (f, bit) in pairs {
            assert_eq!(limiter_bits(f), bit);
        }
    }

    #[test]
    fn every_state_and_code_maps_distinctly() {
        let codes: Vec<i8> = DaemonState::ALL.iter().map(|s| state_code(*s)).collect();
        assert_eq!(codes, vec![0, 1, 2, 3, 4, 5]);
        for c in [Condition::Adaptive, Condition::Fixed] {
            assert_eq!(condition_from_code(condition_code(c)), Some(c));
        }
        for s in [Solver::Clamp, Solver::Bounded] {
            assert_eq!(solver_from_code(solver_code(s)), Some(s));
        }
        assert_eq!(condition_from_code(0), None);
        assert_eq!(fault_bits(FaultSet::only(FaultKind::EncoderTimeout)), 1);
    }
}
