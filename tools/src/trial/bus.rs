//! Talking to hscd over LCM: trial commands and their acknowledgements (matched by `cmd_seq`),
//! the daemon's status, and a watch for faults and E-stops.

use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use hsc_lcmtypes::channels;
use hsc_lcmtypes::hsc::{event_t, status_t, trial_cmd_t};
use lcm::{Lcm, Message, SubscribeOptions, Subscription};

use lcm::utime_now;

/// How long a command may wait for its acknowledgement.
pub const ACK_TIMEOUT: Duration = Duration::from_secs(3);

/// Why the protocol must stop.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Stop {
    /// A fault latched.
    Fault {
        /// The event's fault bits (`wheel_state_t.FAULT_*`).
        flags: i32,
        /// The event's text.
        text: String,
    },
    /// The daemon went to E-stop.
    EStop {
        /// The event's text.
        text: String,
    },
}

impl std::fmt::Display for Stop {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Stop::Fault { flags, text } => write!(f, "daemon fault (flags {flags:#x}): {text}"),
            Stop::EStop { text } => write!(f, "E-stop: {text}"),
        }
    }
}

/// Whether an event means the daemon left the trial path (fault latched, E-stop).
pub fn stop_reason(ev: &event_t) -> Option<Stop> {
    if ev.to_state == status_t::STATE_ESTOP {
        return Some(Stop::EStop {
            text: ev.text.clone(),
        });
    }
    if ev.kind == event_t::KIND_FAULT || ev.to_state == status_t::STATE_FAULTED {
        return Some(Stop::Fault {
            flags: ev.fault_flags,
            text: ev.text.clone(),
        });
    }
    None
}

/// A client of hscd on the bus: sends trial commands with increasing seq, matches their
/// acknowledgements, keeps the latest status and the first fault or E-stop.
pub struct Daemon {
    lcm: Lcm,
    events: Subscription,
    status: Subscription,
    seq: i64,
    /// Daemon-timeline stamps (a held lockstep rehearsal): the newest daemon `utime` this
    /// client acted on; every command is stamped with it (see [`Daemon::command_at`]).
    stamp: Option<i64>,
    /// The first fault or E-stop seen, kept until taken.
    stop: Option<Stop>,
    last_status: Option<status_t>,
}

impl std::fmt::Debug for Daemon {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Daemon").field("seq", &self.seq).finish()
    }
}

/// Fields of a command beyond its code.
#[derive(Debug, Clone, Default)]
pub struct CmdFields {
    /// `trial_cmd_t.CONDITION_*`.
    pub condition: i8,
    /// Safety floor eps, N·m.
    pub epsilon_nm: f64,
    /// `trial_cmd_t.SOLVER_*`.
    pub solver: i8,
    /// B_A of a fixed condition (Z_A(0) of an adaptive one), N·m·s/rad.
    pub fixed_b_a_nms_per_rad: f64,
    /// K_A of a fixed condition (Z_A(0) of an adaptive one), N·m/rad.
    pub fixed_k_a_nm_per_rad: f64,
    /// Participant code.
    pub participant_id: String,
    /// Session id.
    pub session_id: String,
    /// Trial id.
    pub trial_id: i32,
}

impl Daemon {
    /// Open the bus at `url` and subscribe to events (unbounded: none may be lost) and status
    /// (the latest only); the first seq is the wall clock in µs, above any earlier run's.
    pub fn connect(url: &str) -> anyhow::Result<Self> {
        let lcm = Lcm::new(url).with_context(|| format!("opening the bus at {url}"))?;
        let events = lcm
            .subscribe(channels::EVENT.name(), SubscribeOptions::unlimited())
            .context("subscribing to HSC_EVENT")?;
        let status = lcm
            .subscribe(channels::STATUS.name(), SubscribeOptions::latest(1))
            .context("subscribing to HSC_STATUS")?;
        Ok(Self {
            lcm,
            events,
            status,
            // The daemon refuses a seq it has seen: start at the wall clock, like every tool.
            seq: utime_now(),
            stamp: None,
            stop: None,
            last_status: None,
        })
    }

    /// The bus handle (for the trial's other publishers).
    pub fn lcm(&self) -> &Lcm {
        &self.lcm
    }

    /// From now on commands are stamped on the daemon's timeline, not the wall clock (a
    /// rehearsal against `hscd --lockstep-hold --epoch-utime`): utime = the newest daemon
    /// utime acted on, seq = max(last seq + 1, utime). Then, waits (up to `timeout`) until
    /// the daemon answers a CMD_PING, resent every second until it is on the bus, and lets
    /// 0.2 s of daemon time pass so that it publishes a status. Returns the status.
    pub fn start_daemon_clock(&mut self, timeout: Duration) -> anyhow::Result<status_t> {
        self.stamp = Some(0);
        self.seq = 0;
        let deadline = Instant::now() + timeout;
        let f = CmdFields::default();
        loop {
            match self.command_within(trial_cmd_t::CMD_PING, &f, None, Duration::from_secs(1)) {
                Ok(_) => break,
                Err(e) if Instant::now() > deadline => {
                    return Err(e.context("hscd did not answer a PING (is it running?)"));
                }
                Err(_) => {}
            }
        }
        let now = self.stamp.unwrap_or(0);
        self.command_at(trial_cmd_t::CMD_PING, &f, Some(now + 200_000))?;
        self.wait_status(Duration::from_secs(2))
    }

    /// Daemon-timeline stamps: the newest daemon utime acted on.
    pub fn stamp(&self) -> Option<i64> {
        self.stamp
    }

    /// Daemon-timeline stamps: a daemon message with `utime` was acted on.
    pub fn acted_on(&mut self, utime: i64) {
        if let Some(s) = &mut self.stamp {
            *s = (*s).max(utime);
        }
    }

    /// Waits for a fresh HSC_STATUS.
    pub fn wait_status(&mut self, timeout: Duration) -> anyhow::Result<status_t> {
        let deadline = Instant::now() + timeout;
        loop {
            self.drain_events();
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                bail!(
                    "no HSC_STATUS from hscd within {:.1} s (is it running on this bus?)",
                    timeout.as_secs_f64()
                );
            }
            if let Ok(Some(m)) = self
                .status
                .recv_timeout(left.min(Duration::from_millis(50)))
            {
                if let Ok(s) = status_t::decode(&m.data) {
                    self.last_status = Some(s.clone());
                    return Ok(s);
                }
            }
        }
    }

    /// The newest status seen (without waiting).
    pub fn latest_status(&mut self) -> Option<&status_t> {
        while let Ok(Some(m)) = self.status.try_recv() {
            if let Ok(s) = status_t::decode(&m.data) {
                self.last_status = Some(s);
            }
        }
        self.last_status.as_ref()
    }

    fn note(&mut self, ev: &event_t) {
        if self.stop.is_none() {
            self.stop = stop_reason(ev);
        }
    }

    /// Reads queued events; remembers the first fault or E-stop.
    pub fn drain_events(&mut self) {
        while let Ok(Some(m)) = self.events.try_recv() {
            if let Ok(ev) = event_t::decode(&m.data) {
                self.note(&ev);
            }
        }
    }

    /// A fault or E-stop seen since the last call, if any.
    pub fn take_stop(&mut self) -> Option<Stop> {
        self.drain_events();
        self.stop.take()
    }

    /// As [`Daemon::take_stop`], but the stop stays for the next caller.
    pub fn peek_stop(&mut self) -> Option<&Stop> {
        self.drain_events();
        self.stop.as_ref()
    }

    /// Sends one command and waits for its acknowledgement; a rejection is an error with the
    /// daemon's text.
    pub fn command(&mut self, command: i8, f: &CmdFields) -> anyhow::Result<event_t> {
        self.command_at(command, f, None)
    }

    /// [`Daemon::command`] with its utime given (with daemon-timeline stamps: a CMD_PING's
    /// target time; None: the newest daemon utime acted on, or the wall clock).
    pub fn command_at(
        &mut self,
        command: i8,
        f: &CmdFields,
        utime: Option<i64>,
    ) -> anyhow::Result<event_t> {
        self.command_within(command, f, utime, ACK_TIMEOUT)
    }

    fn command_within(
        &mut self,
        command: i8,
        f: &CmdFields,
        utime: Option<i64>,
        timeout: Duration,
    ) -> anyhow::Result<event_t> {
        let utime = match self.stamp {
            Some(stamp) => {
                let u = utime.unwrap_or(stamp);
                self.seq = (self.seq + 1).max(u);
                u
            }
            None => {
                self.seq = self.seq.max(utime_now()) + 1;
                utime.unwrap_or_else(utime_now)
            }
        };
        let seq = self.seq;
        let msg = trial_cmd_t {
            utime,
            seq,
            command,
            condition: f.condition,
            epsilon_nm: f.epsilon_nm,
            solver: f.solver,
            fixed_b_a_nms_per_rad: f.fixed_b_a_nms_per_rad,
            fixed_k_a_nm_per_rad: f.fixed_k_a_nm_per_rad,
            participant_id: f.participant_id.clone(),
            session_id: f.session_id.clone(),
            trial_id: f.trial_id,
            source: "hsc-trial".to_string(),
        };
        channels::TRIAL_CMD
            .publish(&self.lcm, &msg)
            .context("publishing HSC_TRIAL_CMD")?;
        let deadline = Instant::now() + timeout;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            if left.is_zero() {
                bail!(
                    "{} (seq {seq}) was not acknowledged within {:.0} s",
                    command_name(command),
                    timeout.as_secs_f64()
                );
            }
            let Ok(Some(m)) = self.events.recv_timeout(left) else {
                continue;
            };
            let Ok(ev) = event_t::decode(&m.data) else {
                continue;
            };
            self.note(&ev);
            if ev.cmd_seq != seq {
                continue;
            }
            self.acted_on(ev.utime);
            if ev.kind == event_t::KIND_COMMAND_ACCEPTED {
                return Ok(ev);
            }
            bail!(
                "{} rejected by hscd (reason {}): {}",
                command_name(command),
                ev.reason,
                ev.text
            );
        }
    }
}

/// `trial_cmd_t.CMD_*` by name, for messages (`UNKNOWN` otherwise).
pub fn command_name(c: i8) -> &'static str {
    match c {
        trial_cmd_t::CMD_ARM => "ARM",
        trial_cmd_t::CMD_DISARM => "DISARM",
        trial_cmd_t::CMD_START_TRIAL => "START_TRIAL",
        trial_cmd_t::CMD_STOP_TRIAL => "STOP_TRIAL",
        trial_cmd_t::CMD_SET_CONDITION => "SET_CONDITION",
        trial_cmd_t::CMD_ACK_FAULT => "ACK_FAULT",
        trial_cmd_t::CMD_PING => "PING",
        trial_cmd_t::CMD_ESTOP => "ESTOP",
        _ => "UNKNOWN",
    }
}

/// `status_t.STATE_*` by name, for messages.
pub fn state_name(s: i8) -> &'static str {
    match s {
        status_t::STATE_INIT => "INIT",
        status_t::STATE_IDLE => "IDLE",
        status_t::STATE_ARMED => "ARMED",
        status_t::STATE_RUNNING => "RUNNING",
        status_t::STATE_FAULTED => "FAULTED",
        status_t::STATE_ESTOP => "ESTOP",
        _ => "?",
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn faults_and_estops_stop_the_protocol_other_events_do_not() {
        let ev = |kind, to_state| event_t {
            kind,
            to_state,
            fault_flags: 64,
            text: "x".into(),
            ..Default::default()
        };
        assert_eq!(
            stop_reason(&ev(event_t::KIND_FAULT, status_t::STATE_FAULTED)),
            Some(Stop::Fault {
                flags: 64,
                text: "x".into()
            })
        );
        assert!(matches!(
            stop_reason(&ev(event_t::KIND_TRANSITION, status_t::STATE_ESTOP)),
            Some(Stop::EStop { .. })
        ));
        assert!(matches!(
            stop_reason(&ev(event_t::KIND_TRANSITION, status_t::STATE_FAULTED)),
            Some(Stop::Fault { .. })
        ));
        for kind in [
            event_t::KIND_COMMAND_ACCEPTED,
            event_t::KIND_TRIAL_START,
            event_t::KIND_TRIAL_END,
            event_t::KIND_WARNING,
        ] {
            assert_eq!(stop_reason(&ev(kind, status_t::STATE_RUNNING)), None);
        }
    }
}
