//! The hardware driver set: [`HardwareSet`] owns the IO thread; [`HwMotor`], [`HwEncoder`] and
//! [`HwGrip`] are the RT-side handles. A handle call never blocks and never allocates: reads
//! copy the newest sample out of a seqlock, commands go into a bounded wait-free ring (`shared`).
//!
//! Fault rules (drivers/PROTOCOL.md §6):
//! - while the link has a condition (not connected, sample timeout, CRC threshold,
//!   incompatible), every read and every motor command fails with its kind;
//! - every fault onset (including one-shot ones: a sample gap, a device fault report, a refused
//!   command) fails the next encoder read once and latches the motor: `set_torque_nm` fails
//!   until `enable` is called again. Nothing re-enables the motor but an explicit `enable`.

use std::path::PathBuf;
use std::sync::Arc;
use std::time::{Duration, Instant};

use crate::error::{Error, ErrorKind, ErrorType};
use crate::set::DriverSet;
use crate::traits::{Encoder, EncoderReading, GripForce, Motor};

use super::calibration::HardwareCalibration;
use super::io::{self, IoConfig};
use super::link::{LinkConfig, LinkFault};
use super::message::{fault_bits, sample_flags};
use super::shared::{Command, Shared};
use super::stats::LinkStats;

/// Everything the hardware set needs.
#[derive(Debug, Clone)]
pub struct HardwareConfig {
    /// Serial device (or a symlink to it, which is reopened by name after a disconnect).
    pub device: PathBuf,
    /// Serial baud rate.
    pub baud: u32,
    /// Every scale between the device's raw numbers and SI values.
    pub calibration: HardwareCalibration,
    /// Host-side link supervision (timeouts, tolerated losses).
    pub link: LinkConfig,
    /// Device-side watchdog sent in CONFIG, ms.
    pub watchdog_ms: u16,
    /// Device sample period asked for in CONFIG, µs (the loop rate).
    pub sample_period_us: u32,
    /// HEARTBEAT when no other command went out for this long, µs.
    pub heartbeat_interval_us: u64,
    /// Time between attempts to (re)open the port, µs.
    pub reopen_interval_us: u64,
}

impl HardwareConfig {
    /// Defaults for everything but the device and its calibration: 921,600 baud, 1 kHz, a
    /// 20 ms device watchdog, 50 ms host sample timeout.
    pub fn new(device: impl Into<PathBuf>, calibration: HardwareCalibration) -> Self {
        Self {
            device: device.into(),
            baud: 921_600,
            calibration,
            link: LinkConfig::default(),
            watchdog_ms: 20,
            sample_period_us: 1000,
            heartbeat_interval_us: 20_000,
            reopen_interval_us: 200_000,
        }
    }
}

/// A hardware driver error.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum HwError {
    /// The link is unhealthy (timeout, disconnect, device fault, ...).
    #[error(transparent)]
    Link(#[from] LinkFault),
    /// A torque command that is NaN or infinite (the value); nothing was sent.
    #[error("non-finite torque command {0}")]
    NonFinite(f64),
    /// The device flags the grip ADC saturated, or it reads at or above the calibrated
    /// `adc_max` (the raw value).
    #[error("grip ADC saturated ({0})")]
    GripSaturated(u16),
    /// The IO thread has not taken the previous motor command yet.
    #[error("motor command queue full (IO thread behind)")]
    QueueFull,
    /// The IO thread could not be started (why).
    #[error("could not start the bridge: {0}")]
    Start(String),
    /// The link was not up with the device configured and sampling within the wait (how
    /// long, and why).
    #[error("bridge not ready after {0:?}: {1}")]
    NotReady(Duration, String),
}

impl Error for HwError {
    fn kind(&self) -> ErrorKind {
        match self {
            HwError::Link(f) => f.kind(),
            HwError::NonFinite(_) | HwError::GripSaturated(_) => ErrorKind::OutOfRange,
            HwError::QueueFull | HwError::NotReady(..) => ErrorKind::Timeout,
            HwError::Start(_) => ErrorKind::Disconnected,
        }
    }
}

/// Handle to the link statistics, cheap to clone and read from any thread.
#[derive(Debug, Clone)]
pub struct LinkStatsHandle(Arc<Shared>);

impl LinkStatsHandle {
    /// The counters now (a consistent copy).
    pub fn snapshot(&self) -> LinkStats {
        self.0.counters.snapshot()
    }
    /// The link's current condition (None: healthy).
    pub fn condition(&self) -> Option<LinkFault> {
        self.0.condition()
    }
}

/// The motor amplifier behind the bridge.
#[derive(Debug)]
pub struct HwMotor {
    shared: Arc<Shared>,
    cal: HardwareCalibration,
    enabled: bool,
    events_at_enable: u64,
}

/// The steering encoder behind the bridge.
#[derive(Debug)]
pub struct HwEncoder {
    shared: Arc<Shared>,
    cal: HardwareCalibration,
    events_seen: u64,
}

/// The grip-force sensor behind the bridge.
#[derive(Debug)]
pub struct HwGrip {
    shared: Arc<Shared>,
    cal: HardwareCalibration,
}

impl ErrorType for HwMotor {
    type Error = HwError;
}
impl ErrorType for HwEncoder {
    type Error = HwError;
}
impl ErrorType for HwGrip {
    type Error = HwError;
}

impl HwMotor {
    /// Whether the motor is enabled from the host's point of view.
    pub fn is_enabled(&self) -> bool {
        self.enabled
    }
}

impl Motor for HwMotor {
    fn set_torque_nm(&mut self, wheel_torque_nm: f64) -> Result<(), HwError> {
        if !wheel_torque_nm.is_finite() {
            return Err(HwError::NonFinite(wheel_torque_nm));
        }
        if !self.enabled {
            return Ok(()); // as the simulated motor: a disabled motor drops commands
        }
        let fault = self.shared.condition().or_else(|| {
            (self.shared.events() != self.events_at_enable)
                .then(|| self.shared.last_event().unwrap_or(LinkFault::Disconnected))
        });
        if let Some(f) = fault {
            self.enabled = false;
            self.shared.send_disable();
            return Err(f.into());
        }
        let current_ma = self.cal.current_ma(wheel_torque_nm);
        if !self.shared.send(Command::Current { current_ma }) {
            self.enabled = false;
            self.shared.send_disable();
            return Err(HwError::QueueFull);
        }
        Ok(())
    }

    fn enable(&mut self) -> Result<(), HwError> {
        if let Some(f) = self.shared.condition() {
            return Err(f.into());
        }
        // The device clears its latched faults on ENABLE when their cause is gone, and starts
        // at zero current; a refusal comes back as a REJECT, which latches us again.
        self.events_at_enable = self.shared.events();
        if !self.shared.send(Command::Enable) {
            return Err(HwError::QueueFull);
        }
        self.enabled = true;
        Ok(())
    }

    fn disable(&mut self) -> Result<(), HwError> {
        self.enabled = false;
        self.shared.send_disable();
        match self.shared.condition() {
            Some(f @ (LinkFault::NotConnected | LinkFault::Disconnected)) => Err(f.into()),
            _ => Ok(()),
        }
    }
}

impl Encoder for HwEncoder {
    fn read(&mut self) -> Result<EncoderReading, HwError> {
        if let Some(f) = self.shared.condition() {
            return Err(f.into());
        }
        let events = self.shared.events();
        if events != self.events_seen {
            self.events_seen = events;
            match self.shared.last_event() {
                // The motor's own business, reported through the motor.
                Some(LinkFault::Device { .. } | LinkFault::Rejected { .. }) | None => {}
                Some(f) => return Err(f.into()),
            }
        }
        let l = self.shared.latest().ok_or(LinkFault::NotConnected)?;
        if l.fault_bits & fault_bits::ENCODER != 0 {
            return Err(LinkFault::Device { bits: l.fault_bits }.into());
        }
        Ok(EncoderReading {
            counts: self.cal.counts(l.raw_count),
            angle_rad: self.cal.angle_rad(l.raw_count),
        })
    }
}

impl GripForce for HwGrip {
    fn read_n(&mut self) -> Result<f64, HwError> {
        if let Some(f) = self.shared.condition() {
            return Err(f.into());
        }
        let l = self.shared.latest().ok_or(LinkFault::NotConnected)?;
        if l.fault_bits & fault_bits::GRIP != 0 {
            return Err(HwError::GripSaturated(l.grip_adc));
        }
        self.cal
            .grip_n(l.grip_adc)
            .ok_or(HwError::GripSaturated(l.grip_adc))
    }
}

/// The hardware driver set: the serial bridge's IO thread and the three handles.
#[derive(Debug)]
pub struct HardwareSet {
    motor: HwMotor,
    encoder: HwEncoder,
    grip: HwGrip,
    shared: Arc<Shared>,
    io: Option<std::thread::JoinHandle<()>>,
}

impl HardwareSet {
    /// Starts the IO thread (which opens the port, handshakes and configures the device in the
    /// background) and returns at once. Use [`HardwareSet::wait_ready`] before the loop starts.
    pub fn start(cfg: HardwareConfig) -> Result<Self, HwError> {
        cfg.calibration
            .validate()
            .map_err(|e| HwError::Start(e.to_string()))?;
        let shared = Arc::new(Shared::new().map_err(|e| HwError::Start(e.to_string()))?);
        let current_limit_ma = (cfg.calibration.motor.current_limit_a * 1000.0).round() as u32;
        let io_cfg = IoConfig {
            device: cfg.device.clone(),
            baud: cfg.baud,
            link: cfg.link,
            current_limit_ma,
            watchdog_ms: cfg.watchdog_ms,
            sample_period_us: cfg.sample_period_us,
            heartbeat_interval_us: cfg.heartbeat_interval_us,
            reopen_interval_us: cfg.reopen_interval_us,
        };
        let s = shared.clone();
        let io = std::thread::Builder::new()
            .name("hsc-bridge-io".into())
            .spawn(move || io::run(io_cfg, s))
            .map_err(|e| HwError::Start(e.to_string()))?;
        let cal = cfg.calibration;
        Ok(Self {
            motor: HwMotor {
                shared: shared.clone(),
                cal,
                enabled: false,
                events_at_enable: 0,
            },
            encoder: HwEncoder {
                shared: shared.clone(),
                cal,
                events_seen: 0,
            },
            grip: HwGrip {
                shared: shared.clone(),
                cal,
            },
            shared,
            io: Some(io),
        })
    }

    /// Blocks (not for the RT loop) until the link is up, the device configured and sampling,
    /// or `timeout` passes.
    pub fn wait_ready(&mut self, timeout: Duration) -> Result<(), HwError> {
        let start = Instant::now();
        loop {
            let ready = self.shared.condition().is_none()
                && self
                    .shared
                    .latest()
                    .is_some_and(|l| l.flags & sample_flags::CONFIGURED != 0);
            if ready {
                // Faults seen while connecting are history, not news for the loop.
                self.encoder.events_seen = self.shared.events();
                return Ok(());
            }
            if start.elapsed() > timeout {
                let why = self
                    .shared
                    .condition()
                    .map_or("device not configured".to_owned(), |f| f.to_string());
                return Err(HwError::NotReady(timeout, why));
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }

    /// Link statistics, for HSC_STATUS and logs.
    pub fn stats(&self) -> LinkStatsHandle {
        LinkStatsHandle(self.shared.clone())
    }

    /// The newest measured wheel torque (from the measured current), N·m.
    pub fn measured_wheel_torque_nm(&self) -> Option<f64> {
        self.shared
            .latest()
            .map(|l| self.motor.cal.wheel_torque_nm(l.current_ma))
    }

    /// The newest raw sample fields: (raw count, grip ADC, current mA, fault bits, flags).
    pub fn raw(&self) -> Option<(i64, u16, i32, u16, u8)> {
        self.shared
            .latest()
            .map(|l| (l.raw_count, l.grip_adc, l.current_ma, l.fault_bits, l.flags))
    }

    /// The newest sample as published (one consistent copy, with its `sample_seq` and
    /// `device_time_us`), for tools that time samples by the device's clock.
    pub fn latest_sample(&self) -> Option<super::shared::Latest> {
        self.shared.latest()
    }
}

impl Drop for HardwareSet {
    /// Sends DISABLE (the IO thread does on its way out) and joins the IO thread.
    fn drop(&mut self) {
        self.shared.send_disable();
        self.shared
            .stop
            .store(true, std::sync::atomic::Ordering::Release);
        self.shared.wake();
        if let Some(h) = self.io.take() {
            let _ = h.join();
        }
    }
}

impl DriverSet for HardwareSet {
    type Motor = HwMotor;
    type Encoder = HwEncoder;
    type Grip = HwGrip;

    fn motor(&mut self) -> &mut HwMotor {
        &mut self.motor
    }
    fn encoder(&mut self) -> &mut HwEncoder {
        &mut self.encoder
    }
    fn grip(&mut self) -> &mut HwGrip {
        &mut self.grip
    }
    fn name(&self) -> &'static str {
        "hardware"
    }
}
