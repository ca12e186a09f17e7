//! The latest state of the bus, as the pages see it. Pure: the bus thread feeds decoded
//! messages in ([`Store::vehicle`], ...), each page's task takes a [`Frame`] of what changed
//! since its [`Cursor`] at the display rate. Nothing is queued per page: a page that is slow
//! or paused gets the newest state when it asks again, the states in between are skipped
//! (counted), so the bus side never waits for a page. Events and chart samples are the
//! exceptions that must not be skipped: they live in bounded rings (the last
//! [`EVENT_RING`] events, the last [`CHART_WINDOW_US`] of chart samples) and a page gets those
//! it has not seen yet, at most a ring's worth.

use std::collections::VecDeque;

use hsc_lcmtypes::hsc::{
    authority_t, event_t, status_t, trial_cmd_t, vehicle_state_t, wheel_state_t,
};
use serde::Serialize;

/// Events kept for pages that connect later or were paused.
pub const EVENT_RING: usize = 200;
/// Chart history kept, µs (the experimenter's strip charts show the last 10 s).
pub const CHART_WINDOW_US: i64 = 12_000_000;
/// One chart sample per this many µs of wheel-state time (50 Hz).
pub const CHART_PERIOD_US: i64 = 20_000;

fn r(v: f64, scale: f64) -> f64 {
    if v.is_finite() {
        (v * scale).round() / scale
    } else {
        0.0
    }
}

/// `vehicle_state_t` for the pages.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Vehicle {
    /// utime, µs since the epoch.
    pub u: i64,
    /// `seq`: the daemon's publish counter (a gap is a lost message).
    pub seq: i64,
    /// Position east, m (0.1 mm).
    pub x: f64,
    /// Position north, m (0.1 mm).
    pub y: f64,
    /// heading, rad
    pub h: f64,
    /// speed, m/s
    pub sp: f64,
    /// yaw rate, rad/s
    pub yr: f64,
    /// Arc length along the track, m.
    pub s: f64,
    /// Lane the vehicle is in, from the right starting at 0; −1 off the road.
    pub lane: i8,
    /// Lateral offset from the centre of the assigned lane, m, left positive.
    pub lo: f64,
    /// Lateral offset from the human's path, m.
    pub ho: f64,
    /// Lateral offset from the automation's path, m.
    pub ao: f64,
    /// τ_V, N·m
    pub tv: f64,
    /// obstacle clearance, m (1e9: none)
    pub cl: f64,
    /// `vehicle_state_t.flags` bits, as sent.
    pub f: i32,
    /// Trial id (`trial_id`), −1 outside a trial.
    pub tid: i32,
}

impl From<&vehicle_state_t> for Vehicle {
    fn from(v: &vehicle_state_t) -> Self {
        Self {
            u: v.utime,
            seq: v.seq,
            x: r(v.x_m, 1e4),
            y: r(v.y_m, 1e4),
            h: r(v.heading_rad, 1e6),
            sp: r(v.speed_m_s, 1e3),
            yr: r(v.yaw_rate_rad_s, 1e5),
            s: r(v.s_m, 1e3),
            lane: v.lane,
            lo: r(v.lane_offset_m, 1e4),
            ho: r(v.human_path_offset_m, 1e4),
            ao: r(v.automation_path_offset_m, 1e4),
            tv: r(v.road_torque_nm, 1e4),
            cl: r(v.obstacle_clearance_m.min(1e9), 1e3),
            f: v.flags,
            tid: v.trial_id,
        }
    }
}

/// `wheel_state_t` for the pages.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Wheel {
    /// utime, µs since the epoch.
    pub u: i64,
    /// Control-loop tick.
    pub tick: i64,
    /// Wheel angle θ_S, rad.
    pub ths: f64,
    /// Human intent θ_H the loop used, rad.
    pub thh: f64,
    /// Automation intent θ_A the loop used, rad.
    pub tha: f64,
    /// torque applied, N·m
    pub tq: f64,
    /// Daemon state (`status_t.STATE_*`).
    pub st: i8,
    /// Fault bits (`wheel_state_t.FAULT_*`).
    pub ff: i32,
    /// Limiter bits active this tick (`wheel_state_t.LIMIT_*`).
    pub lf: i32,
}

impl From<&wheel_state_t> for Wheel {
    fn from(w: &wheel_state_t) -> Self {
        Self {
            u: w.utime,
            tick: w.tick,
            ths: r(w.angle_rad, 1e5),
            thh: r(w.theta_h_rad, 1e5),
            tha: r(w.theta_a_rad, 1e5),
            tq: r(w.torque_applied_nm, 1e4),
            st: w.state,
            ff: w.fault_flags,
            lf: w.limiter_flags,
        }
    }
}

/// `authority_t` for the pages.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct Authority {
    /// utime, µs since the epoch.
    pub u: i64,
    /// Controller step number.
    pub step: i64,
    /// K_A / (K_A + K_H)
    pub share: f64,
    /// K_A after the step, N·m/rad.
    pub ka: f64,
    /// K_H the step used, N·m/rad.
    pub kh: f64,
    /// B_A after the step, N·m·s/rad.
    pub ba: f64,
    /// B_H the step used, N·m·s/rad.
    pub bh: f64,
    /// differential torque d = |τ_H − τ_A|, N·m
    pub d: f64,
    /// The human's torque τ_H, N·m.
    pub tauh: f64,
    /// The automation's torque τ_A, N·m.
    pub taua: f64,
    /// Wall time the controller step took, µs.
    pub solver_us: f64,
    /// Condition (`trial_cmd_t.CONDITION_*`).
    pub cond: i8,
    /// Trial id, −1 outside a trial.
    pub tid: i32,
}

impl From<&authority_t> for Authority {
    fn from(a: &authority_t) -> Self {
        Self {
            u: a.utime,
            step: a.step,
            share: r(a.authority_share, 1e4),
            ka: r(a.k_a_nm_per_rad, 1e4),
            kh: r(a.k_h_nm_per_rad, 1e4),
            ba: r(a.b_a_nms_per_rad, 1e5),
            bh: r(a.b_h_nms_per_rad, 1e5),
            d: r(a.conflict_nm, 1e4),
            tauh: r(a.tau_h_nm, 1e4),
            taua: r(a.tau_a_nm, 1e4),
            solver_us: r(a.solver_time_us, 10.0),
            cond: a.condition,
            tid: a.trial_id,
        }
    }
}

/// `status_t` for the experimenter: state, faults, loop timing, drops.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Status {
    /// utime, µs since the epoch.
    pub u: i64,
    /// Control-loop tick.
    pub tick: i64,
    /// Daemon state (`status_t.STATE_*`).
    pub state: i8,
    /// Latched fault bits (`wheel_state_t.FAULT_*`).
    pub ff: i32,
    /// Condition (`trial_cmd_t.CONDITION_*`).
    pub cond: i8,
    /// Trial id, −1 outside a trial.
    pub tid: i32,
    /// Configured loop period, µs.
    pub period_us: f64,
    /// Tick lateness, median, µs.
    pub late_p50_us: f64,
    /// Tick lateness, 99th percentile, µs.
    pub late_p99_us: f64,
    /// Tick lateness, maximum, µs.
    pub late_max_us: f64,
    /// Ticks whose work did not finish before the next deadline, cumulative.
    pub overruns: i64,
    /// Ticks that woke later than the configured lateness limit, cumulative.
    pub late_ticks: i64,
    /// Age of the newest human intent, ms.
    pub human_age_ms: f64,
    /// Age of the newest automation intent, ms.
    pub automation_age_ms: f64,
    /// Age of the newest road torque, ms.
    pub road_age_ms: f64,
    /// Road torque from the bus but none fresh in use (fading to 0): a status, not a fault.
    pub road_stale: bool,
    /// HSC_SIM_HUMAN went stale: the intent-driven human acts instead.
    pub sim_human_stale: bool,
    /// Every `*_dropped` counter of the daemon, summed.
    pub dropped: i64,
    /// The non-zero `*_dropped` counters, by channel name.
    pub drops: Vec<(&'static str, i64)>,
    /// Every `*_rejected` counter of the daemon (intents, trial commands, E-stops, road
    /// torque, simulated human), summed.
    pub rejected: i64,
    /// Ticks on which the hard torque clip was active, cumulative.
    pub clip_count: i64,
    /// E-stop messages the daemon took in, cumulative.
    pub estop_received: i64,
    /// The driver set in use (`sim`, `serial`, …).
    pub driver: String,
    /// The daemon's version.
    pub version: String,
}

impl From<&status_t> for Status {
    fn from(s: &status_t) -> Self {
        let all = [
            ("human_intent", s.human_intent_dropped),
            ("automation_intent", s.automation_intent_dropped),
            ("trial_cmd", s.trial_cmd_dropped),
            ("telemetry", s.telemetry_dropped),
            ("wheel_state", s.wheel_state_dropped),
            ("authority", s.authority_dropped),
            ("event", s.event_dropped),
            ("status", s.status_dropped),
            ("journal", s.journal_dropped),
            ("road_torque", s.road_torque_dropped),
            ("sim_human", s.sim_human_dropped),
        ];
        Self {
            u: s.utime,
            tick: s.tick,
            state: s.state,
            ff: s.fault_flags,
            cond: s.condition,
            tid: s.trial_id,
            period_us: r(s.period_us, 10.0),
            late_p50_us: r(s.lateness_p50_us, 10.0),
            late_p99_us: r(s.lateness_p99_us, 10.0),
            late_max_us: r(s.lateness_max_us, 10.0),
            overruns: s.overruns,
            late_ticks: s.late_ticks,
            human_age_ms: r(s.human_intent_age_ms, 10.0),
            automation_age_ms: r(s.automation_intent_age_ms, 10.0),
            road_age_ms: r(s.road_torque_age_ms, 10.0),
            road_stale: s.road_torque_stale,
            sim_human_stale: s.sim_human_stale,
            dropped: all.iter().map(|(_, n)| *n).sum(),
            drops: all.into_iter().filter(|(_, n)| *n != 0).collect(),
            rejected: s.human_intent_rejected
                + s.automation_intent_rejected
                + s.trial_cmd_rejected
                + s.estop_rejected
                + s.road_torque_rejected
                + s.sim_human_rejected,
            clip_count: s.clip_count,
            estop_received: s.estop_received,
            driver: s.driver.clone(),
            version: s.version.clone(),
        }
    }
}

/// `event_t` for the experimenter.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct Event {
    /// Our own number (events in arrival order), so a page asks for those after `n`.
    pub n: u64,
    /// utime, µs since the epoch.
    pub u: i64,
    /// Control-loop tick of the event.
    pub tick: i64,
    /// `event_t.KIND_*`.
    pub kind: i8,
    /// State before a transition (`status_t.STATE_*`).
    pub from: i8,
    /// State after a transition.
    pub to: i8,
    /// Fault bits (a fault event's new ones).
    pub ff: i32,
    /// The trial command's seq an accept/reject answers.
    pub cmd_seq: i64,
    /// That command (`trial_cmd_t.CMD_*`).
    pub command: i8,
    /// Rejection reason (`event_t.REASON_*`).
    pub reason: i16,
    /// The event's text, cut to 200 characters.
    pub text: String,
    /// Trial id, −1 outside a trial.
    pub tid: i32,
    /// Condition (`trial_cmd_t.CONDITION_*`).
    pub cond: i8,
}

/// Who is driving which trial: from the events (trial, condition) and the trial command the
/// daemon accepted (participant and session: `event_t` does not carry them).
#[derive(Debug, Clone, Default, PartialEq, Serialize)]
pub struct TrialInfo {
    /// Participant id of the accepted start command (empty if not seen).
    pub participant: String,
    /// Session id of the accepted start command (empty if not seen).
    pub session: String,
    /// `trial_cmd_t.CONDITION_*`, −1 unknown.
    pub cond: i8,
    /// Trial id, −1 unknown.
    pub tid: i32,
    /// Between a trial's start and end events.
    pub running: bool,
    /// utime of the trial's start event, 0 if none.
    pub start_u: i64,
}

/// One sample of the strip charts.
#[derive(Debug, Clone, Copy, PartialEq, Serialize)]
pub struct ChartSample {
    /// The wheel state's utime, µs since the epoch.
    pub u: i64,
    /// Authority share K_A / (K_A + K_H) of the latest authority message (NaN before one).
    pub share: f64,
    /// Differential torque d, N·m (NaN before an authority message).
    pub d: f64,
    /// θ_S, rad.
    pub ths: f64,
    /// θ_H, rad.
    pub thh: f64,
    /// θ_A, rad.
    pub tha: f64,
    /// Road torque τ_V of the latest vehicle state, N·m (NaN before one).
    pub tv: f64,
}

/// Messages taken in, per channel, and the bad ones.
#[derive(Debug, Clone, Copy, Default, PartialEq, Serialize)]
pub struct BusCounts {
    /// HSC_VEHICLE_STATE messages.
    pub vehicle: u64,
    /// HSC_WHEEL_STATE messages.
    pub wheel: u64,
    /// HSC_AUTHORITY messages.
    pub authority: u64,
    /// HSC_STATUS messages.
    pub status: u64,
    /// HSC_EVENT messages.
    pub event: u64,
    /// HSC_TRIAL_CMD messages.
    pub trial_cmd: u64,
    /// Messages that did not decode.
    pub bad: u64,
}

/// The store.
#[derive(Debug)]
pub struct Store {
    vehicle: Option<Vehicle>,
    wheel: Option<Wheel>,
    authority: Option<Authority>,
    status: Option<Status>,
    trial: TrialInfo,
    trial_ver: u64,
    events: VecDeque<Event>,
    next_event: u64,
    chart: VecDeque<ChartSample>,
    chart_first: u64,
    /// Start commands seen (seq → participant, session), matched with their acceptance.
    pending_starts: VecDeque<(i64, String, String)>,
    /// Messages taken in so far (also the versions the cursors compare against).
    pub counts: BusCounts,
}

impl Default for Store {
    fn default() -> Self {
        Self::new()
    }
}

/// What one page has seen.
#[derive(Debug, Clone, Copy, Default)]
pub struct Cursor {
    vehicle: u64,
    wheel: u64,
    authority: u64,
    status: u64,
    trial: u64,
    event: u64,
    chart: u64,
    /// Vehicle states that arrived but were superseded before this page's next frame.
    pub skipped: u64,
}

/// Which parts a page gets.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Role {
    /// The participant's screen: the vehicle (and the authority only if the protocol shows it).
    Driver {
        /// Whether the protocol shows the participant the authority share (`--driver-authority`).
        authority: bool,
    },
    /// Everything.
    Experimenter,
}

/// What changed for one page since its cursor.
#[derive(Debug, Clone, Default, Serialize)]
pub struct Frame<'a> {
    /// The message type for the page: always `"s"` (state).
    pub t: &'static str,
    /// A new vehicle state (absent if none since the cursor).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub v: Option<&'a Vehicle>,
    /// A new wheel state (experimenter only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub w: Option<&'a Wheel>,
    /// A new authority message (experimenter, or the driver when shown).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub a: Option<&'a Authority>,
    /// A new status (experimenter only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub st: Option<&'a Status>,
    /// The trial info, in a page's first frame and when it changed (experimenter only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub tr: Option<&'a TrialInfo>,
    /// Events not sent to this page yet, oldest first (experimenter only).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub ev: Vec<&'a Event>,
    /// Chart samples not sent to this page yet, oldest first (experimenter only).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub c: Vec<&'a ChartSample>,
    /// The server's wall clock when the frame was made, µs.
    pub sent_u: i64,
}

impl Frame<'_> {
    /// Whether there is nothing to send.
    pub fn is_empty(&self) -> bool {
        self.v.is_none()
            && self.w.is_none()
            && self.a.is_none()
            && self.st.is_none()
            && self.tr.is_none()
            && self.ev.is_empty()
            && self.c.is_empty()
    }
}

impl Store {
    /// Nothing seen yet: trial and condition unknown (−1).
    pub fn new() -> Self {
        Self {
            vehicle: None,
            wheel: None,
            authority: None,
            status: None,
            trial: TrialInfo {
                cond: -1,
                tid: -1,
                ..TrialInfo::default()
            },
            trial_ver: 0,
            events: VecDeque::with_capacity(EVENT_RING),
            next_event: 1,
            chart: VecDeque::new(),
            chart_first: 1,
            pending_starts: VecDeque::new(),
            counts: BusCounts::default(),
        }
    }

    /// Take in a vehicle state (the latest replaces the one before).
    pub fn vehicle(&mut self, m: &vehicle_state_t) {
        self.counts.vehicle += 1;
        self.vehicle = Some(Vehicle::from(m));
    }

    /// Take in a wheel state; every [`CHART_PERIOD_US`] of its time it also adds a chart
    /// sample (with the latest authority and vehicle values).
    pub fn wheel(&mut self, m: &wheel_state_t) {
        self.counts.wheel += 1;
        let w = Wheel::from(m);
        self.wheel = Some(w);
        let due = self
            .chart
            .back()
            .is_none_or(|c| w.u >= c.u + CHART_PERIOD_US || w.u < c.u);
        if due {
            let (share, d) = self
                .authority
                .map_or((f64::NAN, f64::NAN), |a| (a.share, a.d));
            let tv = self.vehicle.map_or(f64::NAN, |v| v.tv);
            self.push_chart(ChartSample {
                u: w.u,
                share: r(share, 1e4),
                d: r(d, 1e4),
                ths: w.ths,
                thh: w.thh,
                tha: w.tha,
                tv: r(tv, 1e4),
            });
        }
    }

    fn push_chart(&mut self, c: ChartSample) {
        if self.chart.back().is_some_and(|b| c.u < b.u) {
            // The daemon restarted (or its clock went back): a new history.
            self.chart_first += self.chart.len() as u64;
            self.chart.clear();
        }
        self.chart.push_back(c);
        while self
            .chart
            .front()
            .is_some_and(|f| f.u < c.u - CHART_WINDOW_US)
        {
            self.chart.pop_front();
            self.chart_first += 1;
        }
    }

    /// Take in an authority message.
    pub fn authority(&mut self, m: &authority_t) {
        self.counts.authority += 1;
        self.authority = Some(Authority::from(m));
    }

    /// Take in a status message.
    pub fn status(&mut self, m: &status_t) {
        self.counts.status += 1;
        self.status = Some(Status::from(m));
    }

    /// Take in a trial command: a start's participant and session are kept (the last 16) until
    /// the daemon's acceptance event names its seq.
    pub fn trial_cmd(&mut self, m: &trial_cmd_t) {
        self.counts.trial_cmd += 1;
        if m.command == trial_cmd_t::CMD_START_TRIAL {
            self.pending_starts
                .push_back((m.seq, m.participant_id.clone(), m.session_id.clone()));
            while self.pending_starts.len() > 16 {
                self.pending_starts.pop_front();
            }
        }
    }

    /// Take in an event: into the ring, and trial start, end and accepted start commands
    /// update the trial info.
    pub fn event(&mut self, m: &event_t) {
        self.counts.event += 1;
        let mut changed = true;
        match m.kind {
            event_t::KIND_TRIAL_START => {
                self.trial.tid = m.trial_id;
                self.trial.cond = m.condition;
                self.trial.running = true;
                self.trial.start_u = m.utime;
            }
            event_t::KIND_TRIAL_END => {
                self.trial.running = false;
            }
            event_t::KIND_COMMAND_ACCEPTED if m.command == trial_cmd_t::CMD_START_TRIAL => {
                if let Some(i) = self.pending_starts.iter().position(|p| p.0 == m.cmd_seq) {
                    let (_, participant, session) =
                        self.pending_starts.remove(i).unwrap_or_default();
                    self.trial.participant = participant;
                    self.trial.session = session;
                }
                self.trial.tid = m.trial_id;
                self.trial.cond = m.condition;
            }
            _ => changed = false,
        }
        if changed {
            self.trial_ver += 1;
        }
        if self.events.len() == EVENT_RING {
            self.events.pop_front();
        }
        self.events.push_back(Event {
            n: self.next_event,
            u: m.utime,
            tick: m.tick,
            kind: m.kind,
            from: m.from_state,
            to: m.to_state,
            ff: m.fault_flags,
            cmd_seq: m.cmd_seq,
            command: m.command,
            reason: m.reason,
            text: m.text.chars().take(200).collect(),
            tid: m.trial_id,
            cond: m.condition,
        });
        self.next_event += 1;
    }

    /// A message that did not decode.
    pub fn bad(&mut self) {
        self.counts.bad += 1;
    }

    /// The latest vehicle state.
    pub fn latest_vehicle(&self) -> Option<&Vehicle> {
        self.vehicle.as_ref()
    }

    /// What `role` has not seen since `cur`; advances `cur`.
    pub fn frame(&self, cur: &mut Cursor, role: Role, sent_u: i64) -> Frame<'_> {
        let mut f = Frame {
            t: "s",
            sent_u,
            ..Frame::default()
        };
        // Vehicle and wheel versions are their message counts (each message is new).
        if self.counts.vehicle != cur.vehicle {
            if cur.vehicle != 0 && self.counts.vehicle > cur.vehicle + 1 {
                cur.skipped += self.counts.vehicle - cur.vehicle - 1;
            }
            cur.vehicle = self.counts.vehicle;
            f.v = self.vehicle.as_ref();
        }
        let experimenter = role == Role::Experimenter;
        let authority = matches!(role, Role::Driver { authority: true }) || experimenter;
        if authority && self.counts.authority != cur.authority {
            cur.authority = self.counts.authority;
            f.a = self.authority.as_ref();
        }
        if !experimenter {
            return f;
        }
        if self.counts.wheel != cur.wheel {
            cur.wheel = self.counts.wheel;
            f.w = self.wheel.as_ref();
        }
        if self.counts.status != cur.status {
            cur.status = self.counts.status;
            f.st = self.status.as_ref();
        }
        if self.trial_ver != cur.trial || cur.trial == 0 {
            cur.trial = self.trial_ver.max(1);
            f.tr = Some(&self.trial);
        }
        f.ev = self.events.iter().filter(|e| e.n > cur.event).collect();
        if let Some(e) = self.events.back() {
            cur.event = e.n;
        }
        let first = self.chart_first;
        let end = first + self.chart.len() as u64;
        let from = cur.chart.max(first);
        if from < end {
            let skip = usize::try_from(from - first).unwrap_or(usize::MAX);
            f.c = self.chart.iter().skip(skip).collect();
        }
        cur.chart = end;
        f
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn vs(seq: i64, x: f64) -> vehicle_state_t {
        vehicle_state_t {
            utime: 1_000 + seq,
            seq,
            x_m: x,
            ..vehicle_state_t::default()
        }
    }

    #[test]
    fn a_slow_page_gets_the_latest_vehicle_and_counts_what_it_skipped() {
        let mut s = Store::new();
        let mut cur = Cursor::default();
        let role = Role::Driver { authority: false };
        assert!(s.frame(&mut cur, role, 0).is_empty());
        s.vehicle(&vs(1, 1.0));
        assert_eq!(s.frame(&mut cur, role, 0).v.map(|v| v.x), Some(1.0));
        assert!(s.frame(&mut cur, role, 0).is_empty(), "nothing new");
        for i in 2..=10 {
            s.vehicle(&vs(i, i as f64));
        }
        let f = s.frame(&mut cur, role, 0);
        assert_eq!(f.v.map(|v| v.x), Some(10.0));
        assert_eq!(cur.skipped, 8);
    }

    #[test]
    fn the_driver_sees_no_authority_unless_the_protocol_shows_it() {
        let mut s = Store::new();
        s.authority(&authority_t {
            authority_share: 0.7,
            ..authority_t::default()
        });
        s.status(&status_t::default());
        let mut cur = Cursor::default();
        let f = s.frame(&mut cur, Role::Driver { authority: false }, 0);
        assert!(f.a.is_none() && f.st.is_none() && f.tr.is_none());
        let mut cur = Cursor::default();
        let f = s.frame(&mut cur, Role::Driver { authority: true }, 0);
        assert_eq!(f.a.map(|a| a.share), Some(0.7));
        let json = serde_json::to_string(&f).expect("json");
        assert!(!json.contains("\"st\""), "{json}");
    }

    #[test]
    fn events_are_never_skipped_within_the_ring_and_name_the_trial() {
        let mut s = Store::new();
        let mut cur = Cursor::default();
        s.trial_cmd(&trial_cmd_t {
            seq: 42,
            command: trial_cmd_t::CMD_START_TRIAL,
            participant_id: "P07".into(),
            session_id: "S1".into(),
            ..trial_cmd_t::default()
        });
        for (kind, cmd_seq, command) in [
            (event_t::KIND_TRIAL_START, -1, 0),
            (
                event_t::KIND_COMMAND_ACCEPTED,
                42,
                trial_cmd_t::CMD_START_TRIAL,
            ),
        ] {
            s.event(&event_t {
                kind,
                cmd_seq,
                command,
                trial_id: 3,
                condition: trial_cmd_t::CONDITION_FIXED,
                text: "TRIAL_START".into(),
                ..event_t::default()
            });
        }
        let f = s.frame(&mut cur, Role::Experimenter, 0);
        assert_eq!(f.ev.len(), 2);
        let tr = f.tr.cloned().unwrap_or_default();
        assert_eq!(
            (tr.participant.as_str(), tr.tid, tr.cond, tr.running),
            ("P07", 3, trial_cmd_t::CONDITION_FIXED, true)
        );
        for _ in 0..(EVENT_RING + 50) {
            s.event(&event_t::default());
        }
        let f = s.frame(&mut cur, Role::Experimenter, 0);
        assert_eq!(f.ev.len(), EVENT_RING, "a ring's worth, the newest");
        assert!(s.frame(&mut cur, Role::Experimenter, 0).ev.is_empty());
    }

    #[test]
    fn chart_samples_at_50_hz_over_the_window() {
        let mut s = Store::new();
        let mut cur = Cursor::default();
        for tick in 0..20_000i64 {
            s.wheel(&wheel_state_t {
                utime: 1_000_000 + tick * 1000,
                tick,
                angle_rad: 0.1,
                ..wheel_state_t::default()
            });
        }
        let f = s.frame(&mut cur, Role::Experimenter, 0);
        let n = f.c.len();
        assert!((599..=601).contains(&n), "{n} samples in 12 s at 50 Hz");
        assert!(f.c.windows(2).all(|w| w[1].u - w[0].u == CHART_PERIOD_US));
        s.wheel(&wheel_state_t {
            utime: 1_000_000 + 20_000 * 1000,
            ..wheel_state_t::default()
        });
        assert_eq!(s.frame(&mut cur, Role::Experimenter, 0).c.len(), 1);
    }
}
