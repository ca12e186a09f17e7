//! Fault kinds and the fault set (a leaf: std only). The state machine latches them
//! (`crate::state`), the safety stage and the loop detect them (`crate::safety`,
//! `crate::runtime`), the bus publishes their bits (`crate::bus::codes`); none of those is
//! needed to name a fault, so this module imports none of them.

use std::fmt;

/// Why torque was cut. Faults latch in the state machine until acknowledged.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
#[repr(u8)]
pub enum FaultKind {
    /// A NaN or infinite value in a safety-stage input.
    NanInput = 0,
    /// A finite but impossible input: dt outside (0, MAX_DT_S], time going backwards, negative age.
    InvalidInput = 1,
    /// The torque computed from finite inputs overflowed (huge values).
    NanOutput = 2,
    /// No encoder sample within `watchdog.encoder_timeout_s`.
    EncoderTimeout = 3,
    /// |wheel angle| beyond `limits.angle_fault_rad`.
    AngleLimit = 4,
    /// No grip-force sample within `watchdog.grip_timeout_s` (reported by the loop).
    GripTimeout = 5,
    /// A driver reported an error (reported by the loop).
    Driver = 6,
    /// The hardware bridge missed its heartbeat (reported by the loop).
    BridgeLost = 7,
    /// The loop missed its deadlines beyond tolerance (reported by the loop).
    Overrun = 8,
}

impl FaultKind {
    /// Every kind, in bit order.
    pub const ALL: [FaultKind; 9] = [
        FaultKind::NanInput,
        FaultKind::InvalidInput,
        FaultKind::NanOutput,
        FaultKind::EncoderTimeout,
        FaultKind::AngleLimit,
        FaultKind::GripTimeout,
        FaultKind::Driver,
        FaultKind::BridgeLost,
        FaultKind::Overrun,
    ];

    /// Bit in [`FaultSet::bits`].
    pub const fn bit(self) -> u16 {
        1 << (self as u8)
    }

    /// Upper-case name used on the bus.
    pub const fn name(self) -> &'static str {
        match self {
            FaultKind::NanInput => "NAN_INPUT",
            FaultKind::InvalidInput => "INVALID_INPUT",
            FaultKind::NanOutput => "NAN_OUTPUT",
            FaultKind::EncoderTimeout => "ENCODER_TIMEOUT",
            FaultKind::AngleLimit => "ANGLE_LIMIT",
            FaultKind::GripTimeout => "GRIP_TIMEOUT",
            FaultKind::Driver => "DRIVER",
            FaultKind::BridgeLost => "BRIDGE_LOST",
            FaultKind::Overrun => "OVERRUN",
        }
    }
}

impl fmt::Display for FaultKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// A set of [`FaultKind`]s.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct FaultSet(u16);

impl FaultSet {
    /// No fault.
    pub const EMPTY: FaultSet = FaultSet(0);

    /// The set holding one kind.
    pub const fn only(kind: FaultKind) -> Self {
        FaultSet(kind.bit())
    }
    /// Adds a kind.
    pub fn insert(&mut self, kind: FaultKind) {
        self.0 |= kind.bit();
    }
    /// Whether the kind is present.
    pub const fn contains(self, kind: FaultKind) -> bool {
        self.0 & kind.bit() != 0
    }
    /// Whether no kind is present.
    pub const fn is_empty(self) -> bool {
        self.0 == 0
    }
    /// Union.
    pub const fn union(self, other: FaultSet) -> FaultSet {
        FaultSet(self.0 | other.0)
    }
    /// The lowest-numbered kind present.
    pub fn first(self) -> Option<FaultKind> {
        self.iter().next()
    }
    /// The kinds present, in bit order.
    pub fn iter(self) -> impl Iterator<Item = FaultKind> {
        FaultKind::ALL
            .into_iter()
            .filter(move |k| self.contains(*k))
    }
    /// Wire form.
    pub const fn bits(self) -> u16 {
        self.0
    }
}

impl fmt::Display for FaultSet {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let names: Vec<&str> = self.iter().map(FaultKind::name).collect();
        f.write_str(&names.join("|"))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fault_bits_are_distinct_and_round_trip() {
        let mut all = FaultSet::EMPTY;
        for k in FaultKind::ALL {
            assert!(!all.contains(k));
            all.insert(k);
        }
        assert_eq!(all.iter().collect::<Vec<_>>(), FaultKind::ALL.to_vec());
        assert_eq!(all.bits(), (1 << FaultKind::ALL.len()) - 1);
        let s = FaultSet::only(FaultKind::AngleLimit).union(FaultSet::only(FaultKind::NanInput));
        assert_eq!(s.first(), Some(FaultKind::NanInput));
        assert_eq!(s.to_string(), "NAN_INPUT|ANGLE_LIMIT");
    }
}
