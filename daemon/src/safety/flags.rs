//! The limiter flags a safety-stage tick reports (HSC_WHEEL_STATE limiter bits).

/// Which limiters acted on this tick (HSC_WHEEL_STATE limiter flags).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Hash)]
pub struct LimiterFlags(u16);

impl LimiterFlags {
    /// Intent stale: damping only.
    pub const STALE_FALLBACK: LimiterFlags = LimiterFlags(1 << 0);
    /// Requested K_A or B_A outside [0, max].
    pub const IMPEDANCE_CLAMPED: LimiterFlags = LimiterFlags(1 << 1);
    /// Z_A change limited per second.
    pub const IMPEDANCE_RATE: LimiterFlags = LimiterFlags(1 << 2);
    /// Wheel beyond the soft end-stop.
    pub const END_STOP: LimiterFlags = LimiterFlags(1 << 3);
    /// Fade-in still below 1.
    pub const FADE_IN: LimiterFlags = LimiterFlags(1 << 4);
    /// Wheel faster than speed_max.
    pub const SPEED_LIMIT: LimiterFlags = LimiterFlags(1 << 5);
    /// Torque change limited by the slew rate.
    pub const SLEW: LimiterFlags = LimiterFlags(1 << 6);
    /// Torque clipped at ±torque_max.
    pub const CLIP: LimiterFlags = LimiterFlags(1 << 7);

    /// No flag.
    pub const NONE: LimiterFlags = LimiterFlags(0);

    /// Adds flags.
    pub fn insert(&mut self, other: LimiterFlags) {
        self.0 |= other.0;
    }
    /// Adds flags when `cond` holds.
    pub fn set_if(&mut self, cond: bool, other: LimiterFlags) {
        if cond {
            self.insert(other);
        }
    }
    /// Whether every flag of `other` is set.
    pub const fn contains(self, other: LimiterFlags) -> bool {
        self.0 & other.0 == other.0
    }
    /// Wire form.
    pub const fn bits(self) -> u16 {
        self.0
    }
}

impl std::ops::BitOr for LimiterFlags {
    type Output = LimiterFlags;
    fn bitor(self, rhs: LimiterFlags) -> LimiterFlags {
        LimiterFlags(self.0 | rhs.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn limiter_flags_insert_and_contain() {
        let mut f = LimiterFlags::NONE;
        f.set_if(false, LimiterFlags::CLIP);
        assert!(!f.contains(LimiterFlags::CLIP));
        f.set_if(true, LimiterFlags::CLIP);
        f.insert(LimiterFlags::SLEW);
        assert!(f.contains(LimiterFlags::CLIP) && f.contains(LimiterFlags::SLEW));
        assert!(!f.contains(LimiterFlags::END_STOP));
        assert_eq!(f.bits(), 0b1100_0000);
    }
}
