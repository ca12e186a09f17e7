//! The daemon's health from a decoded `hsc.status_t`, as the TUI header shows it: state and
//! latched faults by name, loop timing.

use hsc_lcmtypes::hsc::{status_t, wheel_state_t};

use crate::schema::{StructValue, Value};

/// `status_t.STATE_*` by value.
pub fn state_name(state: i64) -> &'static str {
    const STATES: [(i8, &str); 6] = [
        (status_t::STATE_INIT, "INIT"),
        (status_t::STATE_IDLE, "IDLE"),
        (status_t::STATE_ARMED, "ARMED"),
        (status_t::STATE_RUNNING, "RUNNING"),
        (status_t::STATE_FAULTED, "FAULTED"),
        (status_t::STATE_ESTOP, "ESTOP"),
    ];
    STATES
        .iter()
        .find(|(v, _)| i64::from(*v) == state)
        .map_or("?", |(_, n)| n)
}

/// The names of the `wheel_state_t.FAULT_*` bits set in `flags` (unknown bits as `bitN`).
pub fn fault_names(flags: i64) -> Vec<String> {
    const FAULTS: [(i32, &str); 11] = [
        (wheel_state_t::FAULT_ENCODER, "ENCODER"),
        (wheel_state_t::FAULT_MOTOR, "MOTOR"),
        (wheel_state_t::FAULT_GRIP, "GRIP"),
        (wheel_state_t::FAULT_STALE_INTENT, "STALE_INTENT"),
        (wheel_state_t::FAULT_NAN_INPUT, "NAN_INPUT"),
        (wheel_state_t::FAULT_WATCHDOG, "WATCHDOG"),
        (wheel_state_t::FAULT_OVERRUN, "OVERRUN"),
        (wheel_state_t::FAULT_OVERSPEED, "OVERSPEED"),
        (wheel_state_t::FAULT_ANGLE_LIMIT, "ANGLE_LIMIT"),
        (wheel_state_t::FAULT_SOLVER, "SOLVER"),
        (wheel_state_t::FAULT_DRIVER, "DRIVER"),
    ];
    (0..32)
        .filter(|bit| flags & (1 << bit) != 0)
        .map(|bit| {
            FAULTS
                .iter()
                .find(|(v, _)| i64::from(*v) == 1 << bit)
                .map_or_else(|| format!("bit{bit}"), |(_, n)| (*n).to_owned())
        })
        .collect()
}

/// `status_t`'s per-output drop counters and the names the header gives them.
pub const DROP_FIELDS: [(&str, &str); 5] = [
    ("wheel_state_dropped", "wheel_state"),
    ("authority_dropped", "authority"),
    ("event_dropped", "event"),
    ("status_dropped", "status"),
    ("journal_dropped", "journal"),
];

/// What `status_t.realtime_flags` says, for the header: `off` (not requested), the grants
/// (`FIFO|MLOCK|SLACK|PREFAULT|PINNED|SPIN`), and `FIFO refused` when `--realtime` was asked
/// for but SCHED_FIFO was not granted (the rig then runs with ordinary scheduling).
pub fn realtime_names(flags: i64) -> String {
    const GRANTS: [(i32, &str); 6] = [
        (status_t::RT_SCHED_FIFO, "FIFO"),
        (status_t::RT_MLOCKALL, "MLOCK"),
        (status_t::RT_TIMER_SLACK, "SLACK"),
        (status_t::RT_PREFAULT, "PREFAULT"),
        (status_t::RT_CPU_PINNED, "PINNED"),
        (status_t::RT_SPIN, "SPIN"),
    ];
    let has = |bit: i32| flags & i64::from(bit) != 0;
    let mut names: Vec<&str> = GRANTS
        .iter()
        .filter(|(bit, _)| has(*bit))
        .map(|(_, n)| *n)
        .collect();
    if has(status_t::RT_REQUESTED) && !has(status_t::RT_SCHED_FIFO) {
        names.push("FIFO refused");
    }
    if names.is_empty() {
        "off".to_owned()
    } else {
        names.join("|")
    }
}

/// What the header shows of one status message.
#[derive(Debug, Clone, PartialEq)]
pub struct StatusSummary {
    /// The daemon state's name (`RUNNING`, …).
    pub state: &'static str,
    /// Names of the latched fault bits (empty: none).
    pub faults: Vec<String>,
    /// Control-loop tick.
    pub tick: i64,
    /// Configured loop period, µs (NaN when the schema lacks it).
    pub period_us: f64,
    /// Tick lateness, median, µs.
    pub lateness_p50_us: f64,
    /// Tick lateness, 99th percentile, µs.
    pub lateness_p99_us: f64,
    /// Tick lateness, maximum, µs.
    pub lateness_max_us: f64,
    /// Ticks whose work did not finish before the next deadline, cumulative.
    pub overruns: i64,
    /// Ticks that woke later than the lateness limit, cumulative.
    pub late_ticks: i64,
    /// Output records hscd dropped on a full queue, per output (`status_t.*_dropped`), in the
    /// order of [`DROP_FIELDS`]; all 0 for a status from before those fields.
    pub dropped: [i64; 5],
    /// `status_t.realtime_flags`.
    pub realtime_flags: i64,
    /// The driver set in use (`sim`, `hardware`, …).
    pub driver: String,
    /// hscd's version.
    pub version: String,
    /// The driving world's inputs (HSC_ROAD_TORQUE, HSC_SIM_HUMAN) as hscd took them.
    pub world: WorldInputs,
}

/// What hscd says of the driving world's inputs (`status_t.road_torque_*`, `sim_human_*`).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct WorldInputs {
    /// The road torque τ_V in use on the status's tick (after gain, clip and stale fade), N·m.
    pub road_torque_nm: f64,
    /// Age of the newest HSC_ROAD_TORQUE, ms.
    pub road_age_ms: f64,
    /// No fresh road torque in use (fading to 0).
    pub road_stale: bool,
    /// HSC_ROAD_TORQUE messages taken in, cumulative.
    pub road_received: i64,
    /// HSC_ROAD_TORQUE messages rejected, cumulative.
    pub road_rejected: i64,
    /// Accepted road torques clipped to `[road] max_nm`, cumulative.
    pub road_clipped: i64,
    /// The simulated human acts toward an HSC_SIM_HUMAN target (not the intent preview).
    pub hands_active: bool,
    /// HSC_SIM_HUMAN had been taken in but the newest is too old.
    pub hands_stale: bool,
    /// HSC_SIM_HUMAN messages taken in, cumulative.
    pub hands_received: i64,
    /// HSC_SIM_HUMAN messages rejected, cumulative.
    pub hands_rejected: i64,
}

impl WorldInputs {
    /// `road τ_V -0.112 N·m fresh (age 2 ms, rx 1200, rejected 0, clipped 0)  hands bus fresh
    /// (rx 1200, rejected 0)`; None when no world has sent anything (most sessions).
    pub fn line(&self) -> Option<String> {
        if self.road_received == 0 && self.hands_received == 0 {
            return None;
        }
        let fresh = |stale: bool| if stale { "STALE" } else { "fresh" };
        let road = format!(
            "road τ_V {:+.3} N·m {} (age {:.0} ms, rx {}, rejected {}, clipped {})",
            self.road_torque_nm,
            fresh(self.road_stale),
            self.road_age_ms,
            self.road_received,
            self.road_rejected,
            self.road_clipped
        );
        let hands = format!(
            "hands {} {} (rx {}, rejected {})",
            if self.hands_active { "bus" } else { "intent" },
            fresh(self.hands_stale),
            self.hands_received,
            self.hands_rejected
        );
        Some(format!("{road}  {hands}"))
    }
}

impl StatusSummary {
    /// Reads the fields it needs; missing ones (an older schema from `--types`) read as 0/empty.
    pub fn from_value(v: &Value) -> Option<Self> {
        let s = v.as_struct()?;
        let int = |n: &str| s.get(n).and_then(Value::as_i64).unwrap_or(0);
        let float = |n: &str| s.get(n).and_then(Value::as_f64).unwrap_or(f64::NAN);
        Some(Self {
            state: state_name(int("state")),
            faults: fault_names(int("fault_flags")),
            tick: int("tick"),
            period_us: float("period_us"),
            lateness_p50_us: float("lateness_p50_us"),
            lateness_p99_us: float("lateness_p99_us"),
            lateness_max_us: float("lateness_max_us"),
            overruns: int("overruns"),
            late_ticks: int("late_ticks"),
            dropped: DROP_FIELDS.map(|(field, _)| int(field)),
            realtime_flags: int("realtime_flags"),
            driver: text(s, "driver"),
            version: text(s, "version"),
            world: WorldInputs {
                road_torque_nm: float("road_torque_nm"),
                road_age_ms: float("road_torque_age_ms"),
                road_stale: float("road_torque_stale") > 0.5,
                road_received: int("road_torque_received"),
                road_rejected: int("road_torque_rejected"),
                road_clipped: int("road_torque_clipped"),
                hands_active: float("sim_human_active") > 0.5,
                hands_stale: float("sim_human_stale") > 0.5,
                hands_received: int("sim_human_received"),
                hands_rejected: int("sim_human_rejected"),
            },
        })
    }

    /// `RUNNING  faults: STALE_INTENT|MOTOR  driver sim  rt FIFO|MLOCK  hscd 0.1.0`.
    pub fn state_line(&self) -> String {
        let faults = if self.faults.is_empty() {
            "none".to_owned()
        } else {
            self.faults.join("|")
        };
        format!(
            "{}  faults: {}  driver {}  rt {}  {}",
            self.state,
            faults,
            self.driver,
            realtime_names(self.realtime_flags),
            self.version
        )
    }

    /// `tick 1234  period 1000 µs  lateness p50 3.1 / p99 12.0 / max 40.2 µs  overruns 0  late 0
    /// dropped 0`; drops by output when there are any (`dropped 12 (wheel_state 10, event 2)`):
    /// a dropped record is a gap a listener will see, so it belongs beside the timing.
    pub fn timing_line(&self) -> String {
        let total: i64 = self.dropped.iter().sum();
        let by_output: Vec<String> = DROP_FIELDS
            .iter()
            .zip(self.dropped)
            .filter(|(_, n)| *n != 0)
            .map(|((_, name), n)| format!("{name} {n}"))
            .collect();
        let dropped = if by_output.is_empty() {
            format!("{total}")
        } else {
            format!("{total} ({})", by_output.join(", "))
        };
        format!(
            "tick {}  period {:.0} µs  lateness p50 {:.1} / p99 {:.1} / max {:.1} µs  overruns {}  \
             late {}  dropped {dropped}",
            self.tick,
            self.period_us,
            self.lateness_p50_us,
            self.lateness_p99_us,
            self.lateness_max_us,
            self.overruns,
            self.late_ticks
        )
    }
}

fn text(s: &StructValue, name: &str) -> String {
    match s.get(name) {
        Some(Value::Str(t)) => t.clone(),
        _ => String::new(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::schema::Registry;
    use hsc_lcmtypes::Message;

    #[test]
    fn the_world_line_shows_only_with_a_world() {
        let mut w = WorldInputs::default();
        assert_eq!(w.line(), None);
        w.road_received = 12;
        w.road_torque_nm = -0.25;
        w.road_stale = true;
        w.hands_active = true;
        w.hands_received = 3;
        let line = w.line().unwrap_or_default();
        assert!(line.starts_with("road τ_V -0.250 N·m STALE"), "{line}");
        assert!(line.contains("hands bus fresh (rx 3"), "{line}");
    }

    #[test]
    fn names_of_states_and_faults() {
        assert_eq!(state_name(3), "RUNNING");
        assert_eq!(state_name(5), "ESTOP");
        assert_eq!(state_name(9), "?");
        assert_eq!(fault_names(0), Vec::<String>::new());
        assert_eq!(
            fault_names(2 | 512 | (1 << 20)),
            ["MOTOR", "SOLVER", "bit20"]
        );
    }

    #[test]
    fn summary_of_a_decoded_status() {
        let msg = status_t {
            state: status_t::STATE_FAULTED,
            fault_flags: wheel_state_t::FAULT_WATCHDOG,
            tick: 77,
            period_us: 1000.0,
            lateness_p99_us: 12.5,
            overruns: 3,
            driver: "sim".into(),
            version: "hscd 0.1.0".into(),
            ..Default::default()
        };
        let reg = Registry::hsc().unwrap_or_default();
        let bytes = msg.encode().unwrap_or_default();
        let (_, v) = reg.decode(&bytes).unwrap_or(("", Value::Bool(false)));
        let s = StatusSummary::from_value(&v);
        let Some(s) = s else {
            panic!("not a struct: {v:?}")
        };
        assert_eq!(s.state, "FAULTED");
        assert_eq!(s.faults, ["WATCHDOG"]);
        assert_eq!((s.tick, s.overruns), (77, 3));
        assert_eq!(
            s.state_line(),
            "FAULTED  faults: WATCHDOG  driver sim  rt off  hscd 0.1.0"
        );
        let timing = s.timing_line();
        assert!(
            timing.starts_with("tick 77  period 1000 µs  lateness p50 0.0 / p99 12.5"),
            "{timing}"
        );
        assert!(
            timing.ends_with("overruns 3  late 0  dropped 0"),
            "{timing}"
        );
    }

    #[test]
    fn realtime_grants_by_name() {
        assert_eq!(realtime_names(0), "off");
        assert_eq!(realtime_names(31), "FIFO|MLOCK|SLACK|PREFAULT");
        assert_eq!(realtime_names(127), "FIFO|MLOCK|SLACK|PREFAULT|PINNED|SPIN");
        // Requested, FIFO refused (no CAP_SYS_NICE), memory locked anyway.
        assert_eq!(realtime_names(1 | 4), "MLOCK|FIFO refused");
        // --rt-cpu without --realtime.
        assert_eq!(realtime_names(32), "PINNED");
    }

    #[test]
    fn drops_by_output_in_the_timing_line() {
        let msg = status_t {
            wheel_state_dropped: 10,
            event_dropped: 2,
            telemetry_dropped: 12,
            ..Default::default()
        };
        let reg = Registry::hsc().unwrap_or_default();
        let bytes = msg.encode().unwrap_or_default();
        let (_, v) = reg.decode(&bytes).unwrap_or(("", Value::Bool(false)));
        let Some(s) = StatusSummary::from_value(&v) else {
            panic!("not a struct: {v:?}")
        };
        assert_eq!(s.dropped, [10, 0, 2, 0, 0]);
        let timing = s.timing_line();
        assert!(
            timing.ends_with("dropped 12 (wheel_state 10, event 2)"),
            "{timing}"
        );
    }
}
