//! Raw → validated: units, ranges and cross-checks, each failure a named [`ConfigError`].

use std::path::Path;

use super::ctx::{Ctx, show};
use super::error::ConfigError;
use super::raw::{RawConfig, RawHil};
use super::{Config, RunParams, RunSpeed, SweepParams};
use crate::hil::HilParams;
use crate::hil::rt::OverrunPolicy;
use crate::hil::rt::plant::{ActuatorParams, PlantParams, SpeedSource as PlantSpeed};
use crate::model::{
    BrushArrangement, BrushParams, CollectorInitial, IntegrationParameters, MAX_MODES, ModelParams,
    RailInitial, RailParams,
};
use crate::units::{G, Quantity};

/// Largest collector-brush damping ratio accepted (well overdamped).
pub const MAX_BRUSH_DAMPING_RATIO: f64 = 10.0;
/// Largest rail modal damping ratio accepted (critical).
pub const MAX_RAIL_DAMPING_RATIO: f64 = 1.0;

pub(super) fn validate(raw: RawConfig, ctx: &Ctx) -> Result<Config, ConfigError> {
    let c = &raw.collector;
    let collector_mass = match (&c.mass, &c.weight) {
        (Some(_), Some(_)) => {
            return Err(ctx.err(
                "collector.weight",
                show(&c.weight),
                "give either `mass` or `weight`, not both",
            ));
        }
        (Some(_), None) => {
            let m = ctx.required("collector.mass", &c.mass, Quantity::Mass)?;
            ctx.positive("collector.mass", &c.mass, m)?
        }
        (None, Some(_)) => {
            let w = ctx.required("collector.weight", &c.weight, Quantity::Force)?;
            ctx.positive("collector.weight", &c.weight, w)? / G
        }
        (None, None) => {
            return Err(ctx.err("collector.mass", "", "missing: give `mass` or `weight`"));
        }
    };
    let alpha = c.weight_fraction_on_rails.unwrap_or(0.0);
    if !(0.0..=1.0).contains(&alpha) {
        return Err(ctx.err(
            "collector.weight_fraction_on_rails",
            alpha,
            "must be within 0..=1",
        ));
    }
    let arrangement = match c.brushes.as_deref().unwrap_or("dual-facing") {
        "dual-facing" => BrushArrangement::DualFacing,
        "single-sided" => BrushArrangement::SingleSided,
        other => {
            return Err(ctx.err(
                "collector.brushes",
                format!("\"{other}\""),
                "expected \"dual-facing\" or \"single-sided\"",
            ));
        }
    };
    let preload = ctx
        .opt_quantity("collector.preload", &c.preload, Quantity::Force)?
        .unwrap_or(0.0);
    ctx.non_negative("collector.preload", &c.preload, preload)?;
    let brush_mass = ctx
        .opt_quantity("collector.brush_mass", &c.brush_mass, Quantity::Mass)?
        .unwrap_or(0.0);
    ctx.non_negative("collector.brush_mass", &c.brush_mass, brush_mass)?;
    let vehicle_damping = ctx
        .opt_quantity(
            "collector.vehicle_damping",
            &c.vehicle_damping,
            Quantity::DampingCoefficient,
        )?
        .unwrap_or(0.0);
    ctx.non_negative(
        "collector.vehicle_damping",
        &c.vehicle_damping,
        vehicle_damping,
    )?;
    let collector_initial = match &c.initial {
        None => CollectorInitial::Static,
        Some(toml::Value::String(s)) if s == "static" => CollectorInitial::Static,
        Some(v) => CollectorInitial::Displacement(
            ctx.quantity("collector.initial", v, Quantity::Length)
                .map_err(|mut e| {
                    e.problem = format!("expected \"static\" or a displacement: {}", e.problem);
                    e
                })?,
        ),
    };

    let mut brushes = [BrushParams {
        spring_rate: 0.0,
        damping: 0.0,
    }; 2];
    for (i, (side, b)) in [("upper", &c.upper), ("lower", &c.lower)]
        .into_iter()
        .enumerate()
    {
        let (k_key, k_raw) = match &b.spring_rate {
            Some(_) => (format!("collector.{side}.spring_rate"), &b.spring_rate),
            None => ("collector.spring_rate".to_string(), &c.spring_rate),
        };
        let k = ctx.required(&k_key, k_raw, Quantity::Stiffness)?;
        let k = ctx.positive(&k_key, k_raw, k)?;
        let (ratio, coef, key) = if b.damping_ratio.is_some() || b.damping.is_some() {
            (b.damping_ratio, &b.damping, format!("collector.{side}"))
        } else {
            (c.damping_ratio, &c.damping, "collector".to_string())
        };
        let damping = match (ratio, coef) {
            (Some(_), Some(_)) => {
                return Err(ctx.err(
                    &format!("{key}.damping"),
                    show(coef),
                    "give either `damping_ratio` or `damping`, not both",
                ));
            }
            (Some(xi), None) => {
                let xi = ctx.ratio(&format!("{key}.damping_ratio"), xi, MAX_BRUSH_DAMPING_RATIO)?;
                2.0 * xi * (k * collector_mass).sqrt()
            }
            (None, Some(_)) => {
                let dk = format!("{key}.damping");
                let d = ctx.required(&dk, coef, Quantity::DampingCoefficient)?;
                ctx.non_negative(&dk, coef, d)?
            }
            (None, None) => 0.0,
        };
        brushes[i] = BrushParams {
            spring_rate: k,
            damping,
        };
    }

    let r = &raw.rails;
    let span = ctx.required("rails.span", &r.span, Quantity::Length)?;
    let span = ctx.positive("rails.span", &r.span, span)?;
    if span < MIN_SPAN {
        return Err(ctx.err(
            "rails.span",
            show(&r.span),
            format!("must be at least {MIN_SPAN} m (a support every few cm is not a span)"),
        ));
    }
    let modes = r.modes.unwrap_or(1);
    if !(1..=MAX_MODES as i64).contains(&modes) {
        return Err(ctx.err(
            "rails.modes",
            modes,
            format!("must be within 1..={MAX_MODES}"),
        ));
    }
    let modes = modes as usize;
    let mut rails = [RailParams {
        omega1: 0.0,
        mass_per_length: 0.0,
        damping_ratio: 0.0,
    }; 2];
    let mut given = [Vec::new(), Vec::new()];
    for (i, (side, s)) in [("upper", &r.upper), ("lower", &r.lower)]
        .into_iter()
        .enumerate()
    {
        let pick = |own: &Option<toml::Value>, shared: &Option<toml::Value>, name: &str| match own {
            Some(_) => (format!("rails.{side}.{name}"), own.clone()),
            None => (format!("rails.{name}"), shared.clone()),
        };
        let (wk, wr) = pick(
            &s.natural_frequency,
            &r.natural_frequency,
            "natural_frequency",
        );
        let omega1 = ctx.required(&wk, &wr, Quantity::AngularFrequency)?;
        let omega1 = ctx.positive(&wk, &wr, omega1)?;
        let (mk, mr) = pick(&s.mass_per_length, &r.mass_per_length, "mass_per_length");
        let rho_a = ctx.required(&mk, &mr, Quantity::MassPerLength)?;
        let rho_a = ctx.positive(&mk, &mr, rho_a)?;
        let (xk, xi) = match s.damping_ratio {
            Some(x) => (format!("rails.{side}.damping_ratio"), x),
            None => (
                "rails.damping_ratio".to_string(),
                r.damping_ratio.unwrap_or(0.0),
            ),
        };
        let xi = ctx.ratio(&xk, xi, MAX_RAIL_DAMPING_RATIO)?;
        rails[i] = RailParams {
            omega1,
            mass_per_length: rho_a,
            damping_ratio: xi,
        };
        if let Some(list) = &s.initial_modes {
            let key = format!("rails.{side}.initial_modes");
            if list.len() > modes {
                return Err(ctx.err(
                    &key,
                    list.len(),
                    format!("more amplitudes than rails.modes = {modes}"),
                ));
            }
            for (n, v) in list.iter().enumerate() {
                given[i].push(ctx.quantity(&format!("{key}[{n}]"), v, Quantity::Length)?);
            }
        }
    }
    let has_given = r.upper.initial_modes.is_some() || r.lower.initial_modes.is_some();
    let rail_initial = match (r.initial.as_deref().unwrap_or("sag"), has_given) {
        ("sag", false) => RailInitial::StaticSag,
        ("flat", false) => RailInitial::Flat,
        ("given", _) => RailInitial::Given(given),
        (other @ ("sag" | "flat"), true) => {
            return Err(ctx.err(
                "rails.initial",
                format!("\"{other}\""),
                "initial_modes are given: set rails.initial = \"given\"",
            ));
        }
        (other, _) => {
            return Err(ctx.err(
                "rails.initial",
                format!("\"{other}\""),
                "expected \"sag\", \"flat\" or \"given\"",
            ));
        }
    };

    let i = &raw.integrator;
    let dt = ctx
        .opt_quantity("integrator.step", &i.step, Quantity::Time)?
        .unwrap_or(1e-4);
    let dt = ctx.positive("integrator.step", &i.step, dt)?;
    if !(MIN_STEP..=MAX_STEP).contains(&dt) {
        return Err(ctx.err(
            "integrator.step",
            show(&i.step),
            format!(
                "must be within {} us..={} ms",
                MIN_STEP * 1e6,
                MAX_STEP * 1e3
            ),
        ));
    }
    let substeps = i.substeps.unwrap_or(1);
    if !(1..=1000).contains(&substeps) {
        return Err(ctx.err("integrator.substeps", substeps, "must be within 1..=1000"));
    }
    let integration = IntegrationParameters {
        dt,
        substeps: substeps as u32,
    };

    let model = ModelParams {
        collector_mass,
        weight_fraction: alpha,
        preload,
        arrangement,
        brush_mass,
        vehicle_damping,
        brushes,
        rails,
        span,
        modes,
        rail_gravity: r.gravity.unwrap_or(true),
        rail_initial,
        collector_initial,
        convective_term: raw.model.convective_term.unwrap_or(false),
    };

    let margin = crate::model::rk4_stability_margin(&model, integration.h());
    if margin < 1.0 {
        return Err(ctx.err(
            "integrator.step",
            show(&i.step),
            format!(
                "RK4 step {:.4} ms is unstable for this model (stability margin {:.2}); \
                 the largest stable step is about {:.4} ms: lower `integrator.step` or raise `integrator.substeps`",
                integration.h() * 1e3,
                margin,
                integration.h() * margin * 1e3
            ),
        ));
    }

    let run = &raw.run;
    let speed = match (&run.speed, &run.profile) {
        (Some(_), Some(_)) => {
            return Err(ctx.err(
                "run.profile",
                "",
                "give either `speed` or `profile`, not both",
            ));
        }
        (_, Some(p)) => {
            let base = ctx.file.parent().unwrap_or(Path::new("."));
            RunSpeed::Profile(base.join(p))
        }
        (s, None) => {
            let v = ctx
                .opt_quantity("run.speed", s, Quantity::Speed)?
                .unwrap_or(300.0 * crate::units::MPH);
            RunSpeed::Constant(ctx.non_negative("run.speed", s, v)?)
        }
    };
    let duration = ctx.opt_quantity("run.duration", &run.duration, Quantity::Time)?;
    if let Some(d) = duration {
        ctx.positive("run.duration", &run.duration, d)?;
    }
    let run = RunParams { speed, duration };

    let s = &raw.sweep;
    let mph = crate::units::MPH;
    let sweep = SweepParams {
        from: ctx
            .opt_quantity("sweep.from", &s.from, Quantity::Speed)?
            .unwrap_or(5.0 * mph),
        to: ctx
            .opt_quantity("sweep.to", &s.to, Quantity::Speed)?
            .unwrap_or(300.0 * mph),
        step: ctx
            .opt_quantity("sweep.step", &s.step, Quantity::Speed)?
            .unwrap_or(0.5 * mph),
        duration: ctx
            .opt_quantity("sweep.duration", &s.duration, Quantity::Time)?
            .unwrap_or(10.0),
        window: ctx
            .opt_quantity("sweep.window", &s.window, Quantity::Time)?
            .unwrap_or(2.0),
    };
    validate_sweep(&sweep).map_err(|(key, problem)| ctx.err(key, "", problem))?;

    let hil = validate_hil(&raw.hil, ctx, &model, integration, &run)?;
    let rail_model = super::rail::validate_rail_model(&raw.rail_model, ctx, &model)?;
    Ok(Config {
        source: ctx.file.to_path_buf(),
        description: raw.description.unwrap_or_default(),
        model,
        integration,
        run,
        sweep,
        hil,
        rail_model,
        origin: super::Origin::default(),
    })
}

/// Shortest span accepted, m.
pub const MIN_SPAN: f64 = 0.1;
/// Shortest RK4 step accepted, s.
pub const MIN_STEP: f64 = 1e-6;
/// Longest RK4 step accepted, s.
pub const MAX_STEP: f64 = 0.01;
/// Most speeds in one sweep (the default grid has 591).
pub const MAX_SWEEP_POINTS: f64 = 100_000.0;

/// Check a sweep's grid and windows (values already finite); the error names the key.
pub fn validate_sweep(s: &SweepParams) -> Result<(), (&'static str, String)> {
    if s.from <= 0.0 {
        return Err(("sweep.from", "must be greater than zero".into()));
    }
    if s.to < s.from {
        return Err(("sweep.to", "must not be below sweep.from".into()));
    }
    if s.step <= 0.0 {
        return Err(("sweep.step", "must be greater than zero".into()));
    }
    let points = (s.to - s.from) / s.step + 1.0;
    if points.is_nan() || points > MAX_SWEEP_POINTS {
        return Err((
            "sweep.step",
            format!(
                "gives {points:.3e} speeds from sweep.from to sweep.to; at most {MAX_SWEEP_POINTS} \
                 are allowed: use a larger step"
            ),
        ));
    }
    if s.duration <= 0.0 {
        return Err(("sweep.duration", "must be greater than zero".into()));
    }
    if s.window <= 0.0 || s.window > s.duration {
        return Err((
            "sweep.window",
            "must be greater than zero and at most sweep.duration".into(),
        ));
    }
    Ok(())
}

fn validate_hil(
    h: &RawHil,
    ctx: &Ctx,
    model: &ModelParams,
    integration: IntegrationParameters,
    run: &RunParams,
) -> Result<HilParams, ConfigError> {
    let rate_hz = match &h.rate {
        Some(v) => ctx.quantity("hil.rate", v, Quantity::Rate)?,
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
                super::profile::load_profile(p)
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
    );
    // The load is refused where a CAN interface is opened (`HilParams::check_bus_load`), not
    // here: the same config runs at 10 kHz on `--interface inprocess`.
    let watchdog = ctx
        .opt_quantity("hil.watchdog", &h.watchdog, Quantity::Time)?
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
        set("damper_command", r.damper_command, &mut ids.damper_command)?;
        set("speed_command", r.speed_command, &mut ids.speed_command)?;
        set("vehicle_motion", r.vehicle_motion, &mut ids.vehicle_motion)?;
    }
    let all = [
        ("plant_forces", ids.plant_forces),
        ("plant_motion", ids.plant_motion),
        ("plant_rails", ids.plant_rails),
        ("plant_status", ids.plant_status),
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
             kind: Quantity,
             default: f64|
     -> Result<f64, ConfigError> {
        let full = format!("hil.actuator.{key}");
        let x = ctx.opt_quantity(&full, v, kind)?.unwrap_or(default);
        ctx.non_negative(&full, v, x)
    };
    let actuator = ActuatorParams {
        max_force: q("max_force", &a.max_force, Quantity::Force, 2000.0)?,
        rate_limit: q("rate_limit", &a.rate_limit, Quantity::ForceRate, 1.0e6)?,
        lag: q("lag", &a.lag, Quantity::Time, 0.0)?,
        delay_ticks: (q("delay", &a.delay, Quantity::Time, 0.0)? * rate_hz).round() as u32,
        max_coefficient: q(
            "max_coefficient",
            &a.max_coefficient,
            Quantity::DampingCoefficient,
            65535.0,
        )?,
        command_force_limit: q(
            "command_force_limit",
            &a.command_force_limit,
            Quantity::Force,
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
                .opt_quantity("hil.overrun_window", &h.overrun_window, Quantity::Time)?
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
            watchdog_ticks: (watchdog * rate_hz).round().max(1.0) as u32,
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
