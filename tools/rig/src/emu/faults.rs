//! Link fault injection for the emulator: `--fault KIND@START_S[+DURATION_S]`, times in seconds
//! from the device's first ENABLE (from start-up if it was never enabled). Pure.

use std::str::FromStr;

/// What goes wrong on the link.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum LinkFaultKind {
    /// Outgoing frames are not sent (the host sees sample gaps, then a timeout).
    Drop,
    /// Outgoing frames carry a wrong CRC (the host's CRC threshold).
    Crc,
    /// The firmware hangs: nothing is read or sent; the hardware watchdog still cuts torque.
    Stall,
    /// The USB cable is pulled: the pty disappears and comes back afterwards.
    Unplug,
}

/// One scheduled fault.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ScheduledLinkFault {
    /// What goes wrong.
    pub kind: LinkFaultKind,
    /// Start, s from the first ENABLE.
    pub start_s: f64,
    /// None: for ever.
    pub duration_s: Option<f64>,
}

impl ScheduledLinkFault {
    /// Whether the fault is on at `t_s` (same clock as `start_s`; the end is exclusive).
    pub fn active(&self, t_s: f64) -> bool {
        t_s >= self.start_s && self.duration_s.is_none_or(|d| t_s < self.start_s + d)
    }
}

impl FromStr for ScheduledLinkFault {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        let (kind, when) = s
            .split_once('@')
            .ok_or_else(|| format!("`{s}`: expected KIND@START_S[+DURATION_S]"))?;
        let kind = match kind {
            "drop" => LinkFaultKind::Drop,
            "crc" => LinkFaultKind::Crc,
            "stall" => LinkFaultKind::Stall,
            "unplug" => LinkFaultKind::Unplug,
            k => return Err(format!("`{k}`: fault must be drop, crc, stall or unplug")),
        };
        let (start, dur) = match when.split_once('+') {
            Some((a, b)) => (a, Some(b)),
            None => (when, None),
        };
        let num = |t: &str| {
            t.parse::<f64>()
                .ok()
                .filter(|v| v.is_finite() && *v >= 0.0)
                .ok_or_else(|| format!("`{t}`: expected seconds >= 0"))
        };
        Ok(Self {
            kind,
            start_s: num(start)?,
            duration_s: dur.map(num).transpose()?,
        })
    }
}

/// Which faults are active at `t_s`.
pub fn active(plan: &[ScheduledLinkFault], t_s: f64, kind: LinkFaultKind) -> bool {
    plan.iter().any(|f| f.kind == kind && f.active(t_s))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parse_and_window() {
        let f: ScheduledLinkFault = "crc@1.5+0.25".parse().unwrap_or_else(|e| panic!("{e}"));
        assert_eq!(f.kind, LinkFaultKind::Crc);
        assert!(!f.active(1.49) && f.active(1.5) && f.active(1.7) && !f.active(1.75));
        let g: ScheduledLinkFault = "unplug@2".parse().unwrap_or_else(|e| panic!("{e}"));
        assert!(g.active(1e6) && g.duration_s.is_none());
        for bad in ["crc", "boom@1", "drop@-1", "drop@1+x", "stall@nan"] {
            assert!(bad.parse::<ScheduledLinkFault>().is_err(), "{bad}");
        }
    }
}
