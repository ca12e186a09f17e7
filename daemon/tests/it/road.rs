//! The driving world's inputs at the loop level, in-process, ticks stepped by hand (no
//! network): HSC_ROAD_TORQUE is added before the safety stage on the simulated set and on a
//! driver set without a plant (the hardware path), bounded by `limits.torque_max_nm`; a stale
//! value fades to 0 over `[road] fade_s` with a status flag, not a fault; road torque off (the
//! default) changes nothing; HSC_SIM_HUMAN drives the simulated human instead of the intent.

use std::sync::{Arc, Mutex};

use hsc_control::{Controller, Impedance};
use hsc_daemon::config::{ClockKind, Config, RawConfig, RoadSource};
use hsc_daemon::runtime::io::{
    CommandKind, IntentSample, LoopCommand, MAX_PREVIEW, RoadSample, SimHumanSample, StatusRecord,
    WheelRecord,
};
use hsc_daemon::runtime::{LoopCore, LoopParams, Shared, controller_config, sim_config};
use hsc_daemon::state::DaemonState;
use hsc_drivers::{
    DriverSet, Encoder, EncoderReading, ErrorKind, ErrorType, FaultPlan, GripForce, Motor, SimRig,
};
use hsc_lcmtypes::hsc::wheel_state_t;

const PERIOD_NS: u64 = 1_000_000;

/// A driver set with no plant behind it (as the hardware set: no world hook): the
/// wheel rests at 0, the grip reads 10 N, the motor logs every command.
#[derive(Debug, Default)]
struct Bench {
    commands: Arc<Mutex<Vec<f64>>>,
}
#[derive(Debug, thiserror::Error)]
#[error("bench error")]
struct BenchError;
impl hsc_drivers::Error for BenchError {
    fn kind(&self) -> ErrorKind {
        ErrorKind::Other
    }
}
impl ErrorType for Bench {
    type Error = BenchError;
}
impl Motor for Bench {
    fn set_torque_nm(&mut self, t: f64) -> Result<(), BenchError> {
        self.commands
            .lock()
            .unwrap_or_else(|e| e.into_inner())
            .push(t);
        Ok(())
    }
    fn enable(&mut self) -> Result<(), BenchError> {
        Ok(())
    }
    fn disable(&mut self) -> Result<(), BenchError> {
        Ok(())
    }
}
impl Encoder for Bench {
    fn read(&mut self) -> Result<EncoderReading, BenchError> {
        Ok(EncoderReading {
            counts: 0,
            angle_rad: 0.0,
        })
    }
}
impl GripForce for Bench {
    fn read_n(&mut self) -> Result<f64, BenchError> {
        Ok(10.0)
    }
}
impl DriverSet for Bench {
    type Motor = Bench;
    type Encoder = Bench;
    type Grip = Bench;
    fn motor(&mut self) -> &mut Bench {
        self
    }
    fn encoder(&mut self) -> &mut Bench {
        self
    }
    fn grip(&mut self) -> &mut Bench {
        self
    }
    fn name(&self) -> &'static str {
        "bench"
    }
}

/// Manual clock, no fade-in, Z_A = 0 (so the torque requested is the road torque alone),
/// road torque from the bus unless `road_off`.
fn config(edit: impl FnOnce(&mut RawConfig)) -> Config {
    let mut raw = Config::default().into_raw();
    raw.loop_.clock = ClockKind::Manual;
    raw.limits.fade_in_s = 0.0;
    raw.controller.fixed_z_a = Impedance::new(0.0, 0.0);
    raw.controller.z_a_initial = Impedance::new(0.0, 0.0);
    raw.road.source = RoadSource::Bus;
    raw.road.max_nm = 50.0;
    edit(&mut raw);
    Config::from_raw(raw).unwrap_or_else(|e| panic!("{e}"))
}

struct Loop<S: DriverSet> {
    core: LoopCore<S>,
    shared: Arc<Shared>,
    tick: u64,
    wheel: Vec<WheelRecord>,
    status: Vec<StatusRecord>,
}

impl Loop<SimRig> {
    /// On the simulated set, its world stepped by the loop.
    fn sim(cfg: &Config) -> Self {
        let mut lp = Loop::new(cfg, sim_rig(cfg));
        lp.core
            .set_world(Some(hsc_daemon::runtime::WorldHook::sim_rig()));
        lp
    }
}

impl<S: DriverSet> Loop<S> {
    fn new(cfg: &Config, drivers: S) -> Self {
        let ctl = Controller::new(controller_config(cfg)).unwrap_or_else(|e| panic!("{e}"));
        let shared = Arc::new(Shared::new(1000));
        let core = LoopCore::new(
            cfg,
            LoopParams::from_config(cfg, None),
            drivers,
            ctl,
            None,
            shared.clone(),
            0,
        );
        Self {
            core,
            shared,
            tick: 0,
            wheel: Vec::new(),
            status: Vec::new(),
        }
    }

    fn run(&mut self, ticks: u64) {
        for _ in 0..ticks {
            let ns = self.tick * PERIOD_NS;
            self.core.tick(self.tick, ns, ns);
            self.tick += 1;
            let o = &self.shared.outputs;
            while let Some(w) = o.wheel.pop() {
                self.wheel.push(w);
            }
            while let Some(s) = o.status.pop() {
                self.status.push(s);
            }
            while o.events.pop().is_some() {}
            while o.authority.pop().is_some() {}
            while o.applied.pop().is_some() {}
        }
    }

    fn command(&self, kind: CommandKind) {
        let cmd = LoopCommand {
            seq: 1,
            command: 0,
            verdict: Ok(kind),
            params: None,
            controller: None,
            recv_utime: 0,
            utime: 0,
        };
        assert!(self.shared.inputs.commands.push(cmd).is_ok());
    }

    fn road(&self, seq: i64, torque_nm: f64) {
        let m = RoadSample {
            seq,
            recv_utime: 0,
            tick: -1,
            valid_ticks: 1,
            trial_id: -1,
            torque_nm,
        };
        assert!(self.shared.inputs.road.push(m).is_ok());
    }

    fn last(&self) -> WheelRecord {
        *self
            .wheel
            .last()
            .unwrap_or_else(|| panic!("no wheel state"))
    }
}

fn sim_rig(cfg: &Config) -> SimRig {
    SimRig::new(&sim_config(cfg, FaultPlan::new())).unwrap_or_else(|e| panic!("{e}"))
}

/// Armed (torque enabled, fixed Z_A = 0), then a road torque far above the hard clip: the
/// motor gets at most `limits.torque_max_nm`, after the slew limit, and the request telemetry
/// shows the whole tau_V.
fn huge_road_torque_is_clipped<S: DriverSet>(lp: &mut Loop<S>) {
    lp.command(CommandKind::Arm);
    lp.run(5);
    assert_eq!(lp.last().state, DaemonState::Armed);
    lp.road(1, 45.0);
    lp.run(200);
    for w in &lp.wheel {
        assert!(w.torque_applied_nm.abs() <= 5.0 + 1e-12, "{w:?}");
    }
    let w = lp.last();
    assert_eq!(w.torque_applied_nm, 5.0);
    assert_eq!(w.torque_requested_nm, 45.0, "the request includes tau_V");
    assert_ne!(w.limiter_bits & wheel_state_t::LIMIT_CLIP, 0);
    assert_eq!(w.fault_bits, 0);
    // The slew limit (200 N·m/s) acted on the way up: 0.2 N·m per tick.
    let first = lp.wheel.iter().find(|w| w.torque_applied_nm > 0.0);
    assert!(first.is_some_and(|w| (w.torque_applied_nm - 0.2).abs() < 1e-9));
}

/// One message, held for the whole test.
fn never_stale(raw: &mut RawConfig) {
    raw.road.stale_timeout_s = 10.0;
}

#[test]
fn a_huge_road_torque_is_clipped_at_torque_max_on_the_sim_set() {
    let cfg = config(never_stale);
    let mut lp = Loop::sim(&cfg);
    huge_road_torque_is_clipped(&mut lp);
    // The plant felt it: the wheel turned counter-clockwise.
    assert!(lp.last().angle_rad > 0.01, "{:?}", lp.last());
}

#[test]
fn a_huge_road_torque_is_clipped_at_torque_max_on_a_set_without_plant() {
    let cfg = config(never_stale);
    let bench = Bench::default();
    let commands = bench.commands.clone();
    let mut lp = Loop::new(&cfg, bench);
    huge_road_torque_is_clipped(&mut lp);
    let sent = commands.lock().unwrap_or_else(|e| e.into_inner()).clone();
    assert!(
        sent.iter().all(|t| t.abs() <= 5.0),
        "motor commands beyond the clip"
    );
    assert_eq!(sent.last().copied(), Some(5.0));
}

#[test]
fn a_stale_road_torque_fades_to_zero_with_a_status_flag_not_a_fault() {
    // 50 ms stale timeout, 200 ms fade (the defaults), no slew in the way.
    let cfg = config(|raw| raw.limits.slew_max_nm_per_s = 1e5);
    let bench = Bench::default();
    let mut lp = Loop::new(&cfg, bench);
    lp.command(CommandKind::Arm);
    lp.run(1);
    lp.road(1, 2.0);
    let start = lp.tick;
    lp.run(400);
    let at = |dt: u64| {
        lp.wheel
            .iter()
            .find(|w| w.tick == start + dt)
            .map_or(f64::NAN, |w| w.torque_requested_nm)
    };
    // Taken in on tick `start` (loop time start ms): fresh for 50 ms, then linear to 0.
    assert_eq!(at(0), 2.0);
    assert_eq!(at(50), 2.0);
    assert!((at(150) - 1.0).abs() < 1e-9, "{}", at(150));
    assert!((at(200) - 0.5).abs() < 1e-9, "{}", at(200));
    assert_eq!(at(250), 0.0);
    assert_eq!(at(399), 0.0);
    assert!(lp.wheel.iter().all(|w| w.fault_bits == 0));
    assert_eq!(lp.last().state, DaemonState::Armed, "stale is not a fault");
    // Statuses (every 100 ticks) carry the value in use, its age and the stale flag.
    let st = |tick: u64| {
        lp.status
            .iter()
            .find(|s| s.tick == tick)
            .copied()
            .unwrap_or_else(|| panic!("no status at {tick}"))
    };
    // Taken in on tick 1: 99 and 199 ms old at the statuses of ticks 100 and 200.
    assert_eq!(start, 1);
    let s100 = st(100);
    assert!(s100.road_stale && (s100.road_torque_nm - 2.0 * 0.755).abs() < 1e-9);
    let s200 = st(200);
    assert!(s200.road_stale && (s200.road_torque_nm - 2.0 * 0.255).abs() < 1e-9);
    assert!(
        s200.road_age_s
            .is_some_and(|a| (a - (200 - start) as f64 * 1e-3).abs() < 1e-9)
    );
    let s400 = st(400);
    assert!(s400.road_stale && s400.road_torque_nm == 0.0);
    // A new message: fresh again at once.
    lp.road(2, -1.0);
    lp.run(1);
    assert_eq!(lp.last().torque_requested_nm, -1.0);
}

#[test]
fn road_torque_off_changes_nothing() {
    let cfg = config(|raw| raw.road.source = RoadSource::None);
    let cfg_default = {
        let mut raw = Config::default().into_raw();
        raw.loop_.clock = ClockKind::Manual;
        Config::from_raw(raw).unwrap_or_else(|e| panic!("{e}"))
    };
    assert_eq!(
        cfg_default.road().source,
        RoadSource::None,
        "off by default"
    );
    let mut lp = Loop::sim(&cfg);
    lp.command(CommandKind::Arm);
    lp.run(5);
    lp.road(1, 3.0);
    lp.run(100);
    assert!(
        lp.wheel.iter().all(|w| w.torque_applied_nm == 0.0
            && w.torque_requested_nm == 0.0
            && w.angle_rad == 0.0)
    );
    assert!(
        lp.status
            .iter()
            .all(|s| s.road_torque_nm == 0.0 && !s.road_stale && s.road_age_s.is_none())
    );
}

/// An intent holding theta_H at +0.3 rad (K_H 1) and a simulated human whose hands aim at
/// −0.3 rad through a stiff grip: the wheel goes where the hands are, not where the intent says;
/// the controller's theta_H (wheel_state_t.theta_h_rad) is still the intent's.
#[test]
fn the_simulated_human_follows_hsc_sim_human_not_the_intent() {
    let cfg = config(|raw| {
        raw.road.source = RoadSource::None;
        raw.watchdog.intent_stale_s = 1000.0;
    });
    let mut lp = Loop::sim(&cfg);
    let mut a = [0.0; MAX_PREVIEW];
    a[0] = 0.3;
    let human = IntentSample {
        seq: 1,
        utime: 0,
        recv_utime: 0,
        preview_start_utime: 0,
        preview_start_sample: -1,
        ts_s: 0.1,
        n: 1,
        angles_rad: a,
        z_h: Some(Impedance::new(0.5, 1.0)),
    };
    assert!(lp.shared.inputs.human.push(human).is_ok());
    lp.run(3000);
    let intent_driven = lp.last().angle_rad;
    assert!(
        (intent_driven - 0.3).abs() < 0.02,
        "the intent-driven human holds 0.3 rad: {intent_driven}"
    );
    // Hands at -0.3 rad, held (rate 0) by one message, refreshed every 20 ms.
    let sim = |seq: i64| SimHumanSample {
        seq,
        recv_utime: 0,
        tick: -1,
        valid_ticks: 1,
        trial_id: -1,
        target_angle_rad: -0.3,
        target_rate_rad_s: 0.0,
        z_h: Impedance::new(0.2, 5.0),
    };
    for i in 0..150 {
        assert!(lp.shared.inputs.sim_human.push(sim(i)).is_ok());
        lp.run(20);
    }
    let w = lp.last();
    assert!((w.angle_rad + 0.3).abs() < 0.02, "the hands' target: {w:?}");
    assert!(
        (w.theta_h_rad - 0.3).abs() < 1e-12,
        "theta_H is the intent's"
    );
    let st = *lp.status.last().unwrap_or_else(|| panic!("status"));
    assert!(st.sim_human_active && !st.sim_human_stale);
    // No more messages: stale after 50 ms, back to the intent-driven human.
    lp.run(3000);
    assert!((lp.last().angle_rad - 0.3).abs() < 0.02, "{:?}", lp.last());
    let st = *lp.status.last().unwrap_or_else(|| panic!("status"));
    assert!(!st.sim_human_active && st.sim_human_stale);
}

/// The target is held between messages, its angle extrapolated with its rate.
#[test]
fn a_sim_human_target_is_extrapolated_with_its_rate() {
    let cfg = config(|raw| {
        raw.road.source = RoadSource::None;
        raw.sim_human.stale_timeout_s = 10.0;
    });
    let mut lp = Loop::sim(&cfg);
    let m = SimHumanSample {
        seq: 1,
        recv_utime: 0,
        tick: -1,
        valid_ticks: 1,
        trial_id: -1,
        target_angle_rad: 0.0,
        target_rate_rad_s: 0.1,
        z_h: Impedance::new(0.5, 20.0),
    };
    assert!(lp.shared.inputs.sim_human.push(m).is_ok());
    lp.run(4000);
    // 4 s at 0.1 rad/s: about 0.4 rad (a stiff grip follows the ramp with a small lag).
    let a = lp.last().angle_rad;
    assert!((a - 0.4).abs() < 0.02, "{a}");
}
