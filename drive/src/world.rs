//! The world: one scenario's vehicle, road feel, participant and metrics, stepped tick by
//! tick from the wheel. The sans-IO core of `hsc-drive` (which adds the bus) and of replay.
//!
//! Per tick, [`World::step`] takes the wheel's angle and rate (from HSC_WHEEL_STATE) and
//! advances the vehicle by dt at the speed the profile gives at its station; then computes
//! τ_V for the next tick, the simulated participant's hands target, the events and the
//! metrics. [`World::human_preview`] and [`World::automation_preview`] give the two intents'
//! previews (the planner on each agent's path) whenever the controller needs them.

use crate::events::{Rect, footprint_lateral_extent};
use crate::metrics::{DriveMetrics, DriveSummary, Sample};
use crate::participant::{HandsTarget, Participant, ParticipantParams};
use crate::path::Path;
use crate::planner::{self, Road};
use crate::road_feel;
use crate::scenario::{Agent, Scenario};
use crate::track::Projection;
use crate::vehicle::{self, VehicleState};

/// Flags of [`VehicleReport::flags`] (the values of `hsc.vehicle_state_t`).
pub mod flags {
    /// The footprint touches an obstacle's.
    pub const COLLISION: i32 = 1;
    /// The footprint is partly outside the assigned lane.
    pub const LANE_DEPARTURE: i32 = 2;
    /// The footprint is partly outside the road.
    pub const OFF_ROAD: i32 = 4;
}

/// What HSC_VEHICLE_STATE carries about the vehicle after a step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct VehicleReport {
    /// Time since the start of the drive, s.
    pub time_s: f64,
    /// As [`VehicleState::x_m`].
    pub x_m: f64,
    /// As [`VehicleState::y_m`].
    pub y_m: f64,
    /// As [`VehicleState::heading_rad`].
    pub heading_rad: f64,
    /// As [`VehicleState::speed_m_s`].
    pub speed_m_s: f64,
    /// As [`VehicleState::yaw_rate_rad_s`].
    pub yaw_rate_rad_s: f64,
    /// As [`VehicleState::lateral_velocity_m_s`].
    pub lateral_velocity_m_s: f64,
    /// As [`VehicleState::road_wheel_angle_rad`].
    pub road_wheel_angle_rad: f64,
    /// Arc length of the vehicle's station on the centreline, m.
    pub s_m: f64,
    /// Lane the vehicle's centre is in, −1 off the road.
    pub lane: i8,
    /// Lateral offset to the assigned lane's centre (the reference agent's lane), m.
    pub lane_offset_m: f64,
    /// Lateral offset to the human's path, m, left positive.
    pub human_path_offset_m: f64,
    /// Lateral offset to the automation's path, m, left positive.
    pub automation_path_offset_m: f64,
    /// τ_V for the coming tick, N·m (before hscd's gain and limits).
    pub road_torque_nm: f64,
    /// Distance from the footprint to the nearest obstacle's, m (0 when touching, infinite
    /// without obstacles).
    pub obstacle_clearance_m: f64,
    /// [`flags`] bits, 0 when none.
    pub flags: i32,
}

/// A running drive.
#[derive(Debug, Clone)]
pub struct World {
    scenario: Scenario,
    participant_params: ParticipantParams,
    noise_seed: u64,
    dt_s: f64,
    state: VehicleState,
    projection: Projection,
    participant: Participant,
    metrics: DriveMetrics,
    report: VehicleReport,
    road_torque_nm: f64,
    ticks: u64,
    last_lateral_m: f64,
}

impl World {
    /// A world at its start: the vehicle on the human path at `start.s_m`, at the profile's
    /// speed, heading along the path. `dt_s`: the tick period; `noise_seed`: the participant's
    /// motor-noise stream.
    pub fn new(
        scenario: Scenario,
        participant: ParticipantParams,
        noise_seed: u64,
        dt_s: f64,
    ) -> Self {
        let p = Participant::new(&participant, &scenario.planner, dt_s, noise_seed);
        let mut w = Self {
            metrics: DriveMetrics::new(scenario.reversal_gap_rad, dt_s),
            scenario,
            participant_params: participant,
            noise_seed,
            dt_s,
            state: VehicleState::default(),
            projection: Projection {
                station: crate::track::Station {
                    s_m: 0.0,
                    x_m: 0.0,
                    y_m: 0.0,
                    heading_rad: 0.0,
                    curvature_1_m: 0.0,
                },
                lateral_m: 0.0,
                segment: 0,
            },
            participant: p,
            report: VehicleReport::default(),
            road_torque_nm: 0.0,
            ticks: 0,
            last_lateral_m: 0.0,
        };
        w.reset();
        w
    }

    /// Back to the start, as if new (a trial's reset).
    pub fn reset(&mut self) {
        let sc = &self.scenario;
        let s0 = sc.track.wrap_s(sc.start_s_m);
        let lat = sc.human.lateral_at(&sc.track.lanes(), s0);
        let (x, y, h) = sc.track.pose_at(s0, lat.offset_m);
        let heading = h + lat.slope.atan();
        self.state = VehicleState::at(x, y, heading, sc.speed.at(s0));
        self.projection = sc.track.project(x, y, None);
        self.participant = Participant::new(
            &self.participant_params,
            &sc.planner,
            self.dt_s,
            self.noise_seed,
        );
        self.metrics = DriveMetrics::new(sc.reversal_gap_rad, self.dt_s);
        self.road_torque_nm = 0.0;
        self.ticks = 0;
        self.last_lateral_m = self.projection.lateral_m;
        // The participant's first target, so the hands hold something from the first tick.
        let road = Road {
            track: &self.scenario.track,
            vehicle: &self.scenario.vehicle,
            speed: &self.scenario.speed,
        };
        self.participant
            .step(&road, &self.scenario.human, &self.state);
        self.report = self.make_report(0.0, false);
    }

    fn road(&self) -> Road<'_> {
        Road {
            track: &self.scenario.track,
            vehicle: &self.scenario.vehicle,
            speed: &self.scenario.speed,
        }
    }

    /// The scenario it drives.
    pub fn scenario(&self) -> &Scenario {
        &self.scenario
    }

    /// The tick period, s.
    pub fn dt_s(&self) -> f64 {
        self.dt_s
    }

    /// Time since the start (or the last reset), s.
    pub fn time_s(&self) -> f64 {
        // From the tick count: no rounding drift over a long drive.
        self.ticks as f64 * self.dt_s
    }

    /// The vehicle after the last step.
    pub fn vehicle(&self) -> &VehicleState {
        &self.state
    }

    /// τ_V for the coming tick, N·m.
    pub fn road_torque_nm(&self) -> f64 {
        self.road_torque_nm
    }

    /// What the simulated participant's hands aim at for the coming tick.
    pub fn hands(&self) -> HandsTarget {
        self.participant.last()
    }

    /// The vehicle after the last step.
    pub fn report(&self) -> &VehicleReport {
        &self.report
    }

    /// The driving metrics since the start (or the last reset).
    pub fn metrics(&self) -> DriveSummary {
        self.metrics.summary()
    }

    /// Advances one tick with the wheel's angle and rate.
    pub fn step(&mut self, wheel_angle_rad: f64, wheel_rate_rad_s: f64) {
        let dt = self.dt_s;
        let sc = &self.scenario;
        let u = sc.speed.at(sc.track.wrap_s(self.projection.station.s_m));
        self.state = vehicle::step(&sc.vehicle, &self.state, wheel_angle_rad, u, dt);
        self.projection = sc
            .track
            .project(self.state.x_m, self.state.y_m, Some(&self.projection));
        self.road_torque_nm = road_feel::road_torque_nm(
            &sc.road_feel,
            &sc.vehicle,
            &self.state,
            wheel_angle_rad,
            wheel_rate_rad_s,
        );
        self.ticks += 1;
        let road = Road {
            track: &sc.track,
            vehicle: &sc.vehicle,
            speed: &sc.speed,
        };
        self.participant.step(&road, &sc.human, &self.state);
        self.report = self.make_report(wheel_angle_rad, true);
    }

    /// Events, offsets and metrics after a step (`push`: feed the metrics).
    fn make_report(&mut self, wheel_angle_rad: f64, push: bool) -> VehicleReport {
        let sc = &self.scenario;
        let track = &sc.track;
        let lanes = track.lanes();
        let s = track.wrap_s(self.projection.station.s_m);
        let lateral = self.projection.lateral_m;
        let human = sc.human.lateral_at(&lanes, s).offset_m;
        let automation = sc.automation.lateral_at(&lanes, s).offset_m;
        let reference = match sc.metrics_reference {
            Agent::Human => &sc.human,
            Agent::Automation => &sc.automation,
        };
        // The assigned lane span: the reference path's lane, widened to both lanes while the
        // path itself changes lane (a planned lane change is no departure).
        let (lo_lane, hi_lane) = assigned_lanes(reference, &lanes, s);
        let left_edge = lanes.centre_offset_m(hi_lane) + lanes.width_m / 2.0;
        let right_edge = lanes.centre_offset_m(lo_lane) - lanes.width_m / 2.0;
        let lane_centre = lanes.centre_offset_m(
            lanes
                .lane_at(reference.lateral_at(&lanes, s).offset_m)
                .unwrap_or(reference.lane),
        );
        let footprint = Rect::vehicle(&sc.vehicle, &self.state);
        let (fp_right, fp_left) = footprint_lateral_extent(track, &footprint, &self.projection);
        let mut clearance = f64::INFINITY;
        for o in &sc.obstacles {
            // Only obstacles within reach are measured exactly.
            if track.ds(s, o.s_m).abs() < 200.0 {
                clearance = clearance.min(footprint.distance(&Rect::obstacle(track, o)));
            }
        }
        let colliding = clearance <= 0.0;
        let margin_left = left_edge - fp_left;
        let margin_right = fp_right - right_edge;
        let half = lanes.half_width_m();
        let off_road = fp_left > half || fp_right < -half;
        let mut flags = 0;
        if colliding {
            flags |= flags::COLLISION;
        }
        if margin_left < 0.0 || margin_right < 0.0 {
            flags |= flags::LANE_DEPARTURE;
        }
        if off_road {
            flags |= flags::OFF_ROAD;
        }
        if push {
            let lateral_speed = (lateral - self.last_lateral_m) / self.dt_s;
            self.metrics.push(&Sample {
                dt_s: self.dt_s,
                wheel_angle_rad,
                lane_centre_offset_m: lateral - lane_centre,
                human_path_offset_m: lateral - human,
                automation_path_offset_m: lateral - automation,
                margin_left_m: margin_left,
                margin_right_m: margin_right,
                lateral_speed_m_s: lateral_speed,
                colliding,
                obstacle_clearance_m: clearance,
            });
        }
        self.last_lateral_m = lateral;
        VehicleReport {
            time_s: self.ticks as f64 * self.dt_s,
            x_m: self.state.x_m,
            y_m: self.state.y_m,
            heading_rad: self.state.heading_rad,
            speed_m_s: self.state.speed_m_s,
            yaw_rate_rad_s: self.state.yaw_rate_rad_s,
            lateral_velocity_m_s: self.state.lateral_velocity_m_s,
            road_wheel_angle_rad: self.state.road_wheel_angle_rad,
            s_m: s,
            lane: lanes.lane_at(lateral).map_or(-1, |l| l.min(127) as i8),
            lane_offset_m: lateral - lane_centre,
            human_path_offset_m: lateral - human,
            automation_path_offset_m: lateral - automation,
            road_torque_nm: self.road_torque_nm,
            obstacle_clearance_m: clearance,
            flags,
        }
    }

    /// θ_H's preview: the planner on the participant's pre-designed path (no delay, no noise,
    /// unit gain: the estimate the controller receives), `out[j]` at `j·ts_s` from now.
    pub fn human_preview(&self, ts_s: f64, out: &mut [f64]) {
        self.preview(&self.scenario.human, ts_s, out);
    }

    /// θ_A's preview: the planner on the automation's path.
    pub fn automation_preview(&self, ts_s: f64, out: &mut [f64]) {
        self.preview(&self.scenario.automation, ts_s, out);
    }

    fn preview(&self, path: &Path, ts_s: f64, out: &mut [f64]) {
        planner::preview(
            &self.road(),
            &self.scenario.planner,
            path,
            &self.state,
            Some(&self.projection),
            ts_s,
            out,
        );
    }
}

/// The lanes a path occupies at `s`: its lane, or the lanes at both ends of the offset
/// transition `s` lies in.
fn assigned_lanes(path: &Path, lanes: &crate::Lanes, s: f64) -> (u32, u32) {
    let lane_of = |offset: f64| {
        lanes
            .lane_at(lanes.centre_offset_m(path.lane) + offset)
            .unwrap_or(path.lane)
    };
    let mut before = 0.0;
    for c in &path.offsets {
        if s < c.s_m {
            break;
        }
        if s < c.s_m + c.length_m {
            let (a, b) = (lane_of(before), lane_of(c.offset_m));
            return (a.min(b), a.max(b));
        }
        before = c.offset_m;
    }
    let l = lane_of(before);
    (l, l)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn load(text: &str) -> Scenario {
        Scenario::from_toml(text, "example.toml", |_| {
            Err(std::io::Error::new(std::io::ErrorKind::NotFound, "none"))
        })
        .expect("example scenario")
    }

    const COOP: &str = include_str!("../examples/scenarios/curvy-coop.toml");
    const OBSTACLE: &str = include_str!("../examples/scenarios/obstacle-human.toml");
    const LANE_CHANGE: &str = include_str!("../examples/scenarios/lane-change-automation.toml");

    /// Drives a scenario for its duration with the wheel set by `who` each tick (a perfectly
    /// stiff wheel: the angle is the target).
    fn drive(sc: Scenario, who: Agent) -> World {
        let p = sc.participant.clone();
        let mut w = World::new(sc, p, 7, 1e-3);
        let mut plan = [0.0; 21];
        let ticks = (w.scenario().duration_s * 1000.0) as usize;
        let mut last = 0.0;
        for tick in 0..ticks {
            let angle = match who {
                Agent::Human => w.hands().angle_rad,
                Agent::Automation => {
                    if tick % 100 == 0 {
                        w.automation_preview(0.1, &mut plan);
                    }
                    let f = (tick % 100) as f64 / 100.0;
                    plan[0] + f * (plan[1] - plan[0])
                }
            };
            let rate = (angle - last) / 1e-3;
            last = angle;
            w.step(angle, rate);
        }
        w
    }

    #[test]
    fn the_simulated_participant_drives_the_curvy_road_in_lane() {
        let w = drive(load(COOP), Agent::Human);
        let m = w.metrics();
        eprintln!("curvy road, participant alone: {m:?}");
        assert!(m.human_path_rms_m < 0.3, "{m:?}");
        assert_eq!(m.lane_departures, 0, "{m:?}");
        assert_eq!(m.collisions, 0);
        assert!(m.steering_reversals > 0, "a noisy human corrects: {m:?}");
        assert!(w.report().s_m > 1000.0, "drove on: {:?}", w.report());
    }

    #[test]
    fn only_the_human_avoids_the_obstacle() {
        let human = drive(load(OBSTACLE), Agent::Human).metrics();
        eprintln!("obstacle, human alone: {human:?}");
        assert_eq!(human.collisions, 0, "{human:?}");
        assert!(
            human.min_obstacle_clearance_m.is_some_and(|c| c > 0.3),
            "{human:?}"
        );
        let automation = drive(load(OBSTACLE), Agent::Automation).metrics();
        assert!(automation.collisions >= 1, "{automation:?}");
        assert_eq!(automation.min_obstacle_clearance_m, Some(0.0));
    }

    #[test]
    fn the_automation_changes_lane_and_the_human_keeps_it() {
        let a = drive(load(LANE_CHANGE), Agent::Automation);
        assert_eq!(a.report().lane, 1, "{:?}", a.report());
        assert!(a.metrics().lane_departures >= 1, "left the human's lane");
        let h = drive(load(LANE_CHANGE), Agent::Human);
        assert_eq!(h.report().lane, 0);
        assert_eq!(h.metrics().lane_departures, 0);
    }

    #[test]
    fn the_same_inputs_give_the_same_world_bit_for_bit() {
        let a = drive(load(COOP), Agent::Human);
        let b = drive(load(COOP), Agent::Human);
        assert_eq!(a.report(), b.report());
        assert_eq!(a.metrics(), b.metrics());
    }

    #[test]
    fn road_feel_centres_in_a_curve_and_previews_differ_near_the_obstacle() {
        let mut w = World::new(load(OBSTACLE), ParticipantParams::default(), 1, 1e-3);
        // Steer left at speed: τ_V pushes back (negative).
        for _ in 0..500 {
            w.step(0.3, 0.0);
        }
        assert!(w.road_torque_nm() < 0.0, "{}", w.road_torque_nm());
        let mut w = World::new(load(OBSTACLE), ParticipantParams::default(), 1, 1e-3);
        // Drive along the lane to 40 m before the swerve: the human plan turns left, the
        // automation's does not.
        let mut plan_a = [0.0; 21];
        while w.report().s_m < 200.0 {
            let a = w.hands().angle_rad;
            w.step(a, 0.0);
        }
        let mut plan_h = [0.0; 21];
        w.human_preview(0.1, &mut plan_h);
        w.automation_preview(0.1, &mut plan_a);
        let max_h = plan_h.iter().fold(f64::MIN, |m, v| m.max(*v));
        let max_a = plan_a.iter().fold(f64::MIN, |m, v| m.max(v.abs()));
        assert!(max_h > 0.1, "human plans the swerve: {plan_h:?}");
        assert!(max_a < 0.05, "automation keeps the lane: {plan_a:?}");
    }
}
