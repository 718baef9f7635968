//! What `test` is asked to run: the device under test and the run's options.

use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::Duration;

use crate::units::{Kind, parse_quantity};

/// The device under test that `test` starts itself, if any.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Controller {
    /// Whatever is on the bus (nothing, with `inprocess`: the plant runs passive).
    External,
    /// The built-in skyhook reference controller, gain N·s/m.
    Reference {
        /// Skyhook coefficient, N·s/m.
        gain: f64,
    },
}

/// Why a `--controller` argument was refused.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ControllerArgError {
    /// The gain after `reference:` is not a damping coefficient.
    #[error("--controller reference:{0}: {1}")]
    Gain(String, crate::units::UnitError),
    /// A negative or non-finite gain.
    #[error("--controller reference:{0}: the gain must be a non-negative N*s/m")]
    NegativeGain(String),
    /// Not a controller this build knows.
    #[error("--controller {0}: expected `reference`, `reference:GAIN` (N*s/m) or `none`")]
    Unknown(String),
}

/// Skyhook gain of `--controller reference` without `:GAIN`, N·s/m (the demo's).
pub const DEFAULT_REFERENCE_GAIN: f64 = 2000.0;

impl Controller {
    /// `reference`, `reference:3000` (N·s/m) or `reference:3 kN*s/m`; `none`/`external`.
    pub fn parse(s: &str) -> Result<Controller, ControllerArgError> {
        match s.split_once(':') {
            None if s == "reference" => Ok(Controller::Reference {
                gain: DEFAULT_REFERENCE_GAIN,
            }),
            None if s == "none" || s == "external" => Ok(Controller::External),
            Some(("reference", g)) => {
                let g = g.trim();
                let gain = match g.parse::<f64>() {
                    Ok(x) => x,
                    Err(_) => parse_quantity(g, Kind::DampingCoefficient)
                        .map_err(|e| ControllerArgError::Gain(g.to_string(), e))?,
                };
                if !(gain.is_finite() && gain >= 0.0) {
                    return Err(ControllerArgError::NegativeGain(g.to_string()));
                }
                Ok(Controller::Reference { gain })
            }
            _ => Err(ControllerArgError::Unknown(s.to_string())),
        }
    }

    /// For reports.
    pub fn describe(&self) -> String {
        match self {
            Controller::External => "external (whatever is on the bus)".into(),
            Controller::Reference { gain } => {
                format!("built-in reference skyhook, {gain} N*s/m")
            }
        }
    }
}

/// How `test` runs scenarios.
#[derive(Clone, Debug)]
pub struct TestOptions {
    /// `vcan0`, `can0`, … or `inprocess`; `None`: the plant config's `hil.interface`.
    pub interface: Option<String>,
    /// Device under test.
    pub controller: Controller,
    /// Lock-step on a simulated clock instead of real time.
    pub lockstep: bool,
    /// Lock-step: how long a tick waits for its command before counting a miss.
    pub lockstep_timeout: Duration,
    /// Record the run (every frame, every tick, manifest) into this folder.
    pub record_dir: Option<PathBuf>,
    /// Serve live operation (control socket, dashboard, metrics) while the scenario runs.
    pub live: Option<LiveServe>,
    /// Stops the scenario when set (the process's signal flag); `None`: never.
    pub stop: Option<Arc<AtomicBool>>,
    /// Lock-step on the in-process bus with the reference controller: run the controller on
    /// its own thread at the far end of an in-process bus (as over CAN) instead of as a call
    /// inside the tick. The two give the same run; this is for checking that they do.
    pub reference_on_thread: bool,
}

/// Where `test` serves live operation (each off when `None`), as `run` does.
#[derive(Clone, Debug, Default)]
pub struct LiveServe {
    /// Control socket path.
    pub control_socket: Option<PathBuf>,
    /// Dashboard address.
    pub http: Option<std::net::SocketAddr>,
    /// Prometheus metrics address.
    pub metrics: Option<std::net::SocketAddr>,
    /// Serve non-loopback addresses (`hil.http_allow_remote`).
    pub allow_remote: bool,
}

impl Default for TestOptions {
    fn default() -> TestOptions {
        TestOptions {
            interface: None,
            controller: Controller::External,
            lockstep: false,
            lockstep_timeout: Duration::from_millis(200),
            record_dir: None,
            live: None,
            stop: None,
            reference_on_thread: false,
        }
    }
}
