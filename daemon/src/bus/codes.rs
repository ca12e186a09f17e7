//! The daemon's enums as the `hsc` schemas number them (STATE_*, FAULT_*, LIMIT_*, REASON_*,
//! CONDITION_*, SOLVER_*, and every HSC_EVENT's KIND_* with its subject and detail). One place,
//! so the loop's records and the published messages agree.

use hsc_control::{Condition, Solver};
use hsc_lcmtypes::hsc::{event_t, status_t, trial_cmd_t, wheel_state_t};

use crate::fault::{FaultKind, FaultSet};
use crate::runtime::events::LoopEvent;
use crate::runtime::io::CommandKind;
use crate::safety::LimiterFlags;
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

/// event_t.REASON_* for a condition change refused because a trial is running.
pub const REASON_TRIAL_ACTIVE: i16 = event_t::REASON_TRIAL_ACTIVE;

/// The event_t fields of a [`LoopEvent`] that depend on what happened (the loop adds seq,
/// tick, states, fault bits, trial and condition).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct EventWire {
    /// event_t.KIND_*.
    pub kind: i8,
    /// The answered command's seq, -1 for none.
    pub cmd_seq: i64,
    /// The answered command's trial_cmd_t.CMD_* code, 0 for none.
    pub command: i8,
    /// event_t.REASON_*.
    pub reason: i16,
    /// What the event is about, for the text.
    pub subject: &'static str,
    /// Detail, for the text.
    pub detail: &'static str,
}

/// The wire form of every event the loop publishes.
pub fn event_wire(e: &LoopEvent) -> EventWire {
    let plain = |kind, subject, detail| EventWire {
        kind,
        cmd_seq: -1,
        command: 0,
        reason: event_t::REASON_NONE,
        subject,
        detail,
    };
    let command_name =
        |command| CommandKind::from_wire(command).map_or("UNKNOWN", CommandKind::name);
    match *e {
        LoopEvent::Transition { cause, why, .. } => plain(event_t::KIND_TRANSITION, cause, why),
        LoopEvent::Fault { kind, .. } => plain(event_t::KIND_FAULT, "FAULT", kind.name()),
        LoopEvent::TrialStart { condition } => plain(
            event_t::KIND_TRIAL_START,
            "TRIAL_START",
            match condition {
                Condition::Adaptive => "adaptive",
                Condition::Fixed => "fixed",
            },
        ),
        LoopEvent::TrialEnd { why } => plain(event_t::KIND_TRIAL_END, "TRIAL_END", why),
        LoopEvent::CommandAccepted { cmd_seq, command } => EventWire {
            kind: event_t::KIND_COMMAND_ACCEPTED,
            cmd_seq,
            command,
            reason: event_t::REASON_NONE,
            subject: command_name(command),
            detail: "accepted",
        },
        LoopEvent::CommandRejected {
            cmd_seq,
            command,
            reason,
            why,
        } => EventWire {
            kind: event_t::KIND_COMMAND_REJECTED,
            cmd_seq,
            command,
            reason,
            subject: command_name(command),
            detail: why,
        },
        LoopEvent::SolverFailed => plain(
            event_t::KIND_WARNING,
            "SOLVER",
            "controller step failed; Z_A held",
        ),
        LoopEvent::LockstepTimeout { missing } => {
            plain(event_t::KIND_WARNING, "LOCKSTEP_TIMEOUT", missing)
        }
        LoopEvent::Shutdown => plain(
            event_t::KIND_WARNING,
            "SHUTDOWN",
            "torque 0, motor disabled",
        ),
    }
}

/// trial_cmd_t.CONDITION_* of a condition.
pub fn condition_code(c: Condition) -> i8 {
    match c {
        Condition::Adaptive => trial_cmd_t::CONDITION_ADAPTIVE,
        Condition::Fixed => trial_cmd_t::CONDITION_FIXED,
    }
}

/// The condition of a trial_cmd_t.CONDITION_* code.
pub fn condition_from_code(c: i8) -> Option<Condition> {
    match c {
        trial_cmd_t::CONDITION_ADAPTIVE => Some(Condition::Adaptive),
        trial_cmd_t::CONDITION_FIXED => Some(Condition::Fixed),
        _ => None,
    }
}

/// trial_cmd_t.SOLVER_* of a solver.
pub fn solver_code(s: Solver) -> i8 {
    match s {
        Solver::Clamp => trial_cmd_t::SOLVER_CLAMP,
        Solver::Bounded => trial_cmd_t::SOLVER_BOUNDED,
    }
}

/// The solver of a trial_cmd_t.SOLVER_* code.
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

    #[test]
    fn every_loop_event_has_its_kind_and_echo() {
        let cmd = trial_cmd_t::CMD_ARM;
        let cases = [
            (
                LoopEvent::Transition {
                    from: DaemonState::Idle,
                    to: DaemonState::Armed,
                    cause: "ARM",
                    why: "HSC_TRIAL_CMD",
                },
                event_t::KIND_TRANSITION,
                "ARM",
            ),
            (
                LoopEvent::Fault {
                    from: DaemonState::Armed,
                    to: DaemonState::Faulted,
                    kind: FaultKind::Driver,
                },
                event_t::KIND_FAULT,
                "FAULT",
            ),
            (
                LoopEvent::TrialStart {
                    condition: Condition::Fixed,
                },
                event_t::KIND_TRIAL_START,
                "TRIAL_START",
            ),
            (
                LoopEvent::TrialEnd { why: "FAULT" },
                event_t::KIND_TRIAL_END,
                "TRIAL_END",
            ),
            (LoopEvent::SolverFailed, event_t::KIND_WARNING, "SOLVER"),
            (
                LoopEvent::LockstepTimeout { missing: "x" },
                event_t::KIND_WARNING,
                "LOCKSTEP_TIMEOUT",
            ),
            (LoopEvent::Shutdown, event_t::KIND_WARNING, "SHUTDOWN"),
        ];
        for (e, kind, subject) in cases {
            let w = event_wire(&e);
            assert_eq!(
                (w.kind, w.subject, w.cmd_seq, w.command),
                (kind, subject, -1, 0)
            );
            assert_eq!(w.reason, event_t::REASON_NONE);
        }
        let w = event_wire(&LoopEvent::CommandRejected {
            cmd_seq: 7,
            command: cmd,
            reason: event_t::REASON_BAD_STATE,
            why: "NOT_ARMED",
        });
        assert_eq!(
            (w.kind, w.cmd_seq, w.command, w.reason, w.subject, w.detail),
            (
                event_t::KIND_COMMAND_REJECTED,
                7,
                cmd,
                event_t::REASON_BAD_STATE,
                "ARM",
                "NOT_ARMED"
            )
        );
        let w = event_wire(&LoopEvent::CommandAccepted {
            cmd_seq: 8,
            command: 99,
        });
        assert_eq!(
            (w.kind, w.subject, w.detail),
            (event_t::KIND_COMMAND_ACCEPTED, "UNKNOWN", "accepted")
        );
    }
}
