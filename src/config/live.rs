//! What may change while a plant runs, and the check of a live change against the
//! configuration the run started with (its text as loaded then, never the file as it is now).

use std::path::PathBuf;
use std::sync::Arc;

use super::{Config, ConfigError};
use crate::hil::live::{ParamValidator, SetRefused};
use crate::hil::rt::plant::LiveParams;
use crate::model::ModelParams;

/// Config keys that may change while running (prefixes end in `.`). Everything else (rate,
/// ids, span, mode count, actuator delay, …) sizes the loop and needs a restart.
pub const LIVE_KEYS: [&str; 6] = [
    "collector.",
    "rails.",
    "model.",
    "hil.actuator.",
    "hil.watchdog",
    "hil.resync_commands",
];

/// Keys under a [`LIVE_KEYS`] prefix that still cannot change while running.
pub const FIXED_KEYS: [&str; 5] = [
    "rails.span",
    "rails.modes",
    "hil.actuator.delay",
    "rails.initial",
    // It decides whether the plant sends PlantContact, and a bench controller's contract.
    "collector.contact",
];

/// Why a live change was refused.
#[derive(Debug, thiserror::Error)]
pub enum LiveChangeError {
    /// The key sizes the loop or is not a live key at all.
    #[error(
        "`{0}` cannot change while running (live keys: collector.* but contact, rails.* but span/modes/initial, model.*, hil.actuator.* but delay, hil.watchdog, hil.resync_commands)"
    )]
    NotLive(String),
    /// The configuration with the change is not valid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The change would resize the loop (caught by the key check first; kept for keys that
    /// reach the same value through another spelling).
    #[error("rails.span, rails.modes and hil.actuator.delay cannot change while running")]
    SizesLoop,
    /// The window model precomputes its modes.
    #[error(
        "the window model (rail_model.kind = \"window\") precomputes its modes: only hil.* keys (actuator, watchdog) may change while it runs"
    )]
    WindowModel,
}

/// Whether `key` may change while running ([`LIVE_KEYS`] but not [`FIXED_KEYS`]).
pub fn check_live_key(key: &str) -> Result<(), LiveChangeError> {
    let live = LIVE_KEYS.iter().any(|p| {
        if p.ends_with('.') {
            key.starts_with(p)
        } else {
            key == *p
        }
    });
    let fixed = FIXED_KEYS
        .iter()
        .any(|k| key == *k || key.strip_prefix(k).is_some_and(|r| r.starts_with('.')));
    if !live || fixed {
        return Err(LiveChangeError::NotLive(key.to_string()));
    }
    Ok(())
}

/// The `--set` text for `key = value`: TOML as given, or quoted when it is not TOML (so
/// `120 lbf` works without shell-quoting the quotes).
pub fn override_text(key: &str, value: &str) -> String {
    let is_toml = toml::from_str::<toml::Table>(&format!("v = {value}")).is_ok();
    if is_toml {
        format!("{key}={value}")
    } else {
        format!("{key}={}", toml::Value::String(value.to_string()))
    }
}

/// The text, path and overrides a [`Config`] was validated from: a live change re-validates
/// these, so an edit of the file while the plant runs never enters it.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Origin {
    /// The TOML text as read at load.
    pub text: Arc<str>,
    /// The `--set` overrides, in order.
    pub overrides: Arc<[String]>,
}

/// Checks live changes against the configuration a run started with (`ctl set`, and a
/// replay of a recorded `set`).
#[derive(Clone, Debug)]
pub struct LiveValidator {
    origin: Origin,
    source: PathBuf,
    model: ModelParams,
    window: bool,
    rail_model: Option<crate::model::rail::RailSetup>,
    delay: u32,
}

impl LiveValidator {
    /// The validator for a plant running `cfg`.
    pub fn new(cfg: &Config) -> LiveValidator {
        LiveValidator {
            origin: cfg.origin.clone(),
            source: cfg.source.clone(),
            model: cfg.model.clone(),
            window: cfg.rail_model.is_some(),
            rail_model: cfg.rail_model.clone(),
            delay: cfg.hil.plant.actuator.delay_ticks,
        }
    }

    /// The live parameters with `changes` (in order) on top of the run's configuration.
    pub fn check(&self, changes: &[(String, String)]) -> Result<LiveParams, LiveChangeError> {
        for (key, _) in changes {
            check_live_key(key)?;
        }
        let all: Vec<String> = self
            .origin
            .overrides
            .iter()
            .cloned()
            .chain(changes.iter().map(|(k, v)| override_text(k, v)))
            .collect();
        let c = Config::parse_with_overrides(&self.origin.text, &self.source, &all)?;
        if c.model.modes != self.model.modes
            || c.model.span != self.model.span
            || c.hil.plant.actuator.delay_ticks != self.delay
        {
            return Err(LiveChangeError::SizesLoop);
        }
        if self.window && (c.model != self.model || c.rail_model != self.rail_model) {
            return Err(LiveChangeError::WindowModel);
        }
        Ok(LiveParams {
            model: c.model,
            actuator: c.hil.plant.actuator,
            watchdog_periods: c.hil.plant.watchdog_periods,
            resync_commands: c.hil.plant.resync_commands,
        })
    }
}

impl ParamValidator for LiveValidator {
    fn validate(&self, changes: &[(String, String)]) -> Result<LiveParams, SetRefused> {
        Ok(self.check(changes)?)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn key_policy() {
        for k in [
            "collector.damping_ratio",
            "rails.natural_frequency",
            "rails.upper.damping_ratio",
            "hil.watchdog",
            "hil.actuator.lag",
        ] {
            assert!(check_live_key(k).is_ok(), "{k}");
        }
        for k in [
            "rails.span",
            "rails.modes",
            "rails.initial",
            "hil.actuator.delay",
            "hil.rate",
            "hil.watchdogs",
            "run.speed",
        ] {
            let e = check_live_key(k).unwrap_err();
            assert!(e.to_string().contains(&format!("`{k}`")), "{e}");
        }
        // A key that only starts like a fixed one is not that key.
        assert!(check_live_key("rails.spanx").is_ok());
    }
}
