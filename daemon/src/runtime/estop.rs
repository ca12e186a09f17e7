//! The loop's side of the E-stop flag ([`Inputs::estop`], raised by the bus on HSC_ESTOP or a
//! CMD_ESTOP trial command, or by a replay at the tick the recorded loop saw it): the loop acts
//! on it once, on the first tick that sees it. A part of `LoopCore`.

use std::sync::atomic::Ordering;

use super::io::Inputs;

/// The E-stop flag as the loop takes it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(super) struct Raised {
    /// The seq of the estop_t or CMD_ESTOP that raised it.
    pub seq: i64,
    /// A CMD_ESTOP on HSC_TRIAL_CMD raised it (not HSC_ESTOP).
    pub via_command: bool,
}

/// Whether the loop has acted on the flag, and a replay's deferred raise.
#[derive(Debug, Default)]
pub(super) struct EStopLatch {
    /// The loop has acted on the flag (which is never lowered).
    seen: bool,
    /// A replay only: the seq of a CMD_ESTOP whose flag the recorded loop saw after this
    /// tick's commands (while it waited inside a lockstep trial), raised there.
    after_commands: Option<i64>,
}

impl EStopLatch {
    /// The flag is up and the loop has not acted on it yet.
    pub(super) fn pending(&self, inputs: &Inputs) -> bool {
        !self.seen && inputs.estop_raised()
    }

    /// The flag, the first time the loop sees it up (then never again).
    pub(super) fn take(&mut self, inputs: &Inputs) -> Option<Raised> {
        if !self.pending(inputs) {
            return None;
        }
        self.seen = true;
        Some(Raised {
            seq: inputs.estop_seq.load(Ordering::Acquire),
            via_command: inputs.estop_via_command.load(Ordering::Acquire),
        })
    }

    /// A replay: raise the flag of CMD_ESTOP `seq` once this tick's commands are applied.
    pub(super) fn raise_after_commands(&mut self, seq: i64) {
        self.after_commands = Some(seq);
    }

    /// This tick's commands are applied: a deferred raise happens now.
    pub(super) fn commands_applied(&mut self, inputs: &Inputs) {
        if let Some(seq) = self.after_commands.take() {
            inputs.raise_estop(seq, true);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_flag_is_taken_once_and_a_deferred_raise_waits_for_the_commands() {
        let inputs = Inputs::default();
        let mut latch = EStopLatch::default();
        assert_eq!(latch.take(&inputs), None);
        latch.raise_after_commands(4);
        assert!(
            !latch.pending(&inputs),
            "deferred until the commands are applied"
        );
        latch.commands_applied(&inputs);
        assert!(latch.pending(&inputs));
        // The first raise is the one named; a later one changes nothing.
        assert!(!inputs.raise_estop(9, false));
        let first = Raised {
            seq: 4,
            via_command: true,
        };
        assert_eq!(latch.take(&inputs), Some(first));
        assert_eq!(latch.take(&inputs), None);
        assert!(!latch.pending(&inputs) && inputs.estop_raised());
    }
}
