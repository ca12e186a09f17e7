//! The daemon state machine (pure): which state the rig is in, which commands are allowed in
//! it, and the latched fault set.
//!
//! ```text
//! Init ──Started──▶ Idle ──Arm──▶ Armed ──StartTrial──▶ Running
//!                    ▲  ◀─Disarm──  │  ◀──StopTrial───────  │
//!                    │   ◀────────────Disarm───────────────┘
//!   any but EStop ──Fault──▶ Faulted (latched, torque 0) ──AckFault (condition clear)──▶ Idle
//!   any ──EStop──▶ EStop (torque 0) ──ResetEStop──▶ Idle, or Faulted if a fault is latched
//! ```
//!
//! Choices the issue left open:
//! - Armed→Running only on an explicit `StartTrial`; the fade-in may still be running then
//!   (the safety stage keeps fading). There is no automatic FadeInComplete transition.
//! - A fault that arrives in Faulted or EStop is latched too (a self-transition, so it is
//!   published); a kind already latched is rejected as a duplicate so that a condition present
//!   on every tick does not flood HSC_EVENT.
//! - Leaving EStop with a fault latched goes to Faulted, so the fault still needs its ack.
//! - Init behaves like Idle for faults and E-stop: acknowledging or resetting lands in Idle.

use std::fmt;

use crate::fault::{FaultKind, FaultSet};

/// Daemon state.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum DaemonState {
    /// Drivers not yet up; torque 0.
    Init,
    /// Ready, torque 0.
    Idle,
    /// Rendering Z_A, fading in after arming.
    Armed,
    /// A trial is running.
    Running,
    /// A fault is latched; torque 0 until acknowledged.
    Faulted,
    /// Emergency stop; torque 0 until reset.
    EStop,
}

impl DaemonState {
    /// Every state.
    pub const ALL: [DaemonState; 6] = [
        DaemonState::Init,
        DaemonState::Idle,
        DaemonState::Armed,
        DaemonState::Running,
        DaemonState::Faulted,
        DaemonState::EStop,
    ];

    /// Whether the motor may produce torque in this state.
    pub const fn torque_enabled(self) -> bool {
        matches!(self, DaemonState::Armed | DaemonState::Running)
    }

    /// Whether the loop is up (any state but Init): from then on the sensors must be live
    /// (the safety stage's encoder timeout and angle fault apply).
    pub const fn sensors_live(self) -> bool {
        !matches!(self, DaemonState::Init)
    }

    /// Upper-case name used on the bus.
    pub const fn name(self) -> &'static str {
        match self {
            DaemonState::Init => "INIT",
            DaemonState::Idle => "IDLE",
            DaemonState::Armed => "ARMED",
            DaemonState::Running => "RUNNING",
            DaemonState::Faulted => "FAULTED",
            DaemonState::EStop => "ESTOP",
        }
    }
}

impl fmt::Display for DaemonState {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// What can happen to the state machine.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Event {
    /// The loop is up (Init→Idle).
    Started,
    /// Operator: arm (Idle→Armed, fade-in starts).
    Arm,
    /// Operator: start a trial (Armed→Running).
    StartTrial,
    /// Operator: end the trial (Running→Armed).
    StopTrial,
    /// Operator: disarm (Armed/Running→Idle).
    Disarm,
    /// A fault was detected (any state but EStop→Faulted; latched).
    Fault(FaultKind),
    /// Operator: acknowledge the latched faults. `active_faults` is every fault condition present
    /// right now (the safety stage's and the loop's); the ack is refused unless it is empty.
    AckFault {
        /// Conditions still present.
        active_faults: FaultSet,
    },
    /// E-stop from HSC_ESTOP or the command channel (any→EStop).
    EStop,
    /// Operator: leave EStop.
    ResetEStop,
}

impl Event {
    /// Upper-case name used on the bus.
    pub const fn name(&self) -> &'static str {
        match self {
            Event::Started => "STARTED",
            Event::Arm => "ARM",
            Event::StartTrial => "START_TRIAL",
            Event::StopTrial => "STOP_TRIAL",
            Event::Disarm => "DISARM",
            Event::Fault(_) => "FAULT",
            Event::AckFault { .. } => "ACK_FAULT",
            Event::EStop => "ESTOP",
            Event::ResetEStop => "RESET_ESTOP",
        }
    }
}

/// A state change (published on HSC_EVENT).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Transition {
    /// State before.
    pub from: DaemonState,
    /// State after (may equal `from` when a further fault is latched).
    pub to: DaemonState,
    /// The event that caused it.
    pub reason: Event,
    /// When, s (the time passed to `handle`).
    pub at_s: f64,
}

/// Why an event was refused (echoed on HSC_EVENT).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum RejectCode {
    /// Commands before `Started`.
    NotStarted,
    /// `Started` twice.
    AlreadyStarted,
    /// `Arm` while armed or running.
    AlreadyArmed,
    /// `Disarm`/`StartTrial` while not armed.
    NotArmed,
    /// `StartTrial` while running.
    TrialAlreadyRunning,
    /// `StopTrial` with no trial running.
    NoTrialRunning,
    /// Commands while a fault is latched (acknowledge first).
    FaultLatched,
    /// A fault kind that is already latched.
    FaultAlreadyLatched,
    /// `AckFault` with nothing latched.
    NoFault,
    /// `AckFault` while a fault condition is still present.
    FaultStillActive,
    /// Commands during an E-stop (reset first).
    EStopActive,
    /// `EStop` while already stopped.
    AlreadyEStopped,
    /// `ResetEStop` with no E-stop.
    NotEStopped,
}

impl RejectCode {
    /// Upper-case name used on the bus.
    pub const fn name(self) -> &'static str {
        match self {
            RejectCode::NotStarted => "NOT_STARTED",
            RejectCode::AlreadyStarted => "ALREADY_STARTED",
            RejectCode::AlreadyArmed => "ALREADY_ARMED",
            RejectCode::NotArmed => "NOT_ARMED",
            RejectCode::TrialAlreadyRunning => "TRIAL_ALREADY_RUNNING",
            RejectCode::NoTrialRunning => "NO_TRIAL_RUNNING",
            RejectCode::FaultLatched => "FAULT_LATCHED",
            RejectCode::FaultAlreadyLatched => "FAULT_ALREADY_LATCHED",
            RejectCode::NoFault => "NO_FAULT",
            RejectCode::FaultStillActive => "FAULT_STILL_ACTIVE",
            RejectCode::EStopActive => "ESTOP_ACTIVE",
            RejectCode::AlreadyEStopped => "ALREADY_ESTOPPED",
            RejectCode::NotEStopped => "NOT_ESTOPPED",
        }
    }
}

/// A refused event; the state is unchanged.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Rejected {
    /// The state the event was refused in.
    pub state: DaemonState,
    /// The refused event.
    pub event: Event,
    /// Why.
    pub code: RejectCode,
}

impl fmt::Display for Rejected {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "{} refused in {}: {}",
            self.event.name(),
            self.state,
            self.code.name()
        )
    }
}

impl std::error::Error for Rejected {}

/// The allowed-transition table; every transition `handle` returns satisfies it.
pub const fn is_allowed(from: DaemonState, to: DaemonState) -> bool {
    use DaemonState::*;
    matches!(
        (from, to),
        (Init, Idle | Faulted | EStop)
            | (Idle, Armed | Faulted | EStop)
            | (Armed, Running | Idle | Faulted | EStop)
            | (Running, Armed | Idle | Faulted | EStop)
            | (Faulted, Idle | Faulted | EStop)
            | (EStop, Idle | Faulted | EStop)
    )
}

/// The state machine. Time is passed in; it only timestamps transitions.
#[derive(Debug, Clone, PartialEq)]
pub struct StateMachine {
    state: DaemonState,
    latched: FaultSet,
    entered_at_s: f64,
}

impl StateMachine {
    /// A machine in Init.
    pub fn new(now_s: f64) -> Self {
        StateMachine {
            state: DaemonState::Init,
            latched: FaultSet::EMPTY,
            entered_at_s: now_s,
        }
    }

    /// Current state.
    pub fn state(&self) -> DaemonState {
        self.state
    }

    /// Faults latched since the last successful ack.
    pub fn latched_faults(&self) -> FaultSet {
        self.latched
    }

    /// When the current state was entered, s.
    pub fn entered_at_s(&self) -> f64 {
        self.entered_at_s
    }

    /// Applies an event: the transition taken, or why it was refused (state unchanged).
    pub fn handle(&mut self, event: Event, now_s: f64) -> Result<Transition, Rejected> {
        use DaemonState::*;
        let from = self.state;
        let reject = |code| {
            Err(Rejected {
                state: from,
                event,
                code,
            })
        };
        let to = match (from, event) {
            (_, Event::EStop) if from == EStop => return reject(RejectCode::AlreadyEStopped),
            (_, Event::EStop) => EStop,

            (_, Event::Fault(kind)) if self.latched.contains(kind) => {
                return reject(RejectCode::FaultAlreadyLatched);
            }
            (EStop, Event::Fault(kind)) => {
                self.latched.insert(kind);
                EStop
            }
            (_, Event::Fault(kind)) => {
                self.latched.insert(kind);
                Faulted
            }

            (EStop, Event::ResetEStop) if self.latched.is_empty() => Idle,
            (EStop, Event::ResetEStop) => Faulted,
            (_, Event::ResetEStop) => return reject(RejectCode::NotEStopped),
            (EStop, _) => return reject(RejectCode::EStopActive),

            (Faulted, Event::AckFault { active_faults }) if !active_faults.is_empty() => {
                return reject(RejectCode::FaultStillActive);
            }
            (Faulted, Event::AckFault { .. }) => {
                self.latched = FaultSet::EMPTY;
                Idle
            }
            (_, Event::AckFault { .. }) => return reject(RejectCode::NoFault),
            (Faulted, _) => return reject(RejectCode::FaultLatched),

            (Init, Event::Started) => Idle,
            (_, Event::Started) => return reject(RejectCode::AlreadyStarted),
            (Init, _) => return reject(RejectCode::NotStarted),

            (Idle, Event::Arm) => Armed,
            (Armed | Running, Event::Arm) => return reject(RejectCode::AlreadyArmed),
            (Armed, Event::StartTrial) => Running,
            (Running, Event::StartTrial) => return reject(RejectCode::TrialAlreadyRunning),
            (Running, Event::StopTrial) => Armed,
            (_, Event::StopTrial) => return reject(RejectCode::NoTrialRunning),
            (Armed | Running, Event::Disarm) => Idle,
            (_, Event::StartTrial | Event::Disarm) => return reject(RejectCode::NotArmed),
        };
        debug_assert!(is_allowed(from, to), "{from} -> {to} not in the table");
        self.state = to;
        self.entered_at_s = now_s;
        Ok(Transition {
            from,
            to,
            reason: event,
            at_s: now_s,
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normal_session_walks_the_happy_path() {
        let mut sm = StateMachine::new(0.0);
        for (event, to) in [
            (Event::Started, DaemonState::Idle),
            (Event::Arm, DaemonState::Armed),
            (Event::StartTrial, DaemonState::Running),
            (Event::StopTrial, DaemonState::Armed),
            (Event::Disarm, DaemonState::Idle),
        ] {
            let t = sm.handle(event, 1.5);
            assert_eq!(t.map(|t| t.to), Ok(to));
        }
        assert_eq!(sm.entered_at_s(), 1.5);
    }

    #[test]
    fn fault_latches_until_acked_with_condition_clear() {
        let mut sm = StateMachine::new(0.0);
        let _ = sm.handle(Event::Started, 0.0);
        let _ = sm.handle(Event::Arm, 0.1);
        let t = sm.handle(Event::Fault(FaultKind::EncoderTimeout), 0.2);
        assert_eq!(
            t.map(|t| (t.from, t.to)),
            Ok((DaemonState::Armed, DaemonState::Faulted))
        );
        assert_eq!(
            sm.handle(Event::Arm, 0.3).map_err(|r| r.code),
            Err(RejectCode::FaultLatched)
        );
        let still = FaultSet::only(FaultKind::EncoderTimeout);
        let r = sm.handle(
            Event::AckFault {
                active_faults: still,
            },
            0.4,
        );
        assert_eq!(r.map_err(|r| r.code), Err(RejectCode::FaultStillActive));
        assert_eq!(sm.state(), DaemonState::Faulted);
        let t = sm.handle(
            Event::AckFault {
                active_faults: FaultSet::EMPTY,
            },
            0.5,
        );
        assert_eq!(t.map(|t| t.to), Ok(DaemonState::Idle));
        assert!(sm.latched_faults().is_empty());
    }

    #[test]
    fn estop_keeps_latched_faults() {
        let mut sm = StateMachine::new(0.0);
        let _ = sm.handle(Event::Started, 0.0);
        let _ = sm.handle(Event::EStop, 0.1);
        let t = sm.handle(Event::Fault(FaultKind::Driver), 0.2);
        assert_eq!(
            t.map(|t| (t.from, t.to)),
            Ok((DaemonState::EStop, DaemonState::EStop))
        );
        let t = sm.handle(Event::ResetEStop, 0.3);
        assert_eq!(t.map(|t| t.to), Ok(DaemonState::Faulted));
        assert!(sm.latched_faults().contains(FaultKind::Driver));
    }

    #[test]
    fn rejection_names_event_state_and_code() {
        let mut sm = StateMachine::new(0.0);
        let r = sm.handle(Event::Arm, 0.0).err().map(|r| r.to_string());
        assert_eq!(r.as_deref(), Some("ARM refused in INIT: NOT_STARTED"));
    }
}
