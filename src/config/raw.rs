//! The serde mirror of the TOML file: every field optional, unknown keys refused.

use serde::Deserialize;

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawBrush {
    pub(super) spring_rate: Option<toml::Value>,
    pub(super) damping_ratio: Option<f64>,
    pub(super) damping: Option<toml::Value>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawCollector {
    pub(super) mass: Option<toml::Value>,
    pub(super) weight: Option<toml::Value>,
    pub(super) weight_fraction_on_rails: Option<f64>,
    pub(super) brushes: Option<String>,
    pub(super) contact: Option<String>,
    pub(super) preload: Option<toml::Value>,
    pub(super) brush_mass: Option<toml::Value>,
    pub(super) vehicle_damping: Option<toml::Value>,
    pub(super) initial: Option<toml::Value>,
    pub(super) spring_rate: Option<toml::Value>,
    pub(super) damping_ratio: Option<f64>,
    pub(super) damping: Option<toml::Value>,
    #[serde(default)]
    pub(super) upper: RawBrush,
    #[serde(default)]
    pub(super) lower: RawBrush,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawRail {
    pub(super) natural_frequency: Option<toml::Value>,
    pub(super) mass_per_length: Option<toml::Value>,
    pub(super) damping_ratio: Option<f64>,
    pub(super) initial_modes: Option<Vec<toml::Value>>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawRails {
    pub(super) span: Option<toml::Value>,
    pub(super) modes: Option<i64>,
    pub(super) gravity: Option<bool>,
    pub(super) initial: Option<String>,
    pub(super) natural_frequency: Option<toml::Value>,
    pub(super) mass_per_length: Option<toml::Value>,
    pub(super) damping_ratio: Option<f64>,
    #[serde(default)]
    pub(super) upper: RawRail,
    #[serde(default)]
    pub(super) lower: RawRail,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawModel {
    pub(super) convective_term: Option<bool>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawIntegrator {
    pub(super) step: Option<toml::Value>,
    pub(super) substeps: Option<i64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawRun {
    pub(super) speed: Option<toml::Value>,
    pub(super) profile: Option<String>,
    pub(super) duration: Option<toml::Value>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawSweep {
    pub(super) from: Option<toml::Value>,
    pub(super) to: Option<toml::Value>,
    pub(super) step: Option<toml::Value>,
    pub(super) duration: Option<toml::Value>,
    pub(super) window: Option<toml::Value>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawIds {
    pub(super) plant_forces: Option<i64>,
    pub(super) plant_motion: Option<i64>,
    pub(super) plant_rails: Option<i64>,
    pub(super) plant_status: Option<i64>,
    pub(super) plant_contact: Option<i64>,
    pub(super) damper_command: Option<i64>,
    pub(super) speed_command: Option<i64>,
    pub(super) vehicle_motion: Option<i64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawActuator {
    pub(super) max_force: Option<toml::Value>,
    pub(super) rate_limit: Option<toml::Value>,
    pub(super) lag: Option<toml::Value>,
    pub(super) delay: Option<toml::Value>,
    pub(super) max_coefficient: Option<toml::Value>,
    pub(super) command_force_limit: Option<toml::Value>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawHil {
    pub(super) rate: Option<toml::Value>,
    pub(super) interface: Option<String>,
    pub(super) bitrate_bit_per_s: Option<i64>,
    pub(super) can_fd: Option<bool>,
    pub(super) data_bitrate_bit_per_s: Option<i64>,
    pub(super) status_every_ticks: Option<i64>,
    pub(super) watchdog: Option<toml::Value>,
    pub(super) resync_commands: Option<i64>,
    pub(super) speed_source: Option<String>,
    pub(super) overrun_policy: Option<String>,
    pub(super) overrun_fault_count: Option<i64>,
    pub(super) overrun_window: Option<toml::Value>,
    pub(super) fifo_priority: Option<i64>,
    pub(super) mlockall: Option<bool>,
    pub(super) cpu: Option<i64>,
    pub(super) telemetry_capacity: Option<i64>,
    pub(super) cpu_dma_latency_us: Option<toml::Value>,
    pub(super) control_socket: Option<String>,
    pub(super) http_allow_remote: Option<bool>,
    #[serde(default)]
    pub(super) ids: RawIds,
    #[serde(default)]
    pub(super) actuator: RawActuator,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawIrregularity {
    pub(super) measured: Option<String>,
    pub(super) psd: Option<String>,
    pub(super) power_law_level_m2_per_rad_per_m: Option<f64>,
    pub(super) power_law_reference_rad_per_m: Option<f64>,
    pub(super) power_law_exponent: Option<f64>,
    pub(super) min_wavelength: Option<toml::Value>,
    pub(super) max_wavelength: Option<toml::Value>,
    pub(super) spacing: Option<toml::Value>,
    pub(super) seed: Option<i64>,
    pub(super) support_scatter: Option<toml::Value>,
    pub(super) correlation: Option<f64>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawRailModel {
    pub(super) kind: Option<String>,
    pub(super) support: Option<String>,
    pub(super) spans_behind: Option<i64>,
    pub(super) spans_ahead: Option<i64>,
    pub(super) elements_per_span: Option<i64>,
    pub(super) joint_every: Option<i64>,
    pub(super) second_collector: Option<toml::Value>,
    pub(super) suspension_stiffness: Option<toml::Value>,
    pub(super) heave_profile: Option<String>,
    pub(super) heave_from_bus: Option<bool>,
    pub(super) irregularity: Option<RawIrregularity>,
}

#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RawConfig {
    pub(super) description: Option<String>,
    #[serde(default)]
    pub(super) collector: RawCollector,
    #[serde(default)]
    pub(super) rails: RawRails,
    #[serde(default)]
    pub(super) model: RawModel,
    #[serde(default)]
    pub(super) integrator: RawIntegrator,
    #[serde(default)]
    pub(super) run: RawRun,
    #[serde(default)]
    pub(super) sweep: RawSweep,
    #[serde(default)]
    pub(super) hil: RawHil,
    pub(super) rail_model: Option<RawRailModel>,
}
