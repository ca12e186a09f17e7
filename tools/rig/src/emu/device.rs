//! The emulated microcontroller, pure: the protocol's device-side rules (drivers/PROTOCOL.md §5)
//! including the binding watchdog, in front of the simulated wheel plant and human
//! (`hsc_drivers::SimRig`). Time is passed in (`now_us`, the device clock).

use hsc_control::{Impedance, Scenario};
use hsc_drivers::hardware::HardwareCalibration;
use hsc_drivers::hardware::message::{fault_bits, reject_reason, sample_flags};
use hsc_drivers::hardware::{DeviceMsg, HostMsg, PROTOCOL_VERSION, Sample};
use hsc_drivers::{DriverSet, Encoder, GripForce, Motor, SimRig};

/// Watchdog before the first CONFIG, ms (PROTOCOL.md §5).
pub const DEFAULT_WATCHDOG_MS: u16 = 50;
/// Sample period before the first CONFIG, µs.
pub const DEFAULT_SAMPLE_PERIOD_US: u32 = 1000;

/// What a step of the device did, for the trace.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Note {
    /// No valid command within the watchdog period: torque cut, WATCHDOG latched.
    WatchdogTrip,
}

/// The device.
#[derive(Debug)]
pub struct Device {
    /// The device's physical truth (what hsc-calibrate has to find out).
    truth: HardwareCalibration,
    rig: SimRig,
    scenario: Option<Scenario>,
    scenario_t0_us: Option<u64>,
    /// Version HELLO_REPLY claims (`--protocol-version`, to test the host's refusal).
    pub protocol_version: u16,
    /// Firmware id HELLO_REPLY reports.
    pub firmware: u32,
    handshaken: bool,
    configured: bool,
    enabled: bool,
    watchdog_us: u64,
    current_limit_ma: u32,
    sample_period_us: u32,
    last_cmd_us: u64,
    setpoint_ma: i32,
    latched: u16,
    rx_bad: bool,
    last_seq: u32,
    sample_seq: u32,
    last_step_us: Option<u64>,
}

impl Device {
    /// A device before any HELLO: default watchdog and sample period, amplifier off.
    /// `truth` is its physical calibration, `scenario` (if any) drives the simulated human
    /// from the first ENABLE.
    pub fn new(truth: HardwareCalibration, mut rig: SimRig, scenario: Option<Scenario>) -> Self {
        // The plant's motor is the bare actuator; enabling is this device's business.
        let _ = rig.motor().enable();
        Self {
            truth,
            rig,
            scenario,
            scenario_t0_us: None,
            protocol_version: PROTOCOL_VERSION,
            firmware: 0x0001_0000,
            handshaken: false,
            configured: false,
            enabled: false,
            watchdog_us: u64::from(DEFAULT_WATCHDOG_MS) * 1000,
            current_limit_ma: (truth.motor.current_limit_a * 1000.0) as u32,
            sample_period_us: DEFAULT_SAMPLE_PERIOD_US,
            last_cmd_us: 0,
            setpoint_ma: 0,
            latched: 0,
            rx_bad: false,
            last_seq: 0,
            sample_seq: 0,
            last_step_us: None,
        }
    }

    /// USB re-enumeration (unplug): the protocol state is lost, the amplifier is off; the
    /// shaft, the plant and the encoder counter carry on (the MCU is powered by the rig).
    pub fn reset_link(&mut self) {
        self.handshaken = false;
        self.configured = false;
        self.enabled = false;
        self.setpoint_ma = 0;
        self.watchdog_us = u64::from(DEFAULT_WATCHDOG_MS) * 1000;
        self.sample_period_us = DEFAULT_SAMPLE_PERIOD_US;
    }

    /// Sample period now (CONFIG's, else the default), µs.
    pub fn sample_period_us(&self) -> u32 {
        self.sample_period_us
    }
    /// Whether the amplifier is enabled (ENABLE received, no watchdog trip since).
    pub fn is_enabled(&self) -> bool {
        self.enabled
    }
    /// The commanded motor current, mA (0 when disabled).
    pub fn setpoint_ma(&self) -> i32 {
        self.setpoint_ma
    }
    /// Latched fault bits (`fault_bits::*`), cleared by the next ENABLE.
    pub fn latched(&self) -> u16 {
        self.latched
    }
    /// The simulated plant and human behind the device.
    pub fn rig(&self) -> &SimRig {
        &self.rig
    }
    /// First ENABLE, device µs (the scenario's and the fault schedule's time 0).
    pub fn first_enable_us(&self) -> Option<u64> {
        self.scenario_t0_us
    }
    /// Wheel torque the amplifier produces now, N·m (0 when disabled).
    pub fn wheel_torque_nm(&self) -> f64 {
        self.rig.motor_ref().applied_wheel_torque_nm()
    }

    /// A frame with a bad CRC arrived (reported as RX_CRC in the next sample).
    pub fn bad_frame(&mut self) {
        self.rx_bad = true;
    }

    /// Handles one host message; returns the reply, if any.
    pub fn on_host(&mut self, msg: HostMsg, now_us: u64) -> Option<DeviceMsg> {
        if let HostMsg::Hello { nonce, .. } = msg {
            // A new handshake is a new session: whatever ran before stops.
            self.reset_link();
            self.handshaken = true;
            return Some(DeviceMsg::HelloReply {
                version: self.protocol_version,
                nonce,
                firmware: self.firmware,
                sample_period_us: self.sample_period_us,
                max_current_ma: (self.truth.motor.current_limit_a * 1000.0) as u32,
            });
        }
        if !self.handshaken {
            return None; // PROTOCOL.md §5: ignored before HELLO
        }
        let seq = msg.seq().unwrap_or(0);
        self.last_seq = seq;
        let reject = |reason| Some(DeviceMsg::Reject { seq, reason });
        match msg {
            HostMsg::Hello { .. } => None,
            HostMsg::Config {
                current_limit_ma,
                watchdog_ms,
                sample_period_us,
                ..
            } => {
                if self.enabled {
                    return reject(reject_reason::BUSY);
                }
                let max_ma = (self.truth.motor.current_limit_a * 1000.0) as u32;
                let ok = (1..=1000).contains(&watchdog_ms)
                    && (250..=4000).contains(&sample_period_us)
                    && current_limit_ma <= max_ma;
                if !ok {
                    return reject(reject_reason::OUT_OF_RANGE);
                }
                self.current_limit_ma = current_limit_ma;
                self.watchdog_us = u64::from(watchdog_ms) * 1000;
                self.sample_period_us = sample_period_us;
                self.configured = true;
                None
            }
            HostMsg::Enable { .. } => {
                if !self.configured {
                    return reject(reject_reason::NOT_CONFIGURED);
                }
                self.latched = 0; // no persistent cause is emulated
                self.enabled = true;
                self.setpoint_ma = 0;
                self.last_cmd_us = now_us;
                self.scenario_t0_us.get_or_insert(now_us);
                None
            }
            HostMsg::Disable { .. } => {
                self.enabled = false;
                self.setpoint_ma = 0;
                None
            }
            HostMsg::MotorCurrent { current_ma, .. } => {
                if self.enabled {
                    let lim = i32::try_from(self.current_limit_ma).unwrap_or(i32::MAX);
                    self.setpoint_ma = current_ma.clamp(-lim, lim);
                    self.last_cmd_us = now_us;
                }
                None
            }
            HostMsg::Heartbeat { .. } => None,
        }
    }

    /// Advances to `now_us`: watchdog, human, plant; returns the fault report (if the watchdog
    /// tripped) and the sample (once handshaken).
    pub fn step(&mut self, now_us: u64, out: &mut Vec<DeviceMsg>) -> Option<Note> {
        let mut note = None;
        if self.enabled && now_us.saturating_sub(self.last_cmd_us) > self.watchdog_us {
            // The binding rule: no valid command within the watchdog → zero torque + report.
            self.enabled = false;
            self.setpoint_ma = 0;
            self.latched |= fault_bits::WATCHDOG;
            note = Some(Note::WatchdogTrip);
            out.push(DeviceMsg::Fault {
                device_time_us: now_us as u32,
                fault_bits: self.latched,
                last_seq: self.last_seq,
            });
        }
        self.feed_human(now_us);
        let dt_s = self
            .last_step_us
            .map_or(0.0, |t| now_us.saturating_sub(t) as f64 * 1e-6);
        self.last_step_us = Some(now_us);
        let wheel_nm = if self.enabled {
            self.truth.wheel_torque_nm(self.setpoint_ma)
        } else {
            0.0
        };
        let _ = self.rig.motor().set_torque_nm(wheel_nm);
        if dt_s > 0.0 {
            // A long gap (the host stalled us) is integrated in 10 ms pieces.
            let mut left = dt_s;
            while left > 0.0 {
                let h = left.min(0.01);
                let _ = self.rig.step(h);
                left -= h;
            }
        }
        if !self.handshaken {
            return note;
        }
        let counts = self.rig.encoder().read().map_or(0, |r| r.counts);
        // Raw count as the device sees it: its own direction and zero.
        let raw = i64::from(self.truth.encoder.direction) * counts + self.truth.encoder.zero_count;
        let force_n = self.rig.grip().read_n().unwrap_or(0.0);
        let adc = force_n / self.truth.grip.newtons_per_count + self.truth.grip.adc_zero;
        let adc = adc.round().clamp(0.0, f64::from(u16::MAX)) as u16;
        let mut bits = self.latched;
        if self.rx_bad {
            bits |= fault_bits::RX_CRC;
            self.rx_bad = false;
        }
        if adc >= self.truth.grip.adc_max {
            bits |= fault_bits::GRIP;
        }
        let flags = (u8::from(self.enabled) * sample_flags::ENABLED)
            | (u8::from(self.configured) * sample_flags::CONFIGURED);
        // The measured current is what the amplifier delivers (the plant's lagged motor torque).
        let motor_nm = self.rig.motor_ref().motor_torque_nm();
        let current_ma = (f64::from(self.truth.motor.direction) * motor_nm
            / self.truth.motor.torque_constant_nm_per_a
            * 1000.0)
            .round() as i32;
        self.sample_seq = self.sample_seq.wrapping_add(1);
        out.push(DeviceMsg::Sample(Sample {
            sample_seq: self.sample_seq,
            device_time_us: now_us as u32,
            encoder_count: raw as i32, // wraps, as a 32-bit hardware counter does
            grip_adc: adc,
            current_ma,
            fault_bits: bits,
            flags,
            last_seq: self.last_seq,
        }));
        note
    }

    /// The simulated hand, set by hand (the emulator's stdin `hand` / `release` commands, for
    /// guided calibration): it holds the wheel toward `angle_rad` with `z`; a scenario, once
    /// started, takes over again at the next step.
    pub fn set_hand(&mut self, angle_rad: f64, z: Impedance) -> Result<(), hsc_drivers::SimError> {
        self.scenario = None;
        self.rig.set_human_target(angle_rad, 0.0, z)
    }

    fn feed_human(&mut self, now_us: u64) {
        let (Some(sc), Some(t0)) = (&self.scenario, self.scenario_t0_us) else {
            return;
        };
        let t = now_us.saturating_sub(t0) as f64 * 1e-6;
        let k = (t / sc.ts_s()).floor() as usize;
        let z: Impedance = sc.z_h_at(k);
        let (a, r) = (sc.human_intent_rad(t), sc.human_intent_rate_rad_s(t));
        let _ = self.rig.set_human_target(a, r, z);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use hsc_drivers::SimConfig;

    fn device() -> Device {
        let rig = SimRig::new(&SimConfig::default()).unwrap_or_else(|e| panic!("{e}"));
        Device::new(HardwareCalibration::nominal(), rig, None)
    }

    fn configured(watchdog_ms: u16) -> Device {
        let mut d = device();
        assert!(matches!(
            d.on_host(
                HostMsg::Hello {
                    version: 1,
                    nonce: 9
                },
                0
            ),
            Some(DeviceMsg::HelloReply { nonce: 9, .. })
        ));
        let cfg = HostMsg::Config {
            seq: 1,
            current_limit_ma: 5000,
            watchdog_ms,
            sample_period_us: 1000,
        };
        assert_eq!(d.on_host(cfg, 0), None);
        d
    }

    fn samples(d: &mut Device, now_us: u64) -> Vec<DeviceMsg> {
        let mut out = Vec::new();
        d.step(now_us, &mut out);
        out
    }

    #[test]
    fn nothing_before_hello_and_no_enable_before_config() {
        let mut d = device();
        assert_eq!(d.on_host(HostMsg::Enable { seq: 1 }, 0), None);
        assert!(!d.is_enabled());
        assert!(
            samples(&mut d, 1000).is_empty(),
            "samples before the handshake"
        );
        d.on_host(
            HostMsg::Hello {
                version: 1,
                nonce: 1,
            },
            1000,
        );
        assert_eq!(
            d.on_host(HostMsg::Enable { seq: 2 }, 1000),
            Some(DeviceMsg::Reject {
                seq: 2,
                reason: reject_reason::NOT_CONFIGURED
            })
        );
        let s = samples(&mut d, 2000);
        assert!(matches!(
            s[..],
            [DeviceMsg::Sample(Sample {
                last_seq: 2,
                flags: 0,
                ..
            })]
        ));
    }

    #[test]
    fn watchdog_trips_after_the_timeout_and_only_commands_feed_it() {
        let mut d = configured(20);
        d.on_host(HostMsg::Enable { seq: 2 }, 1000);
        d.on_host(
            HostMsg::MotorCurrent {
                seq: 3,
                current_ma: 1000,
            },
            5000,
        );
        assert_eq!(d.setpoint_ma(), 1000);
        // Heartbeats do not feed it.
        d.on_host(HostMsg::Heartbeat { seq: 4 }, 20_000);
        assert!(
            samples(&mut d, 25_000).len() == 1 && d.is_enabled(),
            "exactly 20 ms is fine"
        );
        let out = samples(&mut d, 25_001);
        assert!(!d.is_enabled() && d.setpoint_ma() == 0);
        assert!(matches!(
            out[..],
            [
                DeviceMsg::Fault {
                    fault_bits: fault_bits::WATCHDOG,
                    last_seq: 4,
                    ..
                },
                DeviceMsg::Sample(Sample {
                    fault_bits: fault_bits::WATCHDOG,
                    ..
                })
            ]
        ));
        // Commands while tripped change nothing; only ENABLE clears it, at zero current.
        d.on_host(
            HostMsg::MotorCurrent {
                seq: 5,
                current_ma: 1000,
            },
            26_000,
        );
        assert_eq!(d.setpoint_ma(), 0);
        d.on_host(HostMsg::Enable { seq: 6 }, 27_000);
        assert!(d.is_enabled() && d.latched() == 0 && d.setpoint_ma() == 0);
    }

    #[test]
    fn current_is_clamped_config_is_refused_while_enabled_hello_resets() {
        let mut d = configured(50);
        d.on_host(HostMsg::Enable { seq: 2 }, 0);
        d.on_host(
            HostMsg::MotorCurrent {
                seq: 3,
                current_ma: -99_999,
            },
            1,
        );
        assert_eq!(d.setpoint_ma(), -5000);
        let busy = HostMsg::Config {
            seq: 4,
            current_limit_ma: 1,
            watchdog_ms: 5,
            sample_period_us: 1000,
        };
        assert_eq!(
            d.on_host(busy, 2),
            Some(DeviceMsg::Reject {
                seq: 4,
                reason: reject_reason::BUSY
            })
        );
        d.on_host(
            HostMsg::Hello {
                version: 1,
                nonce: 2,
            },
            3,
        );
        assert!(!d.is_enabled() && d.setpoint_ma() == 0);
        assert_eq!(
            d.on_host(HostMsg::Enable { seq: 5 }, 4),
            Some(DeviceMsg::Reject {
                seq: 5,
                reason: reject_reason::NOT_CONFIGURED
            })
        );
        let bad = HostMsg::Config {
            seq: 6,
            current_limit_ma: 1,
            watchdog_ms: 0,
            sample_period_us: 1000,
        };
        assert_eq!(
            d.on_host(bad, 5),
            Some(DeviceMsg::Reject {
                seq: 6,
                reason: reject_reason::OUT_OF_RANGE
            })
        );
    }

    #[test]
    fn torque_reaches_the_plant_through_the_truth() {
        let mut d = configured(1000);
        d.on_host(HostMsg::Enable { seq: 2 }, 0);
        // 1 A · 0.1 N·m/A · 4.8 = 0.48 N·m at the wheel.
        d.on_host(
            HostMsg::MotorCurrent {
                seq: 3,
                current_ma: 1000,
            },
            0,
        );
        for t in 1..=100 {
            samples(&mut d, t * 1000);
        }
        assert!(
            (d.wheel_torque_nm() - 0.48).abs() < 1e-9,
            "{}",
            d.wheel_torque_nm()
        );
        assert!(d.rig().wheel_state().angle_rad > 0.0);
        d.on_host(HostMsg::Disable { seq: 4 }, 100_000);
        samples(&mut d, 101_000);
        assert_eq!(d.wheel_torque_nm(), 0.0);
    }
}
