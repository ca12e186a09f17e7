//! The encoder and grip steps against a running hscd: HSC_WHEEL_STATE carries the counts and
//! the grip force as the daemon's driver computed them with the calibration it runs with;
//! inverting that calibration gives the raw values back (counts = dir·(raw − zero), so
//! raw = zero + dir·counts; F = (adc − zero)·N/count, so adc = zero + F/(N/count)).

use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use hsc_drivers::hardware::HardwareCalibration;
use hsc_lcmtypes::channels;
use hsc_lcmtypes::hsc::wheel_state_t;
use lcm::{Lcm, Message, SubscribeOptions, Subscription};

use super::steps::RawSource;

/// Raw values recovered from a running daemon's wheel states.
#[derive(Debug)]
pub struct BusSource {
    _lcm: Lcm,
    sub: Subscription,
    /// The calibration the daemon runs with.
    running: HardwareCalibration,
}

impl BusSource {
    /// Subscribe to HSC_WHEEL_STATE on `url`; `running` is the calibration the daemon runs
    /// with, used to turn its calibrated values back into raw counts.
    pub fn new(url: &str, running: HardwareCalibration) -> anyhow::Result<Self> {
        let lcm = Lcm::new(url).with_context(|| format!("opening the bus at {url}"))?;
        let sub = lcm
            .subscribe(channels::WHEEL_STATE.name(), SubscribeOptions::default())
            .context("subscribing to HSC_WHEEL_STATE")?;
        Ok(Self {
            _lcm: lcm,
            sub,
            running,
        })
    }

    /// Waits for the first wheel state (is hscd there?).
    pub fn wait_ready(&mut self, timeout: Duration) -> anyhow::Result<()> {
        match self.sub.recv_timeout(timeout) {
            Ok(Some(_)) => Ok(()),
            _ => bail!("no HSC_WHEEL_STATE within {timeout:?}: is hscd running on this bus?"),
        }
    }
}

/// Raw encoder count and grip ADC that produced a wheel state under `cal`.
pub fn raw_of(cal: &HardwareCalibration, counts: i64, grip_force_n: f64) -> (f64, f64) {
    let raw = cal.encoder.zero_count as f64 + f64::from(cal.encoder.direction) * counts as f64;
    let adc = cal.grip.adc_zero + grip_force_n / cal.grip.newtons_per_count;
    (raw, adc)
}

impl RawSource for BusSource {
    fn average(&mut self, dur: Duration) -> anyhow::Result<(f64, f64)> {
        // Drop what queued up while the experimenter was busy: only fresh states count.
        while let Ok(Some(_)) = self.sub.recv_timeout(Duration::ZERO) {}
        let t0 = Instant::now();
        let (mut c, mut g, mut n) = (0.0, 0.0, 0usize);
        while t0.elapsed() < dur {
            let Ok(Some(m)) = self.sub.recv_timeout(Duration::from_millis(50)) else {
                continue;
            };
            let Ok(w) = wheel_state_t::decode(&m.data) else {
                continue;
            };
            let (raw, adc) = raw_of(&self.running, w.encoder_counts, w.grip_force_n);
            c += raw;
            g += adc;
            n += 1;
        }
        if n == 0 {
            bail!("no HSC_WHEEL_STATE received in {dur:?}");
        }
        Ok((c / n as f64, g / n as f64))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn raw_values_invert_the_running_calibration() {
        let mut cal = HardwareCalibration::nominal();
        cal.encoder.direction = -1;
        cal.encoder.zero_count = 500;
        cal.grip.adc_zero = 10.0;
        cal.grip.newtons_per_count = 0.5;
        // raw 400 → counts = -1·(400 − 500) = 100; adc 30 → F = (30 − 10)·0.5 = 10 N.
        assert_eq!(cal.counts(400), 100);
        assert_eq!(raw_of(&cal, 100, 10.0), (400.0, 30.0));
    }
}
