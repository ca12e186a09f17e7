//! The hardware bridge's link statistics as HSC_STATUS `link_*` fields (pure). The simulated
//! set has no link: its statuses keep the schema defaults (0, false).

use hsc_drivers::hardware::LinkStats;
use hsc_lcmtypes::hsc::status_t;

/// Writes a link snapshot into the status; `connected`: the link has no fault condition now.
pub fn fill_link_fields(msg: &mut status_t, s: &LinkStats, connected: bool) {
    let i = |v: u64| i64::try_from(v).unwrap_or(i64::MAX);
    msg.link_connected = connected;
    msg.link_rtt_samples = i(s.rtt_samples);
    // The driver's mean is NaN before the first round trip; the schema says 0 then.
    msg.link_rtt_mean_us = if s.rtt_samples == 0 || !s.rtt_mean_us.is_finite() {
        0.0
    } else {
        s.rtt_mean_us
    };
    msg.link_rtt_last_us = s.rtt_last_us as f64;
    msg.link_rtt_max_us = s.rtt_max_us as f64;
    msg.link_frames_rx = i(s.frames_rx);
    msg.link_frames_tx = i(s.frames_tx);
    msg.link_crc_errors = i(s.crc_errors);
    msg.link_frame_errors = i(s.frame_errors);
    msg.link_missing_samples = i(s.missing_samples);
    msg.link_reconnects = i(s.reconnects);
    msg.link_commands_dropped = i(s.commands_dropped);
    msg.link_fault_events = i(s.fault_events);
}

#[cfg(test)]
mod tests {
    use super::*;

    fn stats() -> LinkStats {
        LinkStats {
            frames_rx: 1000,
            frames_tx: 990,
            crc_errors: 12,
            frame_errors: 3,
            samples: 995,
            missing_samples: 5,
            reconnects: 1,
            rejects: 0,
            commands_dropped: 2,
            rtt_samples: 900,
            rtt_mean_us: 412.5,
            rtt_last_us: 380,
            rtt_max_us: 2100,
            fault_events: 4,
        }
    }

    #[test]
    fn every_link_counter_lands_in_its_field() {
        let mut m = status_t::default();
        fill_link_fields(&mut m, &stats(), true);
        assert!(m.link_connected);
        assert_eq!(
            (m.link_rtt_samples, m.link_rtt_mean_us, m.link_rtt_last_us),
            (900, 412.5, 380.0)
        );
        assert_eq!(m.link_rtt_max_us, 2100.0);
        assert_eq!((m.link_frames_rx, m.link_frames_tx), (1000, 990));
        assert_eq!((m.link_crc_errors, m.link_frame_errors), (12, 3));
        assert_eq!((m.link_missing_samples, m.link_reconnects), (5, 1));
        assert_eq!((m.link_commands_dropped, m.link_fault_events), (2, 4));
    }

    #[test]
    fn no_round_trip_yet_is_zero_not_nan() {
        let mut m = status_t::default();
        let s = LinkStats {
            rtt_samples: 0,
            rtt_mean_us: f64::NAN,
            rtt_last_us: 0,
            rtt_max_us: 0,
            ..stats()
        };
        fill_link_fields(&mut m, &s, false);
        assert_eq!(m.link_rtt_mean_us, 0.0);
        assert!(!m.link_connected);
        // The simulated set publishes the defaults: all zero, not connected.
        let sim = status_t::default();
        assert!(!sim.link_connected && sim.link_rtt_max_us == 0.0 && sim.link_crc_errors == 0);
    }
}
