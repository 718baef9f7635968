//! Raw → validated: units, ranges and cross-checks, each failure a named [`ConfigError`].

mod hil;

use std::path::Path;

use super::ctx::{Ctx, show};
use super::error::ConfigError;
use super::raw::RawConfig;
use super::{Config, RunParams, RunSpeed, SweepParams};
use crate::model::{
    BrushArrangement, BrushParams, CollectorInitial, ContactModel, IntegrationParameters,
    MAX_MODES, ModelParams, RailInitial, RailParams,
};
use crate::units::{G, Kind};
use hil::validate_hil;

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
            let m = ctx.required("collector.mass", &c.mass, Kind::Mass)?;
            ctx.positive("collector.mass", &c.mass, m)?
        }
        (None, Some(_)) => {
            let w = ctx.required("collector.weight", &c.weight, Kind::Force)?;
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
    let contact = match c.contact.as_deref().unwrap_or("linear") {
        "linear" => ContactModel::Linear,
        "unilateral" => ContactModel::Unilateral,
        other => {
            return Err(ctx.err(
                "collector.contact",
                format!("\"{other}\""),
                "expected \"linear\" (the report's: a brush can pull) or \"unilateral\" \
                 (a massless brush that leaves the rail instead of pulling)",
            ));
        }
    };
    let preload = ctx
        .opt_quantity("collector.preload", &c.preload, Kind::Force)?
        .unwrap_or(0.0);
    ctx.non_negative("collector.preload", &c.preload, preload)?;
    let brush_mass = ctx
        .opt_quantity("collector.brush_mass", &c.brush_mass, Kind::Mass)?
        .unwrap_or(0.0);
    ctx.non_negative("collector.brush_mass", &c.brush_mass, brush_mass)?;
    if contact == ContactModel::Unilateral && brush_mass > 0.0 {
        return Err(ctx.err(
            "collector.brush_mass",
            show(&c.brush_mass),
            "the unilateral contact model is a massless brush: leave `brush_mass` out or 0",
        ));
    }
    let vehicle_damping = ctx
        .opt_quantity(
            "collector.vehicle_damping",
            &c.vehicle_damping,
            Kind::DampingCoefficient,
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
            ctx.quantity("collector.initial", v, Kind::Length)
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
        let k = ctx.required(&k_key, k_raw, Kind::Stiffness)?;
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
                let d = ctx.required(&dk, coef, Kind::DampingCoefficient)?;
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
    let span = ctx.required("rails.span", &r.span, Kind::Length)?;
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
        let omega1 = ctx.required(&wk, &wr, Kind::AngularFrequency)?;
        let omega1 = ctx.positive(&wk, &wr, omega1)?;
        let (mk, mr) = pick(&s.mass_per_length, &r.mass_per_length, "mass_per_length");
        let rho_a = ctx.required(&mk, &mr, Kind::MassPerLength)?;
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
                given[i].push(ctx.quantity(&format!("{key}[{n}]"), v, Kind::Length)?);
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
        .opt_quantity("integrator.step", &i.step, Kind::Time)?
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
        contact,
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
                .opt_quantity("run.speed", s, Kind::Speed)?
                .unwrap_or(300.0 * crate::units::MPH);
            RunSpeed::Constant(ctx.non_negative("run.speed", s, v)?)
        }
    };
    let duration = ctx.opt_quantity("run.duration", &run.duration, Kind::Time)?;
    if let Some(d) = duration {
        ctx.positive("run.duration", &run.duration, d)?;
    }
    let run = RunParams { speed, duration };

    let s = &raw.sweep;
    let mph = crate::units::MPH;
    let sweep = SweepParams {
        from: ctx
            .opt_quantity("sweep.from", &s.from, Kind::Speed)?
            .unwrap_or(5.0 * mph),
        to: ctx
            .opt_quantity("sweep.to", &s.to, Kind::Speed)?
            .unwrap_or(300.0 * mph),
        step: ctx
            .opt_quantity("sweep.step", &s.step, Kind::Speed)?
            .unwrap_or(0.5 * mph),
        duration: ctx
            .opt_quantity("sweep.duration", &s.duration, Kind::Time)?
            .unwrap_or(10.0),
        window: ctx
            .opt_quantity("sweep.window", &s.window, Kind::Time)?
            .unwrap_or(2.0),
    };
    validate_sweep(&sweep).map_err(|(key, problem)| ctx.err(key, "", problem))?;

    let hil = validate_hil(&raw.hil, ctx, &model, integration, &run)?;
    let rail_model = super::rail::validate_rail_model(&raw.rail_model, ctx, &model)?;
    if rail_model.is_some() && model.contact != ContactModel::Linear {
        return Err(ctx.err(
            "collector.contact",
            "\"unilateral\"",
            "the window model (rail_model.kind = \"window\") has the report's linear contact \
             only: set collector.contact = \"linear\" with it, or leave [rail_model] out for \
             one-sided contact on the report model",
        ));
    }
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
