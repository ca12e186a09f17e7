//! Trial commands, state-machine events and the HSC_EVENT records they produce. Every command
//! gets exactly one COMMAND_ACCEPTED or COMMAND_REJECTED (echoing its seq); every transition a
//! TRANSITION; every newly latched fault a FAULT; trial boundaries TRIAL_START / TRIAL_END.

use hsc_drivers::DriverSet;
use hsc_lcmtypes::channels::names;

use super::core::LoopCore;
use super::events::LoopEvent;
use super::io::{CommandKind, EventRecord, InputChannel, LoopCommand};
use crate::bus::codes;
use crate::safety::FaultSet;
use crate::state::{DaemonState, Event, RejectCode};

impl<S: DriverSet> LoopCore<S> {
    /// Numbers and pushes one HSC_EVENT record; its wire codes come from
    /// [`codes::event_wire`]. The seq is taken whether or not the queue has room, so an event
    /// dropped there is a gap in event_t.seq (and counted in event_dropped).
    pub(super) fn emit(&mut self, event: LoopEvent) {
        let seq = self.out.next_event_seq();
        let (from, to) = event.states(self.sm.state());
        let w = codes::event_wire(&event);
        let rec = EventRecord {
            seq,
            tick: self.now.tick,
            loop_ns: self.now.ns,
            kind: w.kind,
            from,
            to,
            fault_bits: self.fault_bits(),
            cmd_seq: w.cmd_seq,
            command: w.command,
            reason: w.reason,
            subject: w.subject,
            detail: w.detail,
            trial_id: self.trial.wire_id(),
            condition: self.trial.ctl().condition,
        };
        self.out.event(rec);
    }

    /// Feeds an event to the state machine; publishes the transition (and a trial end when it
    /// leaves Running) and keeps the motor in step. Returns whether it was accepted.
    pub(super) fn handle_event(&mut self, event: Event, why: &'static str) -> bool {
        self.handle_event_result(event, why).is_ok()
    }

    fn handle_event_result(&mut self, event: Event, why: &'static str) -> Result<(), RejectCode> {
        let from = self.sm.state();
        let t = self.sm.handle(event, self.now.s).map_err(|r| r.code)?;
        if t.from != t.to {
            self.emit(LoopEvent::Transition {
                from: t.from,
                to: t.to,
                cause: event.name(),
                why,
            });
        }
        if from == DaemonState::Running && t.to != DaemonState::Running {
            self.end_trial(event.name());
        }
        if !t.to.torque_enabled() {
            self.dev.disable_motor();
        }
        Ok(())
    }

    /// Latches every kind in `faults` not yet latched (one FAULT event each).
    pub(super) fn apply_faults(&mut self, faults: FaultSet) {
        for kind in faults.iter() {
            let before = self.sm.state();
            // A refusal means already latched: no flood of events while a condition persists.
            if let Ok(t) = self.sm.handle(Event::Fault(kind), self.now.s) {
                self.emit(LoopEvent::Fault {
                    from: t.from,
                    to: t.to,
                    kind,
                });
                if t.from != t.to {
                    self.emit(LoopEvent::Transition {
                        from: t.from,
                        to: t.to,
                        cause: "FAULT",
                        why: kind.name(),
                    });
                }
                if before == DaemonState::Running {
                    self.end_trial("FAULT");
                }
                if !t.to.torque_enabled() {
                    self.dev.disable_motor();
                }
            }
        }
    }

    /// Starts the trial at the current tick: sample 0 is now, Z_A(0) per the condition.
    pub(super) fn begin_trial(&mut self, id: i32) {
        self.trial.begin(self.now.tick, self.now.s, id);
        self.world_in.trial_started();
        self.emit(LoopEvent::TrialStart {
            condition: self.trial.ctl().condition,
        });
    }

    fn end_trial(&mut self, why: &'static str) {
        if self.trial.running().is_none() {
            return;
        }
        // Published while the trial still runs (the record carries its id).
        self.emit(LoopEvent::TrialEnd { why });
        self.trial.end();
    }

    /// One trial command from the bus: act on it (or not) and answer it.
    pub(super) fn apply_command(&mut self, mut cmd: LoopCommand) {
        self.out.journal(
            self.now.tick,
            InputChannel::TrialCmd,
            cmd.seq,
            cmd.recv_utime,
        );
        let kind = match cmd.verdict {
            Ok(k) => k,
            Err((reason, why)) => {
                self.answer(&cmd, Err((reason, why)));
                return;
            }
        };
        let result: Result<(), (i16, &'static str)> = match kind {
            CommandKind::Ping => {
                if self.start_advance(cmd.seq, cmd.command, cmd.utime) {
                    // Answered on the tick that reaches its time (`lockstep.rs`).
                    return;
                }
                Ok(())
            }
            CommandKind::EStop => {
                // The bus set the E-stop flag before queueing this command, so normally the
                // flag has already E-stopped the rig at the top of this tick; the direct event
                // covers a command that reached the loop without the flag (in-process use).
                // Accepted from every state, like HSC_ESTOP: an E-stop is never refused.
                self.take_estop();
                if self.sm.state() != DaemonState::EStop {
                    self.handle_event(Event::EStop, names::TRIAL_CMD);
                }
                Ok(())
            }
            CommandKind::Arm => {
                let r = self.command_event(Event::Arm);
                if r.is_ok() {
                    self.reset_world();
                }
                r
            }
            CommandKind::Disarm => self.command_event(Event::Disarm),
            CommandKind::StopTrial => self.command_event(Event::StopTrial),
            CommandKind::AckFault => {
                let r = self.command_event(Event::AckFault {
                    active_faults: self.active_faults,
                });
                if r.is_ok() {
                    self.dev.clear_bits();
                }
                r
            }
            CommandKind::SetCondition => {
                if self.trial.running().is_some() {
                    Err((codes::REASON_TRIAL_ACTIVE, "stop the trial first"))
                } else {
                    self.take_trial_params(&mut cmd);
                    Ok(())
                }
            }
            CommandKind::StartTrial => {
                let r = self.command_event(Event::StartTrial);
                if r.is_ok() {
                    self.take_trial_params(&mut cmd);
                    let id = cmd.params.map_or(0, |p| p.trial_id);
                    self.reset_world();
                    self.begin_trial(id);
                }
                r
            }
        };
        if kind == CommandKind::Arm && result.is_ok() {
            self.enable_motor_if_needed();
        }
        self.answer(&cmd, result);
        // A refused START_TRIAL still carries its controller: hand it back to be freed.
        if let Some(unused) = cmd.controller.take() {
            self.retire(unused);
        }
    }

    /// Passes a controller to the bus side to be freed (never on the RT thread); if that queue
    /// is somehow full, it is leaked rather than freed here (bounded: one per command).
    fn retire(&self, c: Box<hsc_control::Controller>) {
        if let Err(c) = self.shared.inputs.retired.push(c) {
            std::mem::forget(c);
        }
    }

    /// A state-machine event on behalf of a command.
    fn command_event(&mut self, event: Event) -> Result<(), (i16, &'static str)> {
        self.handle_event_result(event, names::TRIAL_CMD)
            .map_err(|code| (codes::reject_reason(code), code.name()))
    }

    /// Condition, eps, solver, fixed Z_A and the controller built for them by the bus.
    fn take_trial_params(&mut self, cmd: &mut LoopCommand) {
        if let Some(p) = &cmd.params {
            self.trial.take_params(p);
        }
        if let Some(new) = cmd.controller.take() {
            let old = self.mpc.replace(new);
            self.retire(old);
        }
    }

    fn answer(&mut self, cmd: &LoopCommand, result: Result<(), (i16, &'static str)>) {
        self.answer_parts(cmd.seq, cmd.command, result);
    }

    /// The COMMAND_ACCEPTED / COMMAND_REJECTED event for command `seq` (wire code `command`).
    pub(super) fn answer_parts(
        &mut self,
        seq: i64,
        command: i8,
        result: Result<(), (i16, &'static str)>,
    ) {
        self.emit(match result {
            Ok(()) => LoopEvent::CommandAccepted {
                cmd_seq: seq,
                command,
            },
            Err((reason, why)) => LoopEvent::CommandRejected {
                cmd_seq: seq,
                command,
                reason,
                why,
            },
        });
    }
}
