//! `hscd.toml`: TOML → strict [`RawConfig`] (unknown keys rejected with file:line:col and the
//! key) → validated [`Config`] (every out-of-range or inconsistent value named by its full key).
//!
//! A crate of its own so that tools (hsc-trial's envelope check and config hash, session
//! bundles) read the daemon's config without linking its loop, bus bridge or tokio; `hsc-daemon`
//! re-exports it as `hsc_daemon::config`.
//!
//! - `raw`: the section structs, their defaults and serde shape.
//! - `validate`: range and cross-key checks.
//! - [`limits`]: the daemon's limits tools check before sending ([`MAX_NP`], [`MAX_TS_S`], the
//!   intent intake's K_H, B_H and preview-spacing bounds), defined once.
//! - `error`: [`ConfigError`]; positions and keys come from [`hsc_control::located::Locator`].
//! - `lcm_url`: the bus URL: [`lcm::url`] parsing plus the daemon's ttl policy.

#![warn(missing_docs)]

mod error;
mod lcm_url;
pub mod limits;
mod raw;
mod validate;

use std::path::Path;

pub use error::{ConfigError, FieldError};
pub use lcm_url::{DEFAULT_LCM_URL, LcmUrl, UrlPolicyError, check_lcm_url, parse_lcm_url};
pub use raw::{
    ClockKind, ControllerConfig, DriverSet, DriversConfig, HardwareDriversConfig, HumanConfig,
    HumanSource, LcmConfig, LimitsConfig, LoopConfig, PublishConfig, RawConfig, RoadConfig,
    RoadSource, SimDriversConfig, SimHumanConfig, SimHumanSource, WatchdogConfig,
};

pub use limits::{MAX_NP, MAX_TS_S};

use hsc_control::located::Locator;

/// The shipped default file, kept identical to [`Config::default`] by a test.
pub const DEFAULT_CONFIG_TOML: &str = include_str!("../hscd.default.toml");

/// A validated configuration. Only obtainable through validation, so holders may rely on every
/// documented range and cross-key rule.
#[derive(Debug, Clone, PartialEq)]
pub struct Config {
    raw: RawConfig,
}

impl Default for Config {
    /// The built-in defaults (the same values as `daemon/config/hscd.default.toml`).
    fn default() -> Self {
        Config {
            raw: RawConfig::default(),
        }
    }
}

impl Config {
    /// Parses and validates TOML text; `source` names it in errors (a path or `<stdin>`).
    pub fn from_toml_str(text: &str, source: &str) -> Result<Config, ConfigError> {
        let locator = Locator::new(source, text);
        let raw: RawConfig = toml::from_str(text).map_err(|e| {
            let mut located = locator.from_toml(&e);
            // The daemon's messages have always been trimmed at both ends.
            located.message = located.message.trim().to_owned();
            ConfigError::Parse(located)
        })?;
        Self::validate_with(raw, source, Some(&locator))
    }

    /// Reads and validates a file.
    pub fn load(path: impl AsRef<Path>) -> Result<Config, ConfigError> {
        let path = path.as_ref();
        let name = path.display().to_string();
        let text = std::fs::read_to_string(path).map_err(|source| ConfigError::Io {
            path: name.clone(),
            source,
        })?;
        Self::from_toml_str(&text, &name)
    }

    /// Validates sections built in code (tools, tests).
    pub fn from_raw(raw: RawConfig) -> Result<Config, ConfigError> {
        Self::validate_with(raw, "<config>", None)
    }

    fn validate_with(
        raw: RawConfig,
        source: &str,
        locator: Option<&Locator<'_>>,
    ) -> Result<Config, ConfigError> {
        let problems = validate::validate(&raw);
        if problems.is_empty() {
            return Ok(Config { raw });
        }
        let mut errors: Vec<FieldError> = problems
            .into_iter()
            .map(|p| FieldError {
                file: source.to_owned(),
                position: locator.and_then(|l| l.position_of(&p.key)),
                key: p.key,
                message: p.message,
            })
            .collect();
        // File order reads best; problems with no position (defaults) go last, stable.
        errors.sort_by_key(|e| e.position.unwrap_or((usize::MAX, usize::MAX)));
        Err(ConfigError::Invalid(errors))
    }

    /// The effective config as TOML (every key, defaults included); parses back to an equal
    /// `Config`. This is what `hscd --print-config` prints.
    pub fn to_toml_string(&self) -> String {
        // Serialising plain structs of numbers, strings and enums cannot fail; an empty string
        // would still be caught by the round-trip test.
        toml::to_string(&self.raw).unwrap_or_default()
    }

    /// FNV-1a (64-bit) over [`Config::to_toml_string`]: equal configs hash equal whatever the
    /// formatting or key order of their source files. Published as HSC_STATUS config_hash.
    pub fn hash(&self) -> u64 {
        fnv1a64(self.to_toml_string().as_bytes())
    }

    /// All sections.
    pub fn raw(&self) -> &RawConfig {
        &self.raw
    }

    /// Gives the sections back, e.g. to change a value and validate again.
    pub fn into_raw(self) -> RawConfig {
        self.raw
    }

    /// `[loop]`
    pub fn loop_(&self) -> &LoopConfig {
        &self.raw.loop_
    }
    /// `[controller]`
    pub fn controller(&self) -> &ControllerConfig {
        &self.raw.controller
    }
    /// `[limits]`
    pub fn limits(&self) -> &LimitsConfig {
        &self.raw.limits
    }
    /// `[watchdog]`
    pub fn watchdog(&self) -> &WatchdogConfig {
        &self.raw.watchdog
    }
    /// `[human]`
    pub fn human(&self) -> &HumanConfig {
        &self.raw.human
    }
    /// `[road]`
    pub fn road(&self) -> &RoadConfig {
        &self.raw.road
    }
    /// `[sim_human]`
    pub fn sim_human(&self) -> &SimHumanConfig {
        &self.raw.sim_human
    }
    /// `[drivers]`
    pub fn drivers(&self) -> &DriversConfig {
        &self.raw.drivers
    }
    /// `[publish]`
    pub fn publish(&self) -> &PublishConfig {
        &self.raw.publish
    }
    /// `[lcm]`
    pub fn lcm(&self) -> &LcmConfig {
        &self.raw.lcm
    }

    /// Tick period, s.
    pub fn tick_period_s(&self) -> f64 {
        1.0 / f64::from(self.raw.loop_.rate_hz)
    }

    /// Ticks per controller sample Ts (validated to be a whole number >= 1).
    pub fn ticks_per_controller_step(&self) -> u32 {
        // Validation guarantees ts_s * rate_hz is within 1e-6 of an integer in 1..=20000.
        (self.raw.controller.ts_s * f64::from(self.raw.loop_.rate_hz)).round() as u32
    }

    /// This config with `lcm.url` set to [`Config::effective_lcm_url`], for `--print-config` and
    /// the HSC_STATUS hash of the config actually in force.
    pub fn with_effective_lcm_url(
        mut self,
        env_default: Option<&str>,
    ) -> Result<Config, ConfigError> {
        let url = self.effective_lcm_url(env_default)?;
        self.raw.lcm.url = Some(url);
        Ok(self)
    }

    /// The calibration file of the hardware set: `env_override` (the caller passes
    /// `HSC_CALIBRATION`; an empty value counts as unset), else `drivers.hardware.calibration`.
    /// With `drivers.set = "hardware"` one of them is required; with the simulated set the
    /// answer may be `None`.
    pub fn calibration_path(
        &self,
        env_override: Option<&str>,
    ) -> Result<Option<std::path::PathBuf>, ConfigError> {
        let key = self.raw.drivers.hardware.calibration.as_deref();
        let chosen = env_override.filter(|e| !e.is_empty()).or(key);
        match chosen {
            Some(p) => Ok(Some(std::path::PathBuf::from(p))),
            None if self.raw.drivers.set == DriverSet::Hardware => {
                Err(ConfigError::Invalid(vec![FieldError {
                    file: "<config>".to_owned(),
                    position: None,
                    key: "drivers.hardware.calibration".to_owned(),
                    message: "required when drivers.set = hardware: the rig's calibration file \
                              (written by hsc-calibrate); HSC_CALIBRATION=PATH overrides it"
                        .to_owned(),
                }]))
            }
            None => Ok(None),
        }
    }

    /// The bus URL to use: `lcm.url`, else `env_default` (the caller passes `LCM_DEFAULT_URL`),
    /// else [`DEFAULT_LCM_URL`]; the ttl policy applies to whichever is chosen.
    pub fn effective_lcm_url(&self, env_default: Option<&str>) -> Result<String, ConfigError> {
        let (url, key) = match (&self.raw.lcm.url, env_default) {
            (Some(u), _) => (u.as_str(), "lcm.url"),
            (None, Some(e)) if !e.is_empty() => (e, "LCM_DEFAULT_URL"),
            _ => (DEFAULT_LCM_URL, "lcm.url"),
        };
        check_lcm_url(url, self.raw.lcm.allow_ttl_above_zero)
            .map(|_| url.to_owned())
            .map_err(|e| {
                ConfigError::Invalid(vec![FieldError {
                    file: "<environment>".to_owned(),
                    position: None,
                    key: key.to_owned(),
                    message: e.to_string(),
                }])
            })
    }
}

/// 64-bit FNV-1a.
fn fnv1a64(bytes: &[u8]) -> u64 {
    const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
    const PRIME: u64 = 0x0000_0100_0000_01b3;
    bytes
        .iter()
        .fold(OFFSET, |h, &b| (h ^ u64::from(b)).wrapping_mul(PRIME))
}

#[cfg(test)]
mod tests;
