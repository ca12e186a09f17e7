//! The IO thread: the only code that touches the serial port. It opens the port (and reopens it
//! after the device disappears), runs the [`Link`] state machine with the monotonic clock,
//! publishes samples into the shared slot, and sends the handles' queued commands, numbering
//! them. It never enables the motor on its own: ENABLE goes out only when a handle queued it,
//! and a reconnect drops every command queued before it.

use std::io::{Read, Write};
use std::os::fd::AsRawFd;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

use serialport::TTYPort;

use super::frame::{self, Deframer};
use super::link::{Link, LinkConfig, Received};
use super::message::{DeviceMsg, HostMsg, sample_flags};
use super::shared::{Command, Latest, Shared, fault_to_word};
use super::stats::{LinkCounters, RttTracker};

/// What the IO thread needs to run the link.
#[derive(Debug, Clone)]
pub struct IoConfig {
    /// As [`super::HardwareConfig::device`].
    pub device: PathBuf,
    /// As [`super::HardwareConfig::baud`].
    pub baud: u32,
    /// As [`super::HardwareConfig::link`].
    pub link: LinkConfig,
    /// CONFIG sent after each handshake.
    pub current_limit_ma: u32,
    /// CONFIG's device watchdog, ms.
    pub watchdog_ms: u16,
    /// CONFIG's sample period, µs.
    pub sample_period_us: u32,
    /// HEARTBEAT when no other command went out for this long, µs.
    pub heartbeat_interval_us: u64,
    /// Time between attempts to (re)open the port, µs.
    pub reopen_interval_us: u64,
}

struct Io {
    cfg: IoConfig,
    shared: Arc<Shared>,
    link: Link,
    port: Option<TTYPort>,
    deframer: Deframer,
    rtt: RttTracker,
    seq: u32,
    last_tx_us: u64,
    last_open_try_us: Option<u64>,
    prev_raw: Option<i32>,
    raw_count: i64,
    events_seen: u64,
    /// When CONFIG last went out (it is repeated until a sample shows it applied).
    last_config_us: Option<u64>,
    epoch: Instant,
    out: Vec<u8>,
}

/// Runs until `shared.stop` is set; then sends DISABLE and returns.
pub fn run(cfg: IoConfig, shared: Arc<Shared>) {
    let mut io = Io {
        link: Link::new(cfg.link),
        cfg,
        shared,
        port: None,
        deframer: Deframer::new(),
        rtt: RttTracker::default(),
        seq: 0,
        last_tx_us: 0,
        last_open_try_us: None,
        prev_raw: None,
        raw_count: 0,
        events_seen: 0,
        last_config_us: None,
        epoch: Instant::now(),
        out: Vec::with_capacity(256),
    };
    while !io.shared.stop.load(Ordering::Acquire) {
        io.turn();
    }
    io.send(|seq| HostMsg::Disable { seq });
}

impl Io {
    fn now_us(&self) -> u64 {
        u64::try_from(self.epoch.elapsed().as_micros()).unwrap_or(u64::MAX)
    }

    fn turn(&mut self) {
        let now = self.now_us();
        if self.port.is_none() {
            self.try_open(now);
        }
        if let Some(hello) = self.link.poll(now) {
            self.write(&hello, now);
        }
        self.publish_state();
        self.send_commands();
        if self.link.is_up()
            && now.saturating_sub(self.last_tx_us) >= self.cfg.heartbeat_interval_us
        {
            self.send(|seq| HostMsg::Heartbeat { seq });
        }
        self.wait_and_read();
    }

    fn try_open(&mut self, now: u64) {
        if self
            .last_open_try_us
            .is_some_and(|t| now.saturating_sub(t) < self.cfg.reopen_interval_us)
        {
            return;
        }
        self.last_open_try_us = Some(now);
        let opened = serialport::new(self.cfg.device.to_string_lossy(), self.cfg.baud)
            .timeout(Duration::from_millis(20))
            .open_native();
        if let Ok(port) = opened {
            // A fresh device: nothing queued for the old one may reach it (an ENABLE in
            // particular), and the count unwrapping starts over.
            self.shared.clear_commands();
            self.port = Some(port);
            self.deframer = Deframer::new();
            self.prev_raw = None;
            self.link.connected();
            LinkCounters::add(&self.shared.counters.connects, 1);
            tracing::info!(device = %self.cfg.device.display(), "bridge port open");
        }
    }

    fn close(&mut self, why: &str) {
        if self.port.take().is_some() {
            tracing::warn!(device = %self.cfg.device.display(), why, "bridge port closed");
        }
        self.link.disconnected();
        self.last_open_try_us = Some(self.now_us());
    }

    fn publish_state(&mut self) {
        let s = &self.shared;
        s.condition
            .store(fault_to_word(self.link.condition()), Ordering::Release);
        s.device_bits
            .store(u64::from(self.link.device_bits()), Ordering::Release);
        let events = self.link.fault_events();
        if events != self.events_seen {
            self.events_seen = events;
            s.last_event
                .store(fault_to_word(self.link.last_event()), Ordering::Release);
            s.events.store(events, Ordering::Release);
            s.counters.fault_events.store(events, Ordering::Relaxed);
            if let Some(f) = self.link.last_event() {
                tracing::warn!(fault = %f, "bridge link fault");
            }
            // Host-side belt and braces: the device's watchdog will also cut torque, but a
            // DISABLE now is sooner.
            if self.link.is_up() {
                self.send(|seq| HostMsg::Disable { seq });
            }
        }
    }

    fn send_commands(&mut self) {
        while let Some(cmd) = self.shared.next_command() {
            if !self.link.is_up() {
                continue; // a command for a link that is down is void (never replayed later)
            }
            match cmd {
                Command::Enable => self.send(|seq| HostMsg::Enable { seq }),
                Command::Disable => self.send(|seq| HostMsg::Disable { seq }),
                Command::Current { current_ma } => {
                    self.send(|seq| HostMsg::MotorCurrent { seq, current_ma })
                }
            }
        }
    }

    fn send(&mut self, make: impl FnOnce(u32) -> HostMsg) {
        self.seq = self.seq.wrapping_add(1);
        let now = self.now_us();
        let msg = make(self.seq);
        self.rtt.sent(self.seq, now);
        self.write(&msg, now);
    }

    fn write(&mut self, msg: &HostMsg, now: u64) {
        let Some(port) = self.port.as_mut() else {
            return;
        };
        self.out.clear();
        frame::encode_host(msg, &mut self.out);
        match port.write_all(&self.out) {
            Ok(()) => {
                LinkCounters::add(&self.shared.counters.frames_tx, 1);
                self.last_tx_us = now;
            }
            Err(e) => self.close(&e.to_string()),
        }
    }

    /// Waits up to 1 ms for bytes or a wake-up, then reads what is there.
    fn wait_and_read(&mut self) {
        let port_fd = self.port.as_ref().map_or(-1, |p| p.as_raw_fd());
        let mut fds = [
            libc::pollfd {
                fd: self.shared.wake_fd(),
                events: libc::POLLIN,
                revents: 0,
            },
            libc::pollfd {
                fd: port_fd,
                events: libc::POLLIN,
                revents: 0,
            },
        ];
        let n = if port_fd < 0 { 1 } else { 2 };
        // SAFETY: `fds` is a live array of `n` pollfd structures.
        let r = unsafe { libc::poll(fds.as_mut_ptr(), n as libc::nfds_t, 1) };
        if r <= 0 {
            return;
        }
        if fds[0].revents != 0 {
            self.shared.drain_wake();
        }
        if n == 2 && fds[1].revents != 0 {
            if fds[1].revents & libc::POLLIN != 0 {
                self.read_port();
            } else {
                // POLLHUP / POLLERR without data: the device went away.
                self.close("hang-up");
            }
        }
    }

    fn read_port(&mut self) {
        let mut buf = [0u8; 1024];
        let Some(port) = self.port.as_mut() else {
            return;
        };
        let n = match port.read(&mut buf) {
            Ok(0) => return self.close("end of file"),
            Ok(n) => n,
            Err(e) if e.kind() == std::io::ErrorKind::TimedOut => return,
            Err(e) if e.kind() == std::io::ErrorKind::Interrupted => return,
            Err(e) => return self.close(&e.to_string()),
        };
        let now = self.now_us();
        let mut msgs: Vec<Result<DeviceMsg, frame::FrameError>> = Vec::new();
        self.deframer.push_device(&buf[..n], |r| msgs.push(r));
        for r in msgs {
            match r {
                Ok(m) => {
                    LinkCounters::add(&self.shared.counters.frames_rx, 1);
                    self.on_message(&m, now);
                }
                Err(e) => {
                    let c = &self.shared.counters;
                    LinkCounters::add(
                        if e.is_crc() {
                            &c.crc_errors
                        } else {
                            &c.frame_errors
                        },
                        1,
                    );
                    self.link.frame_error(&e, now);
                }
            }
        }
    }

    fn send_config(&mut self, now: u64) {
        self.last_config_us = Some(now);
        let (limit, wd, period) = (
            self.cfg.current_limit_ma,
            self.cfg.watchdog_ms,
            self.cfg.sample_period_us,
        );
        self.send(|seq| HostMsg::Config {
            seq,
            current_limit_ma: limit,
            watchdog_ms: wd,
            sample_period_us: period,
        });
    }

    fn on_message(&mut self, m: &DeviceMsg, now: u64) {
        if let DeviceMsg::Reject { .. } = m {
            LinkCounters::add(&self.shared.counters.rejects, 1);
        }
        match self.link.received(m, now) {
            Received::HandshakeDone { firmware, .. } => {
                tracing::info!(firmware, "bridge handshake done");
                self.send_config(now);
            }
            Received::Sample { sample, missing } => {
                // A lost CONFIG would leave the device unable to enable: repeat it.
                let configured = sample.flags & sample_flags::CONFIGURED != 0;
                let retry_us = self.cfg.link.hello_interval_us;
                if !configured
                    && self
                        .last_config_us
                        .is_none_or(|t| now.saturating_sub(t) >= retry_us)
                {
                    self.send_config(now);
                }
                let c = &self.shared.counters;
                LinkCounters::add(&c.samples, 1);
                LinkCounters::add(&c.missing_samples, u64::from(missing));
                // Unwrap the 32-bit count: consecutive samples differ by far less than 2^31.
                if let Some(prev) = self.prev_raw {
                    self.raw_count += i64::from(sample.encoder_count.wrapping_sub(prev));
                } else {
                    self.raw_count = i64::from(sample.encoder_count);
                }
                self.prev_raw = Some(sample.encoder_count);
                if let Some(rtt) = self.rtt.applied(sample.last_seq, now) {
                    self.shared.counters.rtt(rtt);
                }
                self.shared.publish(&Latest {
                    raw_count: self.raw_count,
                    grip_adc: sample.grip_adc,
                    current_ma: sample.current_ma,
                    fault_bits: sample.fault_bits,
                    flags: sample.flags,
                    sample_seq: sample.sample_seq,
                    device_time_us: sample.device_time_us,
                });
            }
            Received::Nothing => {}
        }
    }
}
