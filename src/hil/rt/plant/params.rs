//! What the plant is built from and what may change while it runs.

use crate::can::Ids;
use crate::model::{ModelParams, SpeedProfile};

/// The actuator between the damper command and the plant.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct ActuatorParams {
    /// Force capacity, N; larger demands saturate (counted).
    pub max_force: f64,
    /// Force slew limit, N/s.
    pub rate_limit: f64,
    /// First-order lag time constant, s (0: none).
    pub lag: f64,
    /// Transport delay, ticks.
    pub delay_ticks: u32,
    /// Largest collector–brush damping coefficient, N·s/m; larger demands saturate (counted).
    pub max_coefficient: f64,
    /// Commands beyond this force magnitude are rejected as out of range, N.
    pub command_force_limit: f64,
}

/// Where the vehicle speed comes from.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub enum SpeedSource {
    /// Constant, m/s.
    Constant(f64),
    /// A profile over plant time.
    Profile(SpeedProfile),
    /// `SpeedCommand` frames; held when stale.
    Bus,
}

/// A live override of the speed source (the control socket's `speed-source` / `set-speed`).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub enum SpeedOverride {
    /// The configured source ([`PlantParams::speed`]).
    #[default]
    Config,
    /// `SpeedCommand` frames.
    Bus,
    /// A constant speed, m/s.
    Constant(f64),
}

impl SpeedOverride {
    /// 0 config, 1 bus, 2 constant (for counters).
    pub fn code(&self) -> u64 {
        match self {
            SpeedOverride::Config => 0,
            SpeedOverride::Bus => 1,
            SpeedOverride::Constant(_) => 2,
        }
    }
}

/// What the plant needs beyond the model: rate, ids, watchdog, actuator, speed.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct PlantParams {
    /// Tick rate, Hz.
    pub rate_hz: f64,
    /// Frame ids.
    pub ids: Ids,
    /// `PlantStatus` every this many ticks.
    pub status_every: u32,
    /// Tick periods of wall time (executed plus skipped ticks) without a valid command
    /// before falling back to passive.
    pub watchdog_periods: u32,
    /// Consecutive advancing commands that restore active mode after a fallback.
    pub resync_commands: u32,
    /// Actuator model.
    pub actuator: ActuatorParams,
    /// Speed source.
    pub speed: SpeedSource,
}

impl PlantParams {
    /// The CAN layout (ids, rate, status interval) this plant uses, for the DBC.
    pub fn layout(&self) -> crate::can::dbc::Layout {
        crate::can::dbc::Layout {
            ids: self.ids,
            rate_hz: self.rate_hz,
            status_every: self.status_every,
        }
    }
}

/// What the plant may change between ticks while running.
#[derive(Clone, Debug, PartialEq)]
pub struct LiveParams {
    /// The physical model (same mode count and span as at the start).
    pub model: ModelParams,
    /// The actuator (same transport delay as at the start).
    pub actuator: ActuatorParams,
    /// Watchdog, tick periods of wall time.
    pub watchdog_periods: u32,
    /// Advancing commands that restore active mode after a fallback.
    pub resync_commands: u32,
}
