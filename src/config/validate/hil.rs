//! The `[hil]` table: rate, bus, CAN ids, actuator, real-time and live-operation settings.

use crate::config::ctx::{Ctx, show};
use crate::config::error::ConfigError;
use crate::config::raw::RawHil;
use crate::config::{RunParams, RunSpeed};
use crate::hil::HilParams;
use crate::hil::rt::OverrunPolicy;
use crate::hil::rt::plant::{ActuatorParams, PlantParams, SpeedSource as PlantSpeed};
use crate::model::{IntegrationParameters, ModelParams};
use crate::units::Kind;

/// The `[hil]` table, checked against the model, its step and the run.
pub(super) fn validate_hil(
    h: &RawHil,
    ctx: &Ctx,
    model: &ModelParams,
    integration: IntegrationParameters,
    run: &RunParams,
) -> Result<HilParams, ConfigError> {
    let rate_hz = match &h.rate {
        Some(v) => ctx.quantity("hil.rate", v, Kind::Rate)?,
        None => 1000.0,
    };
    if !(100.0..=10_000.0).contains(&rate_hz) {
        return Err(ctx.err("hil.rate", show(&h.rate), "must be within 100 Hz..=10 kHz"));
    }
    let period = 1.0 / rate_hz;
    let substeps = (period / integration.h() - 1e-9).ceil().max(1.0);
    if substeps > 1000.0 {
        return Err(ctx.err(
            "integrator.step",
            "",
            "more than 1000 RK4 substeps per tick: raise integrator.step",
        ));
    }
    let hil_integration = IntegrationParameters {
        dt: period,
        substeps: substeps as u32,
    };
    let margin = crate::model::rk4_stability_margin(model, hil_integration.h());
    if margin < 1.0 {
        return Err(ctx.err(
            "hil.rate",
            show(&h.rate),
            format!(
                "RK4 substep {:.4} ms unstable (margin {margin:.2})",
                hil_integration.h() * 1e3
            ),
        ));
    }
    let bitrate = h.bitrate_bit_per_s.unwrap_or(1_000_000);
    if !(10_000..=8_000_000).contains(&bitrate) {
        return Err(ctx.err(
            "hil.bitrate_bit_per_s",
            bitrate,
            "must be within 10000..=8000000",
        ));
    }
    let data_bitrate = match (h.can_fd.unwrap_or(false), h.data_bitrate_bit_per_s) {
        (false, None) => None,
        (false, Some(d)) => {
            return Err(ctx.err(
                "hil.data_bitrate_bit_per_s",
                d,
                "is a CAN FD setting: set hil.can_fd = true, or remove it",
            ));
        }
        (true, d) => {
            let d = d.unwrap_or(2_000_000);
            if !(bitrate..=10_000_000).contains(&d) {
                return Err(ctx.err(
                    "hil.data_bitrate_bit_per_s",
                    d,
                    format!("must be within {bitrate}..=10000000 (at least hil.bitrate_bit_per_s)"),
                ));
            }
            Some(d as f64)
        }
    };
    let status_every = h.status_every_ticks.unwrap_or(10);
    if !(1..=10_000).contains(&status_every) {
        return Err(ctx.err(
            "hil.status_every_ticks",
            status_every,
            "must be within 1..=10000",
        ));
    }
    let speed = match h.speed_source.as_deref().unwrap_or("run") {
        "run" => match &run.speed {
            RunSpeed::Constant(v) => PlantSpeed::Constant(*v),
            RunSpeed::Profile(p) => PlantSpeed::Profile(
                crate::config::profile::load_profile(p)
                    .map_err(|e| ctx.err("run.profile", p.display(), e.to_string()))?,
            ),
        },
        "bus" => PlantSpeed::Bus,
        other => {
            return Err(ctx.err(
                "hil.speed_source",
                format!("\"{other}\""),
                "expected \"run\" or \"bus\"",
            ));
        }
    };
    let speed_frames = speed == PlantSpeed::Bus;
    let bus_load = crate::can::bus_load(
        rate_hz,
        bitrate as f64,
        data_bitrate,
        status_every as u32,
        speed_frames,
        model.contact != crate::model::ContactModel::Linear,
    );
    // The load is refused where a CAN interface is opened (`HilParams::check_bus_load`), not
    // here: the same config runs at 10 kHz on `--interface inprocess`.
    let watchdog = ctx
        .opt_quantity("hil.watchdog", &h.watchdog, Kind::Time)?
        .unwrap_or(0.010);
    ctx.positive("hil.watchdog", &h.watchdog, watchdog)?;
    let resync = h.resync_commands.unwrap_or(2);
    if !(1..=1000).contains(&resync) {
        return Err(ctx.err("hil.resync_commands", resync, "must be within 1..=1000"));
    }
    let mut ids = crate::can::Ids::default();
    {
        let r = &h.ids;
        let set = |key: &str, v: Option<i64>, slot: &mut u16| -> Result<(), ConfigError> {
            if let Some(v) = v {
                if !(0..=0x7FF).contains(&v) {
                    return Err(ctx.err(
                        &format!("hil.ids.{key}"),
                        format!("0x{v:X}"),
                        "not an 11-bit standard id (0..=0x7FF)",
                    ));
                }
                *slot = v as u16;
            }
            Ok(())
        };
        set("plant_forces", r.plant_forces, &mut ids.plant_forces)?;
        set("plant_motion", r.plant_motion, &mut ids.plant_motion)?;
        set("plant_rails", r.plant_rails, &mut ids.plant_rails)?;
        set("plant_status", r.plant_status, &mut ids.plant_status)?;
        set("plant_contact", r.plant_contact, &mut ids.plant_contact)?;
        set("damper_command", r.damper_command, &mut ids.damper_command)?;
        set("speed_command", r.speed_command, &mut ids.speed_command)?;
        set("vehicle_motion", r.vehicle_motion, &mut ids.vehicle_motion)?;
    }
    let all = [
        ("plant_forces", ids.plant_forces),
        ("plant_motion", ids.plant_motion),
        ("plant_rails", ids.plant_rails),
        ("plant_status", ids.plant_status),
        ("plant_contact", ids.plant_contact),
        ("damper_command", ids.damper_command),
        ("speed_command", ids.speed_command),
        ("vehicle_motion", ids.vehicle_motion),
    ];
    for (k, (first, a)) in all.iter().enumerate() {
        if let Some((second, _)) = all[k + 1..].iter().find(|(_, b)| b == a) {
            return Err(ctx.err(
                "hil.ids",
                format!("0x{a:X}"),
                format!("used by two messages: hil.ids.{first} and hil.ids.{second}"),
            ));
        }
    }
    let a = &h.actuator;
    let q = |key: &str,
             v: &Option<toml::Value>,
             kind: Kind,
             default: f64|
     -> Result<f64, ConfigError> {
        let full = format!("hil.actuator.{key}");
        let x = ctx.opt_quantity(&full, v, kind)?.unwrap_or(default);
        ctx.non_negative(&full, v, x)
    };
    let actuator = ActuatorParams {
        max_force: q("max_force", &a.max_force, Kind::Force, 2000.0)?,
        rate_limit: q("rate_limit", &a.rate_limit, Kind::ForceRate, 1.0e6)?,
        lag: q("lag", &a.lag, Kind::Time, 0.0)?,
        delay_ticks: (q("delay", &a.delay, Kind::Time, 0.0)? * rate_hz).round() as u32,
        max_coefficient: q(
            "max_coefficient",
            &a.max_coefficient,
            Kind::DampingCoefficient,
            65535.0,
        )?,
        command_force_limit: q(
            "command_force_limit",
            &a.command_force_limit,
            Kind::Force,
            10_000.0,
        )?,
    };
    if actuator.delay_ticks > 10_000 {
        return Err(ctx.err(
            "hil.actuator.delay",
            show(&a.delay),
            "more than 10000 ticks",
        ));
    }
    let overrun = match h.overrun_policy.as_deref().unwrap_or("continue") {
        "continue" => OverrunPolicy::Continue,
        "fault" => {
            let count = h.overrun_fault_count.unwrap_or(10);
            if !(1..=1_000_000).contains(&count) {
                return Err(ctx.err(
                    "hil.overrun_fault_count",
                    count,
                    "must be within 1..=1000000",
                ));
            }
            let window = ctx
                .opt_quantity("hil.overrun_window", &h.overrun_window, Kind::Time)?
                .unwrap_or(1.0);
            ctx.positive("hil.overrun_window", &h.overrun_window, window)?;
            OverrunPolicy::Fault {
                count: count as u32,
                window_ticks: (window * rate_hz).round().max(1.0) as u64,
            }
        }
        other => {
            return Err(ctx.err(
                "hil.overrun_policy",
                format!("\"{other}\""),
                "expected \"continue\" or \"fault\"",
            ));
        }
    };
    let fifo_priority = match h.fifo_priority {
        Some(p) if !(1..=99).contains(&p) => {
            return Err(ctx.err("hil.fifo_priority", p, "must be within 1..=99"));
        }
        p => p.map(|p| p as i32),
    };
    let cpu = match h.cpu {
        Some(c) if c < 0 => return Err(ctx.err("hil.cpu", c, "must not be negative")),
        c => c.map(|c| c as usize),
    };
    let telemetry_capacity = h.telemetry_capacity.unwrap_or(8192);
    // Allocated at start: bounded so a typo cannot cost a gigabyte (262144 records is
    // over 4 minutes of buffer at 1 kHz).
    if !(16..=262_144).contains(&telemetry_capacity) {
        return Err(ctx.err(
            "hil.telemetry_capacity",
            telemetry_capacity,
            "must be within 16..=262144 records (allocated at start)",
        ));
    }
    // PM QoS: by default held at 0 µs whenever a real-time option is on.
    let rt_on = fifo_priority.is_some() || h.mlockall.unwrap_or(false);
    let cpu_dma_latency_us = match &h.cpu_dma_latency_us {
        None => rt_on.then_some(0),
        Some(toml::Value::String(s)) if s == "off" => None,
        Some(toml::Value::Integer(us)) if (0..=10_000_000).contains(us) => Some(*us as u32),
        Some(v) => {
            return Err(ctx.err(
                "hil.cpu_dma_latency_us",
                v,
                "expected a wake-up latency in µs within 0..=10000000, or \"off\"",
            ));
        }
    };
    use crate::hil::live::control::SocketSetting;
    let control_socket = match h.control_socket.as_deref() {
        None => SocketSetting::Default,
        Some("off") => SocketSetting::Off,
        Some("") => {
            return Err(ctx.err(
                "hil.control_socket",
                "\"\"",
                "give a socket path, or \"off\" for none",
            ));
        }
        Some(p) => SocketSetting::Path(std::path::PathBuf::from(p)),
    };
    Ok(HilParams {
        plant: PlantParams {
            rate_hz,
            ids,
            status_every: status_every as u32,
            watchdog_periods: (watchdog * rate_hz).round().max(1.0) as u32,
            resync_commands: resync as u32,
            actuator,
            speed,
        },
        integration: hil_integration,
        interface: h.interface.clone().unwrap_or_else(|| "vcan0".into()),
        bitrate: bitrate as f64,
        data_bitrate,
        bus_load,
        overrun,
        fifo_priority,
        mlockall: h.mlockall.unwrap_or(false),
        cpu,
        telemetry_capacity: telemetry_capacity as usize,
        cpu_dma_latency_us,
        control_socket,
        http_allow_remote: h.http_allow_remote.unwrap_or(false),
    })
}
