//! Scheduled fault injection: each fault starts at a rig tick and lasts a number of ticks (or
//! for ever), so a test can say "the encoder drops out at tick 500 for 3 ticks".

use serde::{Deserialize, Serialize};

/// What goes wrong.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Fault {
    /// `Encoder::read` returns an error of kind `Timeout`.
    EncoderDropout,
    /// `Encoder::read` keeps returning the counts it had at the first tick of the window.
    EncoderStuck,
    /// The amplifier trips: commands and `enable` fail with kind `Fault`, torque drops to 0 and
    /// the motor stays disabled after the window until `enable` is called again.
    MotorFault,
    /// `GripForce::read_n` returns an error of kind `OutOfRange`.
    GripOutOfRange,
}

/// One fault: active for `at_tick <= tick < at_tick + duration_ticks`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ScheduledFault {
    /// Which fault.
    pub fault: Fault,
    /// First rig tick (`SimRig::tick`) at which the fault is active.
    pub at_tick: u64,
    /// How many ticks it lasts; absent means until the end of the run.
    #[serde(default)]
    pub duration_ticks: Option<u64>,
}

impl ScheduledFault {
    /// Whether the fault is active at rig tick `tick`.
    pub fn is_active(&self, tick: u64) -> bool {
        tick >= self.at_tick && self.duration_ticks.is_none_or(|d| tick - self.at_tick < d)
    }
}

/// The faults a simulated set is given. In TOML: `[[faults]]` tables with `fault`, `at_tick`
/// and optionally `duration_ticks`.
#[derive(Debug, Clone, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(transparent)]
pub struct FaultPlan(pub Vec<ScheduledFault>);

impl FaultPlan {
    /// No faults.
    pub fn new() -> Self {
        Self::default()
    }

    /// Adds a fault (builder style).
    pub fn with(mut self, fault: Fault, at_tick: u64, duration_ticks: Option<u64>) -> Self {
        self.0.push(ScheduledFault {
            fault,
            at_tick,
            duration_ticks,
        });
        self
    }

    /// Whether any scheduled `fault` is active at `tick`.
    pub fn is_active(&self, fault: Fault, tick: u64) -> bool {
        self.0.iter().any(|f| f.fault == fault && f.is_active(tick))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn window_is_half_open() {
        let f = ScheduledFault {
            fault: Fault::EncoderDropout,
            at_tick: 10,
            duration_ticks: Some(3),
        };
        let active: Vec<u64> = (0..20).filter(|&t| f.is_active(t)).collect();
        assert_eq!(active, vec![10, 11, 12]);
        let forever = ScheduledFault {
            duration_ticks: None,
            ..f
        };
        assert!(!forever.is_active(9) && forever.is_active(10) && forever.is_active(u64::MAX));
        let zero = ScheduledFault {
            duration_ticks: Some(0),
            ..f
        };
        assert!(!zero.is_active(10));
    }

    #[test]
    fn plan_matches_only_its_kind() {
        let plan = FaultPlan::new().with(Fault::MotorFault, 5, Some(1)).with(
            Fault::GripOutOfRange,
            7,
            None,
        );
        assert!(plan.is_active(Fault::MotorFault, 5));
        assert!(!plan.is_active(Fault::MotorFault, 6));
        assert!(!plan.is_active(Fault::EncoderDropout, 5));
        assert!(plan.is_active(Fault::GripOutOfRange, 1000));
    }
}
