//! `[rail_model]`: the report model (default) or the window model with its
//! switches, each value checked and any failure naming its key (docs/config.md).

use std::path::Path;
use std::sync::Arc;

use super::ctx::Ctx;
use super::error::ConfigError;
use super::raw::{RawIrregularity, RawRailModel};
use crate::model::ModelParams;
use crate::model::rail::beam::MAX_ELEMENTS;
use crate::model::rail::irregularity::{Band, Psd, generate, parse_measured, parse_two_columns};
use crate::model::rail::{
    CONTINUOUS_SPANS_AHEAD, CONTINUOUS_SPANS_BEHIND, HeaveProfile, Irregularity,
    MAX_ELEMENTS_PER_SPAN, MAX_JOINT_EVERY, MAX_SPANS, REAR_MARGIN_SPANS, RailSetup, SupportKind,
    TrackSource, WindowParams,
};
use crate::units::Kind;

/// Default shortest wavelength of a generated profile, m.
pub const DEFAULT_MIN_WAVELENGTH: f64 = 1.0;
/// Default longest wavelength of a generated profile, m.
pub const DEFAULT_MAX_WAVELENGTH: f64 = 100.0;
/// Default sample spacing of a generated profile, m.
pub const DEFAULT_SPACING: f64 = 0.1;

fn int_in(
    ctx: &Ctx,
    key: &str,
    v: Option<i64>,
    default: i64,
    range: std::ops::RangeInclusive<i64>,
) -> Result<i64, ConfigError> {
    let x = v.unwrap_or(default);
    if range.contains(&x) {
        Ok(x)
    } else {
        Err(ctx.err(
            key,
            x,
            format!("must be within {}..={}", range.start(), range.end()),
        ))
    }
}

/// Read a data file named by `key` (relative to the config's folder).
fn read_data(
    ctx: &Ctx,
    key: &str,
    name: &str,
) -> Result<(std::path::PathBuf, String), ConfigError> {
    let base = ctx.file.parent().unwrap_or(Path::new("."));
    let path = base.join(name);
    let text = std::fs::read_to_string(&path).map_err(|e| {
        ctx.err(
            key,
            format!("\"{name}\""),
            format!("cannot read {}: {e}", path.display()),
        )
    })?;
    Ok((path, text))
}

/// `[rail_model]` → `None` (the report model) or the window model's setup.
pub(super) fn validate_rail_model(
    raw: &Option<RawRailModel>,
    ctx: &Ctx,
    model: &ModelParams,
) -> Result<Option<RailSetup>, ConfigError> {
    let Some(r) = raw else { return Ok(None) };
    let kind = r.kind.as_deref().unwrap_or("report");
    match kind {
        "report" => {
            // Switches under the report model would be silently ignored: refuse them.
            let given = [
                ("support", r.support.is_some()),
                ("spans_behind", r.spans_behind.is_some()),
                ("spans_ahead", r.spans_ahead.is_some()),
                ("elements_per_span", r.elements_per_span.is_some()),
                ("joint_every", r.joint_every.is_some()),
                ("second_collector", r.second_collector.is_some()),
                ("suspension_stiffness", r.suspension_stiffness.is_some()),
                ("heave_profile", r.heave_profile.is_some()),
                ("heave_from_bus", r.heave_from_bus.is_some()),
                ("irregularity", r.irregularity.is_some()),
            ];
            if let Some((k, _)) = given.iter().find(|g| g.1) {
                return Err(ctx.err(
                    &format!("rail_model.{k}"),
                    "",
                    "applies to the window model only: set rail_model.kind = \"window\"",
                ));
            }
            return Ok(None);
        }
        "window" => {}
        other => {
            return Err(ctx.err(
                "rail_model.kind",
                format!("\"{other}\""),
                "expected \"report\" (the 1972 model, default) or \"window\"",
            ));
        }
    }
    let support = match r.support.as_deref().unwrap_or("simple") {
        "simple" => SupportKind::SimplySupported,
        "continuous" => SupportKind::Continuous,
        other => {
            return Err(ctx.err(
                "rail_model.support",
                format!("\"{other}\""),
                "expected \"simple\" (simply supported spans) or \"continuous\" (welded rail)",
            ));
        }
    };
    let max = MAX_SPANS as i64 - 1;
    // Continuous rail couples the spans: its default window is the measured converged
    // one. Simply supported spans are uncoupled, so one span is exact for one collector.
    let (default_behind, default_ahead) = match support {
        SupportKind::Continuous => (
            CONTINUOUS_SPANS_BEHIND as i64,
            CONTINUOUS_SPANS_AHEAD as i64,
        ),
        SupportKind::SimplySupported => (0, 0),
    };
    let behind = int_in(
        ctx,
        "rail_model.spans_behind",
        r.spans_behind,
        default_behind,
        0..=max,
    )?;
    let ahead = int_in(
        ctx,
        "rail_model.spans_ahead",
        r.spans_ahead,
        default_ahead,
        0..=max,
    )?;
    if behind + 1 + ahead > MAX_SPANS as i64 {
        return Err(ctx.err(
            "rail_model.spans_ahead",
            ahead,
            format!(
                "spans_behind + 1 + spans_ahead = {} spans: at most {MAX_SPANS}",
                behind + 1 + ahead
            ),
        ));
    }
    let min_el = model.modes.max(2) as i64;
    let elements = int_in(
        ctx,
        "rail_model.elements_per_span",
        r.elements_per_span,
        8.max(min_el),
        min_el..=MAX_ELEMENTS_PER_SPAN as i64,
    )?;
    if support == SupportKind::Continuous && (behind + 1 + ahead) * elements > MAX_ELEMENTS as i64 {
        return Err(ctx.err(
            "rail_model.elements_per_span",
            elements,
            format!(
                "{} elements over the window: at most {MAX_ELEMENTS} (fewer spans or elements per span)",
                (behind + 1 + ahead) * elements
            ),
        ));
    }
    let joint_every = match r.joint_every {
        None => None,
        Some(_) if support == SupportKind::SimplySupported => {
            return Err(ctx.err(
                "rail_model.joint_every",
                r.joint_every.unwrap_or_default(),
                "applies to continuous rail only (simply supported spans are jointed at every support)",
            ));
        }
        Some(k) => Some(int_in(
            ctx,
            "rail_model.joint_every",
            Some(k),
            1,
            1..=MAX_JOINT_EVERY as i64,
        )? as usize),
    };
    let second = ctx.opt_quantity(
        "rail_model.second_collector",
        &r.second_collector,
        Kind::Length,
    )?;
    if let Some(d) = second {
        let max = behind as f64 * model.span;
        if !(d > 0.0 && d <= max) {
            return Err(ctx.err(
                "rail_model.second_collector",
                super::ctx::show(&r.second_collector),
                format!(
                    "the second collector's distance behind the first must be > 0 and at most \
                     spans_behind × span = {max:.3} m (the window must hold it)"
                ),
            ));
        }
        let n = REAR_MARGIN_SPANS;
        let max = (behind - n as i64).max(0) as f64 * model.span;
        if support == SupportKind::Continuous && d > max {
            return Err(ctx.err(
                "rail_model.second_collector",
                super::ctx::show(&r.second_collector),
                format!(
                    "on continuous rail the second collector must stay at least {n} spans from the \
                     window's clamped rear end (closer, its brush force is more than 3 % off a long \
                     beam): at most (spans_behind − {n}) × span = ({behind} − {n}) × {:.3} m = \
                     {max:.3} m; raise rail_model.spans_behind to at least {}",
                    model.span,
                    (d / model.span).ceil() as i64 + n as i64
                ),
            ));
        }
    }
    let k_v = ctx
        .opt_quantity(
            "rail_model.suspension_stiffness",
            &r.suspension_stiffness,
            Kind::Stiffness,
        )?
        .unwrap_or(0.0);
    let spring = model.brushes[0].spring_rate + model.brushes[1].spring_rate;
    if !(0.0..=1e3 * spring).contains(&k_v) {
        return Err(ctx.err(
            "rail_model.suspension_stiffness",
            super::ctx::show(&r.suspension_stiffness),
            format!(
                "must be within 0..={:.3e} N/m (1000 × the brush springs K1 + K2)",
                1e3 * spring
            ),
        ));
    }
    let window = WindowParams {
        support,
        spans_behind: behind as usize,
        spans_ahead: ahead as usize,
        joint_every,
        elements_per_span: elements as usize,
        second_collector: second,
        suspension_stiffness: k_v,
    };
    window
        .validate(model)
        .map_err(|e| ctx.err("rail_model", "", e.to_string()))?;
    let no_path = k_v == 0.0 && model.vehicle_damping == 0.0;
    let heave_from_bus = r.heave_from_bus.unwrap_or(false);
    if heave_from_bus {
        let key = "rail_model.heave_from_bus";
        if r.heave_profile.is_some() {
            return Err(ctx.err(
                key,
                "true",
                "heave comes from a profile file (heave_profile) or from VehicleMotion frames \
                 on the bus, not both",
            ));
        }
        if no_path {
            return Err(ctx.err(
                key,
                "true",
                "heave has no path into the model: set rail_model.suspension_stiffness \
                 or collector.vehicle_damping",
            ));
        }
    }
    let heave = match &r.heave_profile {
        None => None,
        Some(name) => {
            let key = "rail_model.heave_profile";
            if no_path {
                return Err(ctx.err(
                    key,
                    format!("\"{name}\""),
                    "heave has no path into the model: set rail_model.suspension_stiffness \
                     or collector.vehicle_damping",
                ));
            }
            let (path, text) = read_data(ctx, key, name)?;
            let points = parse_two_columns(&text, [(Kind::Time, "time"), (Kind::Length, "heave")])
                .map_err(|(line, p)| ctx.err(key, path.display(), format!("line {line}: {p}")))?;
            let h = HeaveProfile::new(points)
                .map_err(|e| ctx.err(key, path.display(), e.to_string()))?;
            Some(Arc::new(h))
        }
    };
    let irregularity = match &r.irregularity {
        None => Irregularity::none(),
        Some(i) => irregularity(i, ctx)?,
    };
    Ok(Some(RailSetup {
        window,
        irregularity,
        heave,
        heave_from_bus,
    }))
}

fn irregularity(i: &RawIrregularity, ctx: &Ctx) -> Result<Irregularity, ConfigError> {
    const P: &str = "rail_model.irregularity";
    let seed = i.seed.unwrap_or(1);
    if seed < 0 {
        return Err(ctx.err(&format!("{P}.seed"), seed, "must not be negative"));
    }
    let sigma = ctx
        .opt_quantity(
            &format!("{P}.support_scatter"),
            &i.support_scatter,
            Kind::Length,
        )?
        .unwrap_or(0.0);
    if !(0.0..=0.05).contains(&sigma) {
        return Err(ctx.err(
            &format!("{P}.support_scatter"),
            super::ctx::show(&i.support_scatter),
            "support-height scatter σ must be within 0..=50 mm",
        ));
    }
    let random_keys = [
        (
            "power_law_level_m2_per_rad_per_m",
            i.power_law_level_m2_per_rad_per_m.is_some(),
        ),
        (
            "power_law_reference_rad_per_m",
            i.power_law_reference_rad_per_m.is_some(),
        ),
        ("power_law_exponent", i.power_law_exponent.is_some()),
        ("min_wavelength", i.min_wavelength.is_some()),
        ("max_wavelength", i.max_wavelength.is_some()),
        ("spacing", i.spacing.is_some()),
    ];
    let track = match (&i.measured, &i.psd) {
        (Some(_), Some(_)) => {
            return Err(ctx.err(
                &format!("{P}.psd"),
                "",
                "give either `measured` or `psd`, not both",
            ));
        }
        (Some(name), None) => {
            if let Some((k, _)) = random_keys.iter().find(|k| k.1) {
                return Err(ctx.err(
                    &format!("{P}.{k}"),
                    "",
                    "applies to a PSD-generated profile (`psd`), not a measured one",
                ));
            }
            let key = format!("{P}.measured");
            let (path, text) = read_data(ctx, &key, name)?;
            let t = parse_measured(&text).map_err(|(line, p)| {
                let at = if line > 0 {
                    format!("line {line}: ")
                } else {
                    String::new()
                };
                ctx.err(&key, path.display(), format!("{at}{p}"))
            })?;
            TrackSource::Measured(Arc::new(t))
        }
        (None, Some(name)) => {
            let key = format!("{P}.psd");
            let psd = parse_psd(name, i, ctx)?;
            let q = |k: &str, v: &Option<toml::Value>, d: f64| -> Result<f64, ConfigError> {
                Ok(ctx
                    .opt_quantity(&format!("{P}.{k}"), v, Kind::Length)?
                    .unwrap_or(d))
            };
            let band = Band {
                min_wavelength: q("min_wavelength", &i.min_wavelength, DEFAULT_MIN_WAVELENGTH)?,
                max_wavelength: q("max_wavelength", &i.max_wavelength, DEFAULT_MAX_WAVELENGTH)?,
            };
            let dx = q("spacing", &i.spacing, DEFAULT_SPACING)?;
            if !(dx > 0.0 && dx <= 0.5 * band.min_wavelength) {
                return Err(ctx.err(
                    &format!("{P}.spacing"),
                    super::ctx::show(&i.spacing),
                    format!(
                        "must be > 0 and at most half the shortest wavelength ({} m): \
                         the profile must resolve its band",
                        band.min_wavelength
                    ),
                ));
            }
            // Checks band, spacing and PSD (two samples: no work).
            generate(&psd, band, 2.0 * dx, dx, 0)
                .map_err(|e| ctx.err(&key, format!("\"{name}\""), e.to_string()))?;
            TrackSource::Random { psd, band, dx }
        }
        (None, None) => {
            if let Some((k, _)) = random_keys.iter().find(|k| k.1) {
                return Err(ctx.err(
                    &format!("{P}.{k}"),
                    "",
                    "applies to a PSD-generated profile: give `psd` too",
                ));
            }
            TrackSource::Smooth
        }
    };
    let correlation = match (i.correlation, &track) {
        (None, _) => 0.0,
        (Some(r), TrackSource::Random { .. }) if (0.0..=1.0).contains(&r) => r,
        (Some(r), TrackSource::Random { .. }) => {
            return Err(ctx.err(
                &format!("{P}.correlation"),
                r,
                "the correlation coefficient between the rails' profiles must be within 0..=1",
            ));
        }
        (Some(r), _) => {
            return Err(ctx.err(
                &format!("{P}.correlation"),
                r,
                "applies to a PSD-generated profile (`psd`); a measured profile is the same \
                 on both rails",
            ));
        }
    };
    Ok(Irregularity {
        track,
        support_sigma: sigma,
        seed: seed as u64,
        correlation,
    })
}

/// `"fra-1"` … `"fra-6"` or `"power-law"` (with its three keys).
fn parse_psd(name: &str, i: &RawIrregularity, ctx: &Ctx) -> Result<Psd, ConfigError> {
    const P: &str = "rail_model.irregularity";
    let key = format!("{P}.psd");
    let psd = if let Some(c) = name.strip_prefix("fra-") {
        match c.parse::<u8>() {
            Ok(c @ 1..=6) => Psd::FraClass(c),
            _ => {
                return Err(ctx.err(
                    &key,
                    format!("\"{name}\""),
                    "FRA track class must be fra-1 … fra-6",
                ));
            }
        }
    } else if name == "power-law" {
        let need = |k: &str, v: Option<f64>| {
            v.ok_or_else(|| ctx.err(&format!("{P}.{k}"), "", "missing: a power-law PSD needs it"))
        };
        Psd::PowerLaw {
            a: need(
                "power_law_level_m2_per_rad_per_m",
                i.power_law_level_m2_per_rad_per_m,
            )?,
            omega0: need(
                "power_law_reference_rad_per_m",
                i.power_law_reference_rad_per_m,
            )?,
            exponent: need("power_law_exponent", i.power_law_exponent)?,
        }
    } else {
        return Err(ctx.err(
            &key,
            format!("\"{name}\""),
            "expected \"fra-1\" … \"fra-6\" (FRA track classes) or \"power-law\"",
        ));
    };
    if !matches!(psd, Psd::PowerLaw { .. })
        && (i.power_law_level_m2_per_rad_per_m.is_some()
            || i.power_law_reference_rad_per_m.is_some()
            || i.power_law_exponent.is_some())
    {
        return Err(ctx.err(
            &format!("{P}.power_law_level_m2_per_rad_per_m"),
            "",
            "power_law_* keys apply to psd = \"power-law\" only",
        ));
    }
    psd.validate()
        .map_err(|e| ctx.err(&key, format!("\"{name}\""), e.to_string()))?;
    Ok(psd)
}
