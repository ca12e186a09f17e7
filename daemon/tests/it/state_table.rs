//! The state machine against its table: every (state, event) pair, the allowed-transition
//! matrix, and random event sequences.

use hsc_daemon::safety::{FaultKind, FaultSet};
use hsc_daemon::state::{DaemonState, Event, RejectCode, StateMachine, is_allowed};
use proptest::prelude::*;

use DaemonState::*;

/// A machine brought into `state` through the public API. Faulted holds a latched DRIVER fault.
fn machine_in(state: DaemonState) -> StateMachine {
    let mut sm = StateMachine::new(0.0);
    let path: &[Event] = match state {
        Init => &[],
        Idle => &[Event::Started],
        Armed => &[Event::Started, Event::Arm],
        Running => &[Event::Started, Event::Arm, Event::StartTrial],
        Faulted => &[Event::Started, Event::Fault(FaultKind::Driver)],
        EStop => &[Event::Started, Event::EStop],
    };
    for e in path {
        assert!(sm.handle(*e, 0.0).is_ok(), "setup {e:?}");
    }
    assert_eq!(sm.state(), state);
    sm
}

const CLEAR: Event = Event::AckFault {
    active_faults: FaultSet::EMPTY,
};
const ACTIVE: Event = Event::AckFault {
    active_faults: FaultSet::only(FaultKind::AngleLimit),
};
const FRESH_FAULT: Event = Event::Fault(FaultKind::NanInput);
const SAME_FAULT: Event = Event::Fault(FaultKind::Driver);

const EVENTS: [Event; 11] = [
    Event::Started,
    Event::Arm,
    Event::StartTrial,
    Event::StopTrial,
    Event::Disarm,
    FRESH_FAULT,
    SAME_FAULT,
    CLEAR,
    ACTIVE,
    Event::EStop,
    Event::ResetEStop,
];

type Want = Result<DaemonState, RejectCode>;

fn expected(state: DaemonState) -> [Want; 11] {
    use RejectCode::*;
    match state {
        Init => [
            Ok(Idle),
            Err(NotStarted),
            Err(NotStarted),
            Err(NotStarted),
            Err(NotStarted),
            Ok(Faulted),
            Ok(Faulted),
            Err(NoFault),
            Err(NoFault),
            Ok(EStop),
            Err(NotEStopped),
        ],
        Idle => [
            Err(AlreadyStarted),
            Ok(Armed),
            Err(NotArmed),
            Err(NoTrialRunning),
            Err(NotArmed),
            Ok(Faulted),
            Ok(Faulted),
            Err(NoFault),
            Err(NoFault),
            Ok(EStop),
            Err(NotEStopped),
        ],
        Armed => [
            Err(AlreadyStarted),
            Err(AlreadyArmed),
            Ok(Running),
            Err(NoTrialRunning),
            Ok(Idle),
            Ok(Faulted),
            Ok(Faulted),
            Err(NoFault),
            Err(NoFault),
            Ok(EStop),
            Err(NotEStopped),
        ],
        Running => [
            Err(AlreadyStarted),
            Err(AlreadyArmed),
            Err(TrialAlreadyRunning),
            Ok(Armed),
            Ok(Idle),
            Ok(Faulted),
            Ok(Faulted),
            Err(NoFault),
            Err(NoFault),
            Ok(EStop),
            Err(NotEStopped),
        ],
        Faulted => [
            Err(FaultLatched),
            Err(FaultLatched),
            Err(FaultLatched),
            Err(FaultLatched),
            Err(FaultLatched),
            Ok(Faulted),
            Err(FaultAlreadyLatched),
            Ok(Idle),
            Err(FaultStillActive),
            Ok(EStop),
            Err(NotEStopped),
        ],
        EStop => [
            Err(EStopActive),
            Err(EStopActive),
            Err(EStopActive),
            Err(EStopActive),
            Err(EStopActive),
            Ok(EStop),
            Ok(EStop),
            Err(EStopActive),
            Err(EStopActive),
            Err(AlreadyEStopped),
            Ok(Idle),
        ],
    }
}

#[test]
fn every_state_event_pair_matches_the_table() {
    for state in DaemonState::ALL {
        for (event, want) in EVENTS.iter().zip(expected(state)) {
            let mut sm = machine_in(state);
            let got = sm.handle(*event, 7.0);
            match (got, want) {
                (Ok(t), Ok(to)) => {
                    assert_eq!((t.from, t.to, t.reason, t.at_s), (state, to, *event, 7.0));
                    assert!(
                        is_allowed(t.from, t.to),
                        "{state} -> {to} taken but not allowed"
                    );
                    assert_eq!(sm.state(), to);
                    assert_eq!(sm.entered_at_s(), 7.0);
                }
                (Err(r), Err(code)) => {
                    assert_eq!((r.state, r.event, r.code), (state, *event, code));
                    assert_eq!(
                        sm.state(),
                        state,
                        "a rejected event must not change the state"
                    );
                    assert_eq!(sm.entered_at_s(), 0.0);
                }
                (got, want) => panic!("{state} + {event:?}: got {got:?}, want {want:?}"),
            }
        }
    }
}

#[test]
fn allowed_transition_matrix() {
    // Rows: from, columns: to, in DaemonState::ALL order (Init Idle Armed Running Faulted EStop).
    const M: [[bool; 6]; 6] = [
        [false, true, false, false, true, true],
        [false, false, true, false, true, true],
        [false, true, false, true, true, true],
        [false, true, true, false, true, true],
        [false, true, false, false, true, true],
        [false, true, false, false, true, true],
    ];
    for (i, from) in DaemonState::ALL.into_iter().enumerate() {
        for (j, to) in DaemonState::ALL.into_iter().enumerate() {
            assert_eq!(is_allowed(from, to), M[i][j], "{from} -> {to}");
        }
    }
}

#[test]
fn estop_is_reachable_from_every_state() {
    for state in DaemonState::ALL {
        let mut sm = machine_in(state);
        let _ = sm.handle(Event::EStop, 1.0);
        assert_eq!(sm.state(), EStop, "from {state}");
    }
}

fn any_event() -> impl Strategy<Value = Event> {
    let kind = (0..FaultKind::ALL.len()).prop_map(|i| FaultKind::ALL[i]);
    let faults = proptest::collection::vec(kind.clone(), 0..3).prop_map(|ks| {
        let mut s = FaultSet::EMPTY;
        for k in ks {
            s.insert(k);
        }
        s
    });
    prop_oneof![
        Just(Event::Started),
        Just(Event::Arm),
        Just(Event::StartTrial),
        Just(Event::StopTrial),
        Just(Event::Disarm),
        kind.prop_map(Event::Fault),
        faults.prop_map(|active_faults| Event::AckFault { active_faults }),
        Just(Event::EStop),
        Just(Event::ResetEStop),
    ]
}

proptest! {
    #[test]
    fn every_transition_taken_is_in_the_table(events in proptest::collection::vec(any_event(), 0..200)) {
        let mut sm = StateMachine::new(0.0);
        for (i, e) in events.into_iter().enumerate() {
            let before = sm.state();
            match sm.handle(e, i as f64) {
                Ok(t) => {
                    prop_assert!(is_allowed(t.from, t.to), "{:?}", t);
                    prop_assert_eq!(t.from, before);
                }
                Err(r) => prop_assert_eq!(sm.state(), r.state),
            }
            // A latched fault only exists in Faulted or EStop, and Faulted always has one.
            let latched = !sm.latched_faults().is_empty();
            prop_assert!(!latched || matches!(sm.state(), Faulted | EStop));
            prop_assert!(sm.state() != Faulted || latched);
            // E-stop always wins.
            if e == Event::EStop {
                prop_assert_eq!(sm.state(), EStop);
            }
        }
    }
}
