//! What the loop publishes on HSC_EVENT, as a typed [`LoopEvent`] with its payload. The loop
//! says *what* happened (`LoopCore::emit(LoopEvent)`); the wire form — `event_t.KIND_*`, the
//! REASON_* code, the command echo and the text's subject and detail — is assigned in one
//! place, [`crate::bus::codes::event_wire`].

use hsc_control::Condition;

use crate::fault::FaultKind;
use crate::state::DaemonState;

/// One HSC_EVENT, before it is numbered and stamped with the tick, fault bits and trial.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum LoopEvent {
    /// A state change. `cause`: the state-machine event's or fault's bus name (`ARM`,
    /// `FAULT`, …); `why`: who asked (`HSC_TRIAL_CMD`, `sim scenario`, a fault kind, …).
    Transition {
        /// State before.
        from: DaemonState,
        /// State after.
        to: DaemonState,
        /// What caused it (the subject of the text).
        cause: &'static str,
        /// Why (the detail of the text).
        why: &'static str,
    },
    /// A fault newly latched (`from` → `to`: the state machine's answer, maybe a
    /// self-transition in Faulted or EStop).
    Fault {
        /// State before.
        from: DaemonState,
        /// State after.
        to: DaemonState,
        /// The fault latched.
        kind: FaultKind,
    },
    /// A trial started under `condition` at this tick.
    TrialStart {
        /// The trial's condition.
        condition: Condition,
    },
    /// The running trial ended; `why`: what ended it (a state-machine event's name, `FAULT`).
    TrialEnd {
        /// What ended it.
        why: &'static str,
    },
    /// Trial command `cmd_seq` (wire code `command`) was accepted.
    CommandAccepted {
        /// The command's seq (echoed).
        cmd_seq: i64,
        /// The command's trial_cmd_t.CMD_* code (echoed).
        command: i8,
    },
    /// Trial command `cmd_seq` was refused: `reason` is its event_t.REASON_* (from the bus
    /// side's validation or [`crate::bus::codes::reject_reason`]), `why` the text's detail.
    CommandRejected {
        /// The command's seq (echoed).
        cmd_seq: i64,
        /// The command's trial_cmd_t.CMD_* code (echoed).
        command: i8,
        /// event_t.REASON_*.
        reason: i16,
        /// Why, for the text.
        why: &'static str,
    },
    /// The adaptive controller's step failed or was not finite: Z_A held.
    SolverFailed,
    /// A lockstep wait timed out; `missing` names the input that never came.
    LockstepTimeout {
        /// The missing input.
        missing: &'static str,
    },
    /// The loop stopped: torque 0, motor disabled.
    Shutdown,
}

impl LoopEvent {
    /// The states the record reports: a transition's or fault's own, else `now` twice.
    pub fn states(&self, now: DaemonState) -> (DaemonState, DaemonState) {
        match *self {
            LoopEvent::Transition { from, to, .. } | LoopEvent::Fault { from, to, .. } => {
                (from, to)
            }
            _ => (now, now),
        }
    }
}
