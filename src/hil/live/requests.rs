//! What comes in and goes out of the hub: requests, live events, the hooks the upper
//! layers plug in, and the errors.

use std::path::{Path, PathBuf};
use std::time::Duration;

use serde::{Deserialize, Serialize};

use crate::hil::rt::link::LiveParams;

use crate::hil::fault::{FaultError, FaultSpec};

/// A live input, for the recording (emitted after the loop applied it).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct LiveEvent {
    /// `Plant::ticks()` when applied: in effect from tick `tick + 1`.
    pub tick: u64,
    /// What happened.
    pub kind: LiveEventKind,
}

/// The kinds of [`LiveEvent`].
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(tag = "event", rename_all = "kebab-case")]
pub enum LiveEventKind {
    /// A config key changed (`key = value` as the override was written).
    Set {
        /// Dotted key.
        key: String,
        /// TOML value text.
        value: String,
    },
    /// The speed source changed.
    SpeedSource {
        /// `config`, `bus` or `constant`.
        source: String,
        /// For `constant`, the speed, m/s.
        speed: Option<f64>,
    },
    /// A mark in the recording.
    Mark {
        /// Free text.
        label: String,
    },
    /// A recording started.
    RecordStart {
        /// Its folder.
        dir: PathBuf,
    },
    /// A recording stopped.
    RecordStop,
    /// A fault started (its text form with its ticks, as [`TimedFault::parse`](crate::hil::fault::TimedFault::parse) reads it).
    FaultStart {
        /// Engine slot.
        slot: u8,
        /// Text form, e.g. `silence at_tick=1200 for_ticks=500`.
        fault: String,
    },
    /// A fault stopped (`slot`: `None` for all of them).
    FaultStop {
        /// Engine slot, or all.
        slot: Option<u8>,
    },
}

/// Start and stop recordings on request (implemented by the recorder).
pub trait RecorderControl: Send + Sync {
    /// Start recording at `tick` (into `dir`, or a folder of the recorder's choice); returns the folder.
    fn start(&self, dir: Option<&Path>, tick: u64) -> Result<PathBuf, RecordRefused>;
    /// Stop the recording at `tick`; returns its folder.
    fn stop(&self, tick: u64) -> Result<PathBuf, RecordRefused>;
}

/// Why a recording request was refused: the recorder's own error, which names the folder.
pub type RecordRefused = Box<dyn std::error::Error + Send + Sync>;

/// Why a live parameter change was refused: the validator's own error (the layer that
/// knows the config keys defines it), which names the key and value.
pub type SetRefused = Box<dyn std::error::Error + Send + Sync>;

/// Checks live parameter changes against the configuration the run started with; the
/// layer that owns the config keys implements it, so this one sees typed values only.
pub trait ParamValidator: Send + Sync {
    /// The live parameters with `changes` (every live `(key, value)` so far, in order, a
    /// later one of a key replacing the earlier) on top of the run's configuration.
    fn validate(&self, changes: &[(String, String)]) -> Result<LiveParams, SetRefused>;
}

/// The validator a hub gets.
pub type Validator = Box<dyn ParamValidator>;

/// A request on the control socket or the dashboard (one JSON object per line).
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(tag = "cmd", rename_all = "kebab-case", deny_unknown_fields)]
pub enum Request {
    /// Tick, time, speed, source, state, active overrides.
    Status,
    /// Counters and timing percentiles.
    Stats,
    /// Switch the speed source: `config` (the run's speed or profile), `bus`, or
    /// `constant` (hold the current speed).
    SpeedSource {
        /// `config`, `bus` or `constant`.
        source: String,
    },
    /// Run at a constant speed (a quantity with its unit, e.g. `"120 km/h"`).
    SetSpeed {
        /// Speed with unit.
        speed: String,
    },
    /// Change a plant parameter: a config key and its value as `--set` takes it.
    Set {
        /// Dotted config key.
        key: String,
        /// Value (TOML; a bare word or a quantity is taken as a string).
        value: String,
    },
    /// Start a recording.
    RecordStart {
        /// Folder (optional).
        #[serde(default)]
        dir: Option<PathBuf>,
    },
    /// Stop the recording.
    RecordStop,
    /// Mark an event in the recording.
    Mark {
        /// Free text.
        label: String,
    },
    /// Start a fault at the next tick: the `--fault` text form without `at`/`at_tick`
    /// (`for`/`for_ticks` optional), e.g. `"drop message=PlantMotion for=500ms"`.
    FaultStart {
        /// The fault in the text form.
        spec: String,
    },
    /// Stop the fault with this id (its slot), or every fault with `all`.
    FaultStop {
        /// The fault's id (from `faults` or the `fault-start` reply).
        #[serde(default)]
        id: Option<u8>,
        /// Stop every fault.
        #[serde(default)]
        all: bool,
    },
    /// The faults of the run: active ones and every one known (timeline and live).
    Faults,
}

/// Checks a live fault against the running model (span, stable stiffness); the error
/// names the key and value.
pub type FaultCheck = Box<dyn Fn(&FaultSpec) -> Result<(), FaultError> + Send + Sync>;

/// Why a request failed (the reply's `error`).
#[derive(Debug, thiserror::Error, PartialEq)]
pub enum LiveError {
    /// Bad request: names what and why.
    #[error("{0}")]
    Invalid(String),
    /// The loop did not take the request in time.
    #[error("the loop did not answer within {0:?} (not running, or stopped)")]
    Timeout(Duration),
    /// Too many requests queued.
    #[error("the request queue to the loop is full; retry")]
    Busy,
    /// Not available in this run.
    #[error("{0}")]
    Unavailable(String),
}
