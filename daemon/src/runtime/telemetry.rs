//! The loop's outputs: the records it pushes toward the publisher (wheel states, authority
//! steps, events, statuses, the input journal), in the clock's mode, and the decimation grid
//! wheel states and statuses fall on. A part of [`super::LoopCore`] of its own, so that the
//! loop can journal an input while another part of it (the world inputs) is borrowed to take
//! that input off its queue.

use std::sync::Arc;

use super::clock::ClockMode;
use super::io::{
    AppliedRecord, AuthorityRecord, EventRecord, InputChannel, Shared, StatusRecord, WheelRecord,
};

/// The output side of the loop.
#[derive(Debug)]
pub(super) struct Telemetry {
    shared: Arc<Shared>,
    /// Manual clock: a full queue applies back-pressure instead of dropping.
    wait: bool,
    /// Wheel states every this many ticks.
    wheel_every: u64,
    /// Statuses every this many ticks.
    status_every: u64,
    /// The tick decimation counts from: 0, or under lockstep the tick of the last world
    /// reset, so what is published of a trial does not depend on the tick it started on.
    origin: u64,
    /// The seq of the next HSC_EVENT / HSC_STATUS record (given here, not by the publisher, so
    /// that a record dropped on a full queue leaves a gap on the bus).
    event_seq: i64,
    status_seq: i64,
}

impl Telemetry {
    /// Outputs into `shared`'s queues in `mode`, wheel states every `wheel_every` ticks and
    /// statuses every `status_every` (both at least 1).
    pub(super) fn new(
        shared: Arc<Shared>,
        mode: ClockMode,
        wheel_every: u64,
        status_every: u64,
    ) -> Self {
        Self {
            shared,
            wait: mode.is_manual(),
            wheel_every: wheel_every.max(1),
            status_every: status_every.max(1),
            origin: 0,
            event_seq: 0,
            status_seq: 0,
        }
    }

    /// The next HSC_EVENT record's seq (taken: the one after is one more).
    pub(super) fn next_event_seq(&mut self) -> i64 {
        let seq = self.event_seq;
        self.event_seq += 1;
        seq
    }

    /// The next HSC_STATUS record's seq (taken).
    pub(super) fn next_status_seq(&mut self) -> i64 {
        let seq = self.status_seq;
        self.status_seq += 1;
        seq
    }

    /// Numbering goes on from these seqs (a mid-session replay).
    pub(super) fn resume_seqs(&mut self, event_seq: i64, status_seq: i64) {
        self.event_seq = event_seq;
        self.status_seq = status_seq;
    }

    /// The clock the loop runs on is of `mode`.
    pub(super) fn set_mode(&mut self, mode: ClockMode) {
        self.wait = mode.is_manual();
    }

    /// The loop runs on the manual clock (outputs wait; input ages are daemon time).
    pub(super) fn manual(&self) -> bool {
        self.wait
    }

    /// Decimation counts from `tick` on (a lockstep world reset).
    pub(super) fn restart_decimation(&mut self, tick: u64) {
        self.origin = tick;
    }

    fn since_origin(&self, tick: u64) -> u64 {
        tick.saturating_sub(self.origin)
    }

    /// A wheel state is published at `tick`.
    pub(super) fn wheel_due(&self, tick: u64) -> bool {
        self.since_origin(tick) % self.wheel_every == 0
    }

    /// A status is published at `tick`.
    pub(super) fn status_due(&self, tick: u64) -> bool {
        self.since_origin(tick) % self.status_every == 0
    }

    /// Queues a wheel state.
    pub(super) fn wheel(&self, rec: WheelRecord) {
        self.shared.outputs.push_wheel(rec, self.wait);
    }

    /// Queues an authority step.
    pub(super) fn authority(&self, rec: AuthorityRecord) {
        self.shared.outputs.push_authority(rec, self.wait);
    }

    /// Queues an event.
    pub(super) fn event(&self, rec: EventRecord) {
        self.shared.outputs.push_event(rec, self.wait);
    }

    /// Queues a status.
    pub(super) fn status(&self, rec: StatusRecord) {
        self.shared.outputs.push_status(rec, self.wait);
    }

    /// The input journal's record: input `seq` on `channel` (bus receive time `recv_utime`)
    /// took effect, or was taken off its queue, at `tick` (a replay feeds it there).
    pub(super) fn journal(&self, tick: u64, channel: InputChannel, seq: i64, recv_utime: i64) {
        let rec = AppliedRecord {
            tick,
            channel,
            seq,
            recv_utime,
        };
        self.shared.outputs.push_applied(rec, self.wait);
    }
}
