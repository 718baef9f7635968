//! Configuration: TOML → raw structs (serde, unknown keys refused) → validated SI parameters.
//!
//! Every dimensional value is a string with its unit (`"200 lbf/in"`); see
//! [`crate::units`]. Brush and rail properties given at `[collector]` / `[rails]`
//! apply to both sides; `[collector.upper]`, `[rails.lower]`, … override one side.
//!
//! Its layer (what it may import, who imports it): ARCHITECTURE.md, "Layers".

mod ctx;
mod error;
pub mod inputs;
pub mod live;
mod overrides;
pub mod presets;
pub mod profile;
mod rail;
mod raw;
mod validate;

use std::path::{Path, PathBuf};

pub use error::ConfigError;
pub use live::{LiveChangeError, LiveValidator, Origin};
pub use profile::{ProfileError, load_profile};
pub use rail::{DEFAULT_MAX_WAVELENGTH, DEFAULT_MIN_WAVELENGTH, DEFAULT_SPACING};
pub use validate::{
    MAX_BRUSH_DAMPING_RATIO, MAX_RAIL_DAMPING_RATIO, MAX_STEP, MAX_SWEEP_POINTS, MIN_SPAN,
    MIN_STEP, validate_sweep,
};

use crate::hil::HilParams;
use crate::model::{IntegrationParameters, ModelParams};
use ctx::Ctx;
use overrides::{alternative, apply_override};
use raw::RawConfig;
use validate::validate;

/// Where a single simulation's speed comes from.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub enum RunSpeed {
    /// A constant speed, m/s.
    Constant(f64),
    /// A speed profile file (time, speed), relative to the config file's folder.
    Profile(PathBuf),
}

/// Settings of a single `simulate` run.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct RunParams {
    /// The speed source.
    pub speed: RunSpeed,
    /// Simulated duration, s; `None` means the profile's length.
    pub duration: Option<f64>,
}

/// Settings of a speed sweep (figs 9–11).
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct SweepParams {
    /// Lowest speed, m/s.
    pub from: f64,
    /// Highest speed, m/s.
    pub to: f64,
    /// Speed increment, m/s.
    pub step: f64,
    /// Simulated time per speed, s.
    pub duration: f64,
    /// Final window over which amplitudes are measured, s.
    pub window: f64,
}

impl SweepParams {
    /// The speed grid, from `from` to `to` inclusive.
    pub fn speeds(&self) -> Vec<f64> {
        let n = ((self.to - self.from) / self.step + 1e-9).floor() as usize + 1;
        (0..n).map(|k| self.from + k as f64 * self.step).collect()
    }
}

/// A validated configuration.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Config {
    /// The file it came from.
    pub source: PathBuf,
    /// Free text from the file.
    pub description: String,
    /// Physical model.
    pub model: ModelParams,
    /// Step sizes.
    pub integration: IntegrationParameters,
    /// Single run settings.
    pub run: RunParams,
    /// Sweep settings.
    pub sweep: SweepParams,
    /// Real-time HIL settings.
    pub hil: HilParams,
    /// `[rail_model]`: `None` is the report model (the default); `Some` the window model
    /// with its irregularity and heave (docs/continuous-rail.md).
    #[serde(serialize_with = "describe_rail_model")]
    pub rail_model: Option<crate::model::rail::RailSetup>,
    /// The text and overrides it was validated from (the recording keeps its own copy).
    #[serde(skip)]
    pub origin: Origin,
}

/// The rail model in the resolved config (recordings hash it): its one-line description.
fn describe_rail_model<S: serde::Serializer>(
    r: &Option<crate::model::rail::RailSetup>,
    s: S,
) -> Result<S::Ok, S::Error> {
    match r {
        None => s.serialize_str("report"),
        Some(r) => s.serialize_str(&r.describe()),
    }
}

/// A config that does not fit the schema (unknown key, wrong type): blame the first
/// `--set` that breaks it, else the file, with its line (parsing the text again for the
/// position, which a `Table` has lost).
fn blame_structure(
    text: &str,
    file_table: &toml::Table,
    overrides: &[String],
    ctx: &Ctx,
    e: toml::de::Error,
) -> ConfigError {
    // toml ends a message with "\nin `collector`"; one line reads better.
    let tidy = |m: &str| match m.trim().rsplit_once("\nin ") {
        Some((msg, section)) => format!("{msg} (in {section})"),
        None => m.trim().to_string(),
    };
    if let Err(with_line) = toml::from_str::<RawConfig>(text) {
        return ctx.err("", "", with_line.to_string().trim().to_string());
    }
    let mut table = file_table.clone();
    for o in overrides {
        if apply_override(&mut table, o).is_err() {
            break;
        }
        if let Err(e) = table.clone().try_into::<RawConfig>() {
            return ConfigError {
                file: PathBuf::from("--set"),
                key: o.clone(),
                value: String::new(),
                problem: tidy(e.message()),
            };
        }
    }
    ctx.err("", "", tidy(&e.to_string()))
}

/// An error in a value that came from `--set` names `--set`, not the file.
fn name_override(mut e: ConfigError, overrides: &[String]) -> ConfigError {
    let from_set = overrides.iter().any(|o| {
        let key = o.split_once('=').map_or(o.as_str(), |(k, _)| k).trim();
        !e.key.is_empty()
            && (key == e.key
                || key.starts_with(&format!("{}.", e.key))
                || e.key.starts_with(&format!("{key}.")))
    });
    if from_set {
        e.file = PathBuf::from("--set");
    }
    e
}

pub use crate::can::{MAX_BUS_LOAD, describe_bitrate};

impl Config {
    /// The validator of live parameter changes (`ctl set`, and a replay of a recorded
    /// `set`) for a plant running this config: it re-validates the text this config was
    /// loaded from; what sizes the loop (rail modes, span, actuator delay) must not change,
    /// nor the model at all under the window model.
    pub fn live_validator(&self) -> LiveValidator {
        LiveValidator::new(self)
    }

    /// The model and real-time settings the daemon runs with.
    pub fn setup(&self) -> crate::hil::Setup {
        crate::hil::Setup {
            model: self.model.clone(),
            hil: self.hil.clone(),
            rail: self.rail_model.clone(),
        }
    }

    /// Read, parse and validate a configuration file.
    pub fn load(path: &Path) -> Result<Config, ConfigError> {
        Config::load_with_overrides(path, &[])
    }

    /// As [`Config::load`], with `key=value` overrides applied before validation.
    pub fn load_with_overrides(path: &Path, overrides: &[String]) -> Result<Config, ConfigError> {
        let text = presets::read(path).map_err(|e| ConfigError {
            file: path.to_path_buf(),
            key: String::new(),
            value: String::new(),
            problem: format!("cannot read: {e}"),
        })?;
        Config::parse_with_overrides(&text, path, overrides)
    }

    /// Parse and validate TOML text; `path` names it in errors and anchors relative paths.
    pub fn parse(text: &str, path: &Path) -> Result<Config, ConfigError> {
        Config::parse_with_overrides(text, path, &[])
    }

    /// Parse, apply `key=value` overrides (dotted keys, TOML values or bare strings), validate.
    pub fn parse_with_overrides(
        text: &str,
        path: &Path,
        overrides: &[String],
    ) -> Result<Config, ConfigError> {
        let ctx = Ctx { file: path };
        let file_table: toml::Table = text
            .parse()
            .map_err(|e: toml::de::Error| ctx.err("", "", e.to_string().trim().to_string()))?;
        let mut table = file_table.clone();
        let mut set_keys: Vec<&str> = Vec::new();
        for o in overrides {
            let key = o.split_once('=').map_or(o.as_str(), |(k, _)| k).trim();
            let set_err = |problem: String| ConfigError {
                file: PathBuf::from("--set"),
                key: o.clone(),
                value: String::new(),
                problem,
            };
            if let Some(other) = alternative(key)
                && set_keys.contains(&other.as_str())
            {
                return Err(set_err(format!(
                    "give either `{other}` or `{key}`, not both"
                )));
            }
            apply_override(&mut table, o).map_err(|e| set_err(e.to_string()))?;
            set_keys.push(key);
        }
        let raw: RawConfig = match table.try_into() {
            Ok(raw) => raw,
            Err(e) => return Err(blame_structure(text, &file_table, overrides, &ctx, e)),
        };
        let mut config = validate(raw, &ctx).map_err(|e| name_override(e, overrides))?;
        config.origin = Origin {
            text: text.into(),
            overrides: overrides.into(),
        };
        Ok(config)
    }
}
