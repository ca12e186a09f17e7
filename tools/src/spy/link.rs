//! The serial bridge link from a decoded `hsc.status_t` (its `link_*` fields): the TUI header's
//! link line and the `link` object of `--once --json`.
//!
//! hscd fills the `link_*` fields only with the hardware driver set; the simulated set leaves
//! them all 0/false. So a status "has a link" when its driver is `hardware`, or when the link
//! says it is connected or has moved frames (a hardware set under another name, an older hscd).
//! Without a link there is nothing to show: no header line, and `link` is `null` in JSON
//! (rather than an object of zeros that reads like a dead cable).

use serde_json::{Map, Value as Json};

use crate::schema::{StructValue, Value};

/// The `driver` name hscd publishes for the hardware driver set.
pub const HARDWARE_DRIVER: &str = "hardware";

/// The prefix of every link field in `status_t`.
const PREFIX: &str = "link_";

/// What the header shows of the link.
#[derive(Debug, Clone, PartialEq)]
pub struct LinkSummary {
    /// The link is healthy (handshake done, samples arriving, no CRC-error burst).
    pub connected: bool,
    /// Command round trips measured (command sent → first sample reporting it applied).
    pub rtt_samples: i64,
    /// Mean round trip, µs (0 before the first).
    pub rtt_mean_us: f64,
    /// Latest round trip, µs.
    pub rtt_last_us: f64,
    /// Largest round trip, µs.
    pub rtt_max_us: f64,
    /// Frames received from the device.
    pub frames_rx: i64,
    /// Frames sent to the device.
    pub frames_tx: i64,
    /// Received frames dropped for a CRC mismatch.
    pub crc_errors: i64,
    /// Received frames dropped for anything else (COBS, length, type, overlong).
    pub frame_errors: i64,
    /// Samples lost by the device's sample sequence numbers.
    pub missing_samples: i64,
    /// Reconnections after the device went away.
    pub reconnects: i64,
    /// Commands the control loop could not queue to the link.
    pub commands_dropped: i64,
    /// Link faults raised (timeouts, CRC bursts, disconnects, device-reported faults).
    pub fault_events: i64,
}

/// Whether this status reports a link at all (see the module docs).
pub fn has_link(s: &StructValue) -> bool {
    let int = |n: &str| s.get(n).and_then(Value::as_i64).unwrap_or(0);
    matches!(s.get("driver"), Some(Value::Str(d)) if d == HARDWARE_DRIVER)
        || matches!(s.get("link_connected"), Some(Value::Bool(true)))
        || int("link_frames_rx") > 0
        || int("link_frames_tx") > 0
}

impl LinkSummary {
    /// The link of a decoded status, `None` when it has none. Fields missing from the schema
    /// (an older one from `--types`) read as 0/false.
    pub fn from_status(v: &Value) -> Option<Self> {
        let s = v.as_struct().filter(|s| has_link(s))?;
        let int = |n: &str| s.get(n).and_then(Value::as_i64).unwrap_or(0);
        let float = |n: &str| s.get(n).and_then(Value::as_f64).unwrap_or(0.0);
        Some(Self {
            connected: matches!(s.get("link_connected"), Some(Value::Bool(true))),
            rtt_samples: int("link_rtt_samples"),
            rtt_mean_us: float("link_rtt_mean_us"),
            rtt_last_us: float("link_rtt_last_us"),
            rtt_max_us: float("link_rtt_max_us"),
            frames_rx: int("link_frames_rx"),
            frames_tx: int("link_frames_tx"),
            crc_errors: int("link_crc_errors"),
            frame_errors: int("link_frame_errors"),
            missing_samples: int("link_missing_samples"),
            reconnects: int("link_reconnects"),
            commands_dropped: int("link_commands_dropped"),
            fault_events: int("link_fault_events"),
        })
    }

    /// `connected  rtt mean 812 / last 790 / max 2400 µs (1500 round trips)  frames rx 12000 /
    /// tx 11990  errors crc 0 / frame 0`, then the rarer counters only when they are not 0
    /// (`missing 3  reconnects 1  cmd dropped 2  faults 1`), so a problem stands out.
    pub fn line(&self) -> String {
        let state = if self.connected {
            "connected"
        } else {
            "DISCONNECTED"
        };
        let rtt = if self.rtt_samples > 0 {
            format!(
                "rtt mean {:.0} / last {:.0} / max {:.0} µs ({} round trips)",
                self.rtt_mean_us, self.rtt_last_us, self.rtt_max_us, self.rtt_samples
            )
        } else {
            "rtt none measured yet".to_owned()
        };
        let mut line = format!(
            "{state}  {rtt}  frames rx {} / tx {}  errors crc {} / frame {}",
            self.frames_rx, self.frames_tx, self.crc_errors, self.frame_errors
        );
        for (name, n) in [
            ("missing", self.missing_samples),
            ("reconnects", self.reconnects),
            ("cmd dropped", self.commands_dropped),
            ("faults", self.fault_events),
        ] {
            if n != 0 {
                line.push_str(&format!("  {name} {n}"));
            }
        }
        line
    }
}

/// The `link` object of `--once --json`: every `link_*` field of the status with the prefix
/// dropped (`connected`, `rtt_mean_us`, `frames_rx`, …), so a link field added to the schema
/// shows up without a change here; `null` without a status or without a link.
pub fn link_json(status: Option<&Value>) -> Json {
    let Some(s) = status.and_then(Value::as_struct).filter(|s| has_link(s)) else {
        return Json::Null;
    };
    let fields: Map<String, Json> = s
        .fields
        .iter()
        .filter_map(|(name, v)| Some((name.strip_prefix(PREFIX)?.to_owned(), v.to_json())))
        .collect();
    Json::Object(fields)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schema::Registry;
    use hsc_lcmtypes::{Message, hsc::status_t};

    fn decoded(msg: &status_t) -> Value {
        let reg = Registry::hsc().unwrap_or_default();
        let bytes = msg.encode().unwrap_or_default();
        match reg.decode(&bytes) {
            Ok((_, v)) => v,
            Err(e) => panic!("decoding a status_t: {e:?}"),
        }
    }

    fn hardware() -> status_t {
        status_t {
            driver: HARDWARE_DRIVER.into(),
            link_connected: true,
            link_rtt_samples: 1500,
            link_rtt_mean_us: 812.4,
            link_rtt_last_us: 790.0,
            link_rtt_max_us: 2400.6,
            link_frames_rx: 12_000,
            link_frames_tx: 11_990,
            link_crc_errors: 4,
            link_frame_errors: 2,
            ..Default::default()
        }
    }

    #[test]
    fn the_simulated_set_has_no_link() {
        let sim = decoded(&status_t {
            driver: "sim".into(),
            ..Default::default()
        });
        assert_eq!(LinkSummary::from_status(&sim), None);
        assert_eq!(link_json(Some(&sim)), Json::Null);
        assert_eq!(link_json(None), Json::Null);
    }

    #[test]
    fn a_link_shows_under_another_driver_name_once_it_moves_frames() {
        let moving = decoded(&status_t {
            driver: "serial".into(),
            link_frames_tx: 1,
            ..Default::default()
        });
        let link = LinkSummary::from_status(&moving);
        assert_eq!(link.map(|l| l.frames_tx), Some(1));
        let connected = decoded(&status_t {
            link_connected: true,
            ..Default::default()
        });
        assert!(LinkSummary::from_status(&connected).is_some_and(|l| l.connected));
    }

    #[test]
    fn header_line_of_a_healthy_link() {
        let link = LinkSummary::from_status(&decoded(&hardware()));
        let Some(link) = link else {
            panic!("a hardware status has a link")
        };
        assert_eq!(
            link.line(),
            "connected  rtt mean 812 / last 790 / max 2401 µs (1500 round trips)  \
             frames rx 12000 / tx 11990  errors crc 4 / frame 2"
        );
    }

    #[test]
    fn header_line_of_a_troubled_link_names_the_rare_counters() {
        let msg = status_t {
            link_connected: false,
            link_rtt_samples: 0,
            link_missing_samples: 3,
            link_reconnects: 1,
            link_fault_events: 7,
            ..hardware()
        };
        let link = LinkSummary::from_status(&decoded(&msg));
        let Some(link) = link else {
            panic!("a hardware status has a link")
        };
        assert_eq!(
            link.line(),
            "DISCONNECTED  rtt none measured yet  frames rx 12000 / tx 11990  \
             errors crc 4 / frame 2  missing 3  reconnects 1  faults 7"
        );
    }

    #[test]
    fn json_has_every_link_field_without_the_prefix() {
        let j = link_json(Some(&decoded(&status_t {
            link_commands_dropped: 9,
            ..hardware()
        })));
        assert_eq!(j["connected"], true);
        assert_eq!(j["rtt_samples"], 1500);
        assert_eq!(j["rtt_mean_us"], 812.4);
        assert_eq!(j["rtt_last_us"], 790.0);
        assert_eq!(j["rtt_max_us"], 2400.6);
        assert_eq!(j["frames_rx"], 12_000);
        assert_eq!(j["frames_tx"], 11_990);
        assert_eq!(j["crc_errors"], 4);
        assert_eq!(j["frame_errors"], 2);
        assert_eq!(j["missing_samples"], 0);
        assert_eq!(j["commands_dropped"], 9);
        // Exactly the schema's link_* fields, nothing else of the status.
        let Some(obj) = j.as_object() else {
            panic!("not an object: {j}")
        };
        let all = decoded(&status_t::default());
        let want = all.as_struct().map_or(0, |s| {
            s.fields
                .iter()
                .filter(|(n, _)| n.starts_with(PREFIX))
                .count()
        });
        assert!(want >= 13, "status_t lost link fields ({want})");
        assert_eq!(obj.len(), want, "{j}");
        assert!(!obj.contains_key("driver"));
    }
}
