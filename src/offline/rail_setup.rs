//! What `compare-rails` and `monte-carlo` are run with, from their options (the command
//! line's flags, the Python package's keywords): the cases built from the window options
//! and the config's window, the speed grid, and the irregularity spectrum's text form.
//! Here, not in the command line, so that every front end builds the same cases and
//! refuses the same values with the same messages (they name the command-line flag).

use crate::model::ModelParams;
use crate::model::rail::irregularity::Psd;
use crate::model::rail::{
    CONTINUOUS_SPANS_AHEAD, CONTINUOUS_SPANS_BEHIND, REAR_MARGIN_SPANS, WindowParams,
};
use crate::units::MPH;

use super::rail_case::{RailCase, standard_cases};

/// Default spacing of the two-collector cases, spans (the documented main run).
pub const DEFAULT_SPACING_SPANS: f64 = 2.5;

/// The case names, in the order of [`standard_cases`].
pub const CASE_NAMES: [&str; 5] = [
    "report",
    "simple",
    "continuous",
    "simple-2c",
    "continuous-2c",
];

/// Most speeds a rail grid may have.
pub const MAX_RAIL_SPEEDS: f64 = 10_000.0;

/// The window options of both commands; `None` takes the config's window, else the default.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct WindowOptions {
    /// Spans kept behind the collector's span.
    pub behind: Option<usize>,
    /// Spans kept ahead of the collector's span.
    pub ahead: Option<usize>,
    /// Continuous rail: beam elements per span.
    pub elements_per_span: Option<usize>,
    /// Continuous rail: a joint every K supports.
    pub joint_every: Option<usize>,
    /// Two-collector cases: the second collector's distance behind the first, m.
    pub spacing: Option<f64>,
}

/// Options or grids a rail study refuses: the message names the flag.
#[derive(Debug, thiserror::Error, PartialEq)]
#[error("{0}")]
pub struct RailOptionError(pub String);

/// The cases named in `wanted` (from [`CASE_NAMES`], duplicates dropped), built from the
/// options, else the config's window `from_cfg`, else the defaults; checked.
pub fn cases(
    model: &ModelParams,
    from_cfg: Option<&WindowParams>,
    w: &WindowOptions,
    wanted: &[&str],
) -> Result<Vec<RailCase>, RailOptionError> {
    let err = |s: String| Err(RailOptionError(s));
    if let Some(bad) = wanted.iter().find(|n| !CASE_NAMES.contains(n)) {
        return err(format!(
            "case `{bad}`: expected one of {}",
            CASE_NAMES.join(", ")
        ));
    }
    let behind = w
        .behind
        .or(from_cfg.map(|c| c.spans_behind).filter(|&b| b > 0))
        .unwrap_or(CONTINUOUS_SPANS_BEHIND);
    let ahead = w
        .ahead
        .or(from_cfg.map(|c| c.spans_ahead).filter(|&a| a > 0))
        .unwrap_or(CONTINUOUS_SPANS_AHEAD);
    let elements = w
        .elements_per_span
        .or(from_cfg.map(|c| c.elements_per_span))
        .unwrap_or(8.max(model.modes));
    let joint = w.joint_every.or(from_cfg.and_then(|c| c.joint_every));
    let spacing = w
        .spacing
        .or(from_cfg.and_then(|c| c.second_collector))
        .unwrap_or(DEFAULT_SPACING_SPANS * model.span);
    let two = wanted
        .iter()
        .any(|c| *c == "simple-2c" || *c == "continuous-2c");
    if two && !(spacing > 0.0 && spacing <= behind as f64 * model.span) {
        return err(format!(
            "--spacing {spacing:.3} m: the second collector must be behind the first and stay in the window: \
             0 < spacing ≤ --behind × span = {} × {:.3} m = {:.3} m (raise --behind or lower --spacing)",
            behind,
            model.span,
            behind as f64 * model.span
        ));
    }
    let margin = REAR_MARGIN_SPANS;
    let near = behind.saturating_sub(margin) as f64 * model.span;
    if wanted.contains(&"continuous-2c") && spacing > near {
        return err(format!(
            "--spacing {spacing:.3} m with --behind {behind}: on continuous rail the second collector \
             must stay at least {margin} spans from the window's clamped rear end (closer, its brush \
             force is more than 3 % off a long beam): at most (--behind − {margin}) × span = {near:.3} m \
             (raise --behind to at least {} or lower --spacing)",
            (spacing / model.span).ceil() as usize + margin
        ));
    }
    let all = standard_cases(behind, ahead, elements, joint, spacing);
    let mut out: Vec<RailCase> = Vec::new();
    for c in wanted {
        if let Some(case) = all.iter().find(|k| k.name == *c)
            && !out.iter().any(|o| o.name == case.name)
        {
            out.push(case.clone());
        }
    }
    for c in &out {
        c.window.validate(model).map_err(|e| {
            RailOptionError(format!(
                "case {} (--behind, --ahead, --elements-per-span): {e}",
                c.name
            ))
        })?;
    }
    Ok(out)
}

/// The speed grid of a rail study, m/s, `from` to `to` inclusive by `step`; refuses more
/// than [`MAX_RAIL_SPEEDS`] speeds and a `window` longer than `duration`.
pub fn rail_speeds(
    from: f64,
    to: f64,
    step: f64,
    duration: f64,
    window: f64,
) -> Result<Vec<f64>, RailOptionError> {
    if to < from {
        return Err(RailOptionError("--to: must not be below --from".into()));
    }
    let n = ((to - from) / step + 1e-9).floor() + 1.0;
    // A NaN (from a NaN or infinite bound or step) is refused too.
    if n.is_nan() || n > MAX_RAIL_SPEEDS {
        return Err(RailOptionError(format!(
            "--step: gives {n:.0} speeds from --from to --to; at most 10000: use a larger step"
        )));
    }
    if window > duration {
        return Err(RailOptionError(
            "--window: must be at most --duration".into(),
        ));
    }
    Ok((0..n as usize).map(|k| from + k as f64 * step).collect())
}

/// The default speed step of `compare-rails` (2.5 mph) and `monte-carlo` (10 mph), m/s.
pub const COMPARE_STEP: f64 = 2.5 * MPH;
/// See [`COMPARE_STEP`].
pub const MONTE_CARLO_STEP: f64 = 10.0 * MPH;

/// `--psd`: `fra-1` … `fra-6`, or `power-law:LEVEL,OMEGA0,EXPONENT` (m²/(rad/m), rad/m, –).
pub fn parse_psd(s: &str) -> Result<Psd, String> {
    let p = if let Some(c) = s.strip_prefix("fra-") {
        match c.parse::<u8>() {
            Ok(c) => Psd::FraClass(c),
            Err(_) => return Err(format!("`{s}`: FRA class must be fra-1 … fra-6")),
        }
    } else if let Some(rest) = s.strip_prefix("power-law:") {
        let v: Vec<f64> = rest
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| {
                format!("`{s}`: expected power-law:LEVEL,OMEGA0,EXPONENT (three numbers)")
            })?;
        if v.len() != 3 {
            return Err(format!(
                "`{s}`: expected power-law:LEVEL,OMEGA0,EXPONENT (three numbers)"
            ));
        }
        Psd::PowerLaw {
            a: v[0],
            omega0: v[1],
            exponent: v[2],
        }
    } else {
        return Err(format!(
            "`{s}`: expected fra-1 … fra-6 or power-law:LEVEL_m2_per_rad_per_m,OMEGA0_rad_per_m,EXPONENT"
        ));
    };
    p.validate().map_err(|e| e.to_string())?;
    Ok(p)
}

/// `--correlation`: a coefficient within 0..=1, refused by name otherwise.
pub fn check_correlation(r: f64) -> Result<f64, String> {
    if (0.0..=1.0).contains(&r) {
        Ok(r)
    } else {
        Err(format!(
            "{r}: must be within 0..=1 (0: independent rails, 1: identical)"
        ))
    }
}
