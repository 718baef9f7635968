//! Acceptance criteria: which quantity, over which window, compared how with which limit.
//! Definitions and units are in docs/scenarios.md; the measurements are in [`super::judge`].

use serde::Serialize;

use super::{Ctx, ScenarioError};
use crate::units::Kind;

/// A measured quantity a criterion limits.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Quantity {
    /// Largest |collector displacement| in the window, m.
    CollectorDisplacementMax,
    /// Half the peak-to-peak collector displacement in the window, m.
    OscillationAmplitude,
    /// Mean brush contact force, N.
    BrushForceMean,
    /// Standard deviation (population) of the brush contact force, N.
    BrushForceStd,
    /// Largest brush contact force, N.
    BrushForceMax,
    /// Smallest brush contact force, N.
    BrushForceMin,
    /// Mean − 3σ of the brush contact force (EN 50317 style), N.
    BrushForceMeanMinus3Sigma,
    /// Share of ticks with contact lost, %.
    ContactLostPercent,
    /// Longest run of consecutive ticks with contact lost, s.
    LongestContactLoss,
    /// Contact losses: runs of consecutive ticks with contact lost (one still under way at
    /// the window's start counts), count.
    ContactLosses,
    /// Time the plant ran passive because commands were stale (watchdog), s.
    StaleCommandTime,
    /// Watchdog fallbacks to passive, count.
    WatchdogFallbacks,
    /// Rejected damper commands (length, counter, range, not finite), count.
    RejectedCommands,
    /// Missed loop deadlines, count.
    Overruns,
}

/// What the limit's number means: its kind and the unit verdicts show.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Measure {
    /// A quantity with a unit (parsed with [`crate::units`]); shown in `unit` with `scale` SI per unit.
    Unit {
        /// Dimension.
        kind: Kind,
        /// Display unit.
        unit: &'static str,
        /// SI value of one display unit.
        scale: f64,
    },
    /// Percent (a bare number or `"N %"`).
    Percent,
    /// An event count (a bare integer).
    Count,
}

impl Quantity {
    /// Every quantity, in documentation order.
    pub const ALL: [Quantity; 14] = [
        Quantity::CollectorDisplacementMax,
        Quantity::OscillationAmplitude,
        Quantity::BrushForceMean,
        Quantity::BrushForceStd,
        Quantity::BrushForceMax,
        Quantity::BrushForceMin,
        Quantity::BrushForceMeanMinus3Sigma,
        Quantity::ContactLostPercent,
        Quantity::LongestContactLoss,
        Quantity::ContactLosses,
        Quantity::StaleCommandTime,
        Quantity::WatchdogFallbacks,
        Quantity::RejectedCommands,
        Quantity::Overruns,
    ];

    /// The name written in scenario files.
    pub fn key(self) -> &'static str {
        match self {
            Quantity::CollectorDisplacementMax => "collector_displacement_max",
            Quantity::OscillationAmplitude => "oscillation_amplitude",
            Quantity::BrushForceMean => "brush_force_mean",
            Quantity::BrushForceStd => "brush_force_std",
            Quantity::BrushForceMax => "brush_force_max",
            Quantity::BrushForceMin => "brush_force_min",
            Quantity::BrushForceMeanMinus3Sigma => "brush_force_mean_minus_3sigma",
            Quantity::ContactLostPercent => "contact_lost_percent",
            Quantity::LongestContactLoss => "longest_contact_loss",
            Quantity::ContactLosses => "contact_losses",
            Quantity::StaleCommandTime => "stale_command_time",
            Quantity::WatchdogFallbacks => "watchdog_fallbacks",
            Quantity::RejectedCommands => "rejected_commands",
            Quantity::Overruns => "overruns",
        }
    }

    /// How its limit is written and shown.
    pub fn measure(self) -> Measure {
        let length = Measure::Unit {
            kind: Kind::Length,
            unit: "mm",
            scale: 1e-3,
        };
        let force = Measure::Unit {
            kind: Kind::Force,
            unit: "N",
            scale: 1.0,
        };
        let time = Measure::Unit {
            kind: Kind::Time,
            unit: "s",
            scale: 1.0,
        };
        match self {
            Quantity::CollectorDisplacementMax | Quantity::OscillationAmplitude => length,
            Quantity::BrushForceMean
            | Quantity::BrushForceStd
            | Quantity::BrushForceMax
            | Quantity::BrushForceMin
            | Quantity::BrushForceMeanMinus3Sigma => force,
            Quantity::ContactLostPercent => Measure::Percent,
            Quantity::LongestContactLoss | Quantity::StaleCommandTime => time,
            Quantity::WatchdogFallbacks
            | Quantity::RejectedCommands
            | Quantity::Overruns
            | Quantity::ContactLosses => Measure::Count,
        }
    }

    /// Brush force statistics need a brush; contact-loss quantities may take one.
    fn brush_use(self) -> BrushUse {
        match self {
            Quantity::BrushForceMean
            | Quantity::BrushForceStd
            | Quantity::BrushForceMax
            | Quantity::BrushForceMin
            | Quantity::BrushForceMeanMinus3Sigma => BrushUse::PerBrush,
            Quantity::ContactLostPercent
            | Quantity::LongestContactLoss
            | Quantity::ContactLosses => BrushUse::Optional,
            _ => BrushUse::None,
        }
    }

    /// The display unit ("" for counts).
    pub fn unit(self) -> &'static str {
        match self.measure() {
            Measure::Unit { unit, .. } => unit,
            Measure::Percent => "%",
            Measure::Count => "",
        }
    }

    /// SI value → display unit.
    pub fn to_display(self, si: f64) -> f64 {
        match self.measure() {
            Measure::Unit { scale, .. } => si / scale,
            _ => si,
        }
    }
}

enum BrushUse {
    PerBrush,
    Optional,
    None,
}

/// Which brush a criterion looks at.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Brush {
    /// The upper brush.
    Upper,
    /// The lower brush.
    Lower,
    /// Either brush (contact lost at one or the other).
    Either,
}

impl Brush {
    /// As written.
    pub fn key(self) -> &'static str {
        match self {
            Brush::Upper => "upper",
            Brush::Lower => "lower",
            Brush::Either => "either",
        }
    }
}

/// How the measured value must compare with the limit to pass.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
pub enum Compare {
    /// measured ≤ limit
    #[serde(rename = "<=")]
    AtMost,
    /// measured < limit
    #[serde(rename = "<")]
    Below,
    /// measured ≥ limit
    #[serde(rename = ">=")]
    AtLeast,
    /// measured > limit
    #[serde(rename = ">")]
    Above,
}

impl Compare {
    /// As written.
    pub fn symbol(self) -> &'static str {
        match self {
            Compare::AtMost => "<=",
            Compare::Below => "<",
            Compare::AtLeast => ">=",
            Compare::Above => ">",
        }
    }

    /// Does `measured` pass against `limit`? NaN never passes.
    pub fn holds(self, measured: f64, limit: f64) -> bool {
        match self {
            Compare::AtMost => measured <= limit,
            Compare::Below => measured < limit,
            Compare::AtLeast => measured >= limit,
            Compare::Above => measured > limit,
        }
    }
}

/// One acceptance criterion (one verdict row).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Criterion {
    /// Index of its `[[criterion]]` table in the file.
    pub index: usize,
    /// Row name: the `name` given, or quantity, brush and window.
    pub name: String,
    /// What is measured.
    pub quantity: Quantity,
    /// Which brush, for brush quantities.
    pub brush: Option<Brush>,
    /// Window start, s of plant time (`None`: from the start).
    pub from: Option<f64>,
    /// Window end, s (`None`: to the end).
    pub to: Option<f64>,
    /// Comparison that passes.
    pub compare: Compare,
    /// Limit, SI (percent, count as themselves).
    pub limit: f64,
    /// The limit as written.
    pub limit_text: String,
}

impl Criterion {
    /// `"<= 5 mm"` with the limit in the display unit.
    pub fn describe_limit(&self) -> String {
        let u = self.quantity.unit();
        let v = self.quantity.to_display(self.limit);
        if u.is_empty() {
            format!("{} {}", self.compare.symbol(), fmt_num(v))
        } else {
            format!("{} {} {u}", self.compare.symbol(), fmt_num(v))
        }
    }

    /// `"5–20 s"` or `"whole run"`.
    pub fn describe_window(&self) -> String {
        match (self.from, self.to) {
            (None, None) => "whole run".into(),
            (f, t) => format!(
                "{}–{} s",
                fmt_num(f.unwrap_or(0.0)),
                t.map(fmt_num).unwrap_or_else(|| "end".into())
            ),
        }
    }
}

/// A number with up to 4 significant decimals, no trailing zeros.
pub fn fmt_num(v: f64) -> String {
    if !v.is_finite() {
        return format!("{v}");
    }
    if v != 0.0 && (v.abs() >= 1e6 || v.abs() < 1e-3) {
        return format!("{v:.4e}");
    }
    let s = format!("{v:.4}");
    let s = s.trim_end_matches('0').trim_end_matches('.');
    if s == "-0" { "0".into() } else { s.into() }
}

const KEYS: [&str; 8] = [
    "quantity", "name", "brush", "from", "to", "compare", "limit", "window",
];

/// One `[[criterion]]` table → one criterion, or two for a brush quantity without `brush`.
pub(crate) fn parse(
    ctx: &Ctx,
    i: usize,
    t: &toml::Table,
    duration: f64,
) -> Result<Vec<Criterion>, ScenarioError> {
    let key = |k: &str| format!("criterion[{i}].{k}");
    if let Some(extra) = t.keys().find(|k| !KEYS.contains(&k.as_str())) {
        return Err(ctx.err(
            &key(extra),
            &t[extra],
            format!("unknown key: a criterion has {}", KEYS.join(", ")),
        ));
    }
    let text = |k: &str| -> Result<Option<&str>, ScenarioError> {
        match t.get(k) {
            None => Ok(None),
            Some(toml::Value::String(s)) => Ok(Some(s.as_str())),
            Some(v) => Err(ctx.err(&key(k), v, "expected a string")),
        }
    };
    let qname = text("quantity")?.ok_or_else(|| {
        ctx.err(
            &key("quantity"),
            "",
            format!(
                "missing: one of {}",
                Quantity::ALL.map(|q| q.key()).join(", ")
            ),
        )
    })?;
    let quantity = Quantity::ALL
        .into_iter()
        .find(|q| q.key() == qname)
        .ok_or_else(|| {
            ctx.err(
                &key("quantity"),
                format!("\"{qname}\""),
                format!(
                    "unknown quantity: expected one of {}",
                    Quantity::ALL.map(|q| q.key()).join(", ")
                ),
            )
        })?;
    let compare = match text("compare")?.unwrap_or("<=") {
        "<=" => Compare::AtMost,
        "<" => Compare::Below,
        ">=" => Compare::AtLeast,
        ">" => Compare::Above,
        other => {
            return Err(ctx.err(
                &key("compare"),
                format!("\"{other}\""),
                "expected \"<=\", \"<\", \">=\" or \">\"",
            ));
        }
    };
    let limit_raw = t.get("limit").ok_or_else(|| {
        ctx.err(
            &key("limit"),
            "",
            format!("missing: give the limit{}", unit_hint(quantity)),
        )
    })?;
    let limit = match quantity.measure() {
        Measure::Unit { kind, .. } => ctx.quantity(&key("limit"), limit_raw, kind)?,
        Measure::Percent => match limit_raw {
            toml::Value::Integer(n) => *n as f64,
            toml::Value::Float(x) => *x,
            toml::Value::String(s) => s
                .trim()
                .strip_suffix('%')
                .and_then(|n| n.trim().parse::<f64>().ok())
                .ok_or_else(|| {
                    ctx.err(
                        &key("limit"),
                        limit_raw,
                        "expected a percentage like \"1 %\" or 1.0",
                    )
                })?,
            v => return Err(ctx.err(&key("limit"), v, "expected a percentage like \"1 %\"")),
        },
        Measure::Count => match limit_raw {
            toml::Value::Integer(n) if *n >= 0 => *n as f64,
            v => {
                return Err(ctx.err(
                    &key("limit"),
                    v,
                    "expected a count: a non-negative integer such as 0",
                ));
            }
        },
    };
    if !limit.is_finite() {
        return Err(ctx.err(&key("limit"), limit_raw, "not a finite number"));
    }
    if matches!(quantity.measure(), Measure::Percent) && !(0.0..=100.0).contains(&limit) {
        return Err(ctx.err(&key("limit"), limit_raw, "must be within 0..=100 %"));
    }

    // Window: `from` / `to`, or `window = ["5 s", "20 s"]`.
    let mut from_raw = t.get("from").cloned();
    let mut to_raw = t.get("to").cloned();
    if let Some(w) = t.get("window") {
        if from_raw.is_some() || to_raw.is_some() {
            return Err(ctx.err(
                &key("window"),
                w,
                "give either `window` or `from`/`to`, not both",
            ));
        }
        match w.as_array().map(|a| a.as_slice()) {
            Some([a, b]) => {
                from_raw = Some(a.clone());
                to_raw = Some(b.clone());
            }
            _ => {
                return Err(ctx.err(
                    &key("window"),
                    w,
                    "expected [\"FROM\", \"TO\"], e.g. [\"5 s\", \"20 s\"]",
                ));
            }
        }
    }
    let from = from_raw
        .as_ref()
        .map(|v| ctx.quantity(&key("from"), v, Kind::Time))
        .transpose()?;
    let to = to_raw
        .as_ref()
        .map(|v| ctx.quantity(&key("to"), v, Kind::Time))
        .transpose()?;
    if let Some(f) = from
        && !(0.0..duration).contains(&f)
    {
        return Err(ctx.err(
            &key("from"),
            from_raw.as_ref().unwrap(),
            format!("must be within 0 s ..< duration ({} s)", fmt_num(duration)),
        ));
    }
    if let Some(tv) = to {
        if tv <= from.unwrap_or(0.0) {
            return Err(ctx.err(
                &key("to"),
                to_raw.as_ref().unwrap(),
                "must be after `from` (and after 0 s)",
            ));
        }
        if tv > duration + 1e-9 {
            return Err(ctx.err(
                &key("to"),
                to_raw.as_ref().unwrap(),
                format!("is past the scenario's duration ({} s)", fmt_num(duration)),
            ));
        }
    }

    let brush = match text("brush")? {
        None => None,
        Some("upper") => Some(Brush::Upper),
        Some("lower") => Some(Brush::Lower),
        Some("either") => Some(Brush::Either),
        Some("each") => None,
        Some(other) => {
            return Err(ctx.err(
                &key("brush"),
                format!("\"{other}\""),
                "expected \"upper\", \"lower\", \"each\" or (contact loss only) \"either\"",
            ));
        }
    };
    let brushes: Vec<Option<Brush>> = match (quantity.brush_use(), brush) {
        (BrushUse::PerBrush, None) => vec![Some(Brush::Upper), Some(Brush::Lower)],
        (BrushUse::PerBrush, Some(Brush::Either)) => {
            return Err(ctx.err(
                &key("brush"),
                "\"either\"",
                "force statistics are per brush: \"upper\", \"lower\" or \"each\"",
            ));
        }
        (BrushUse::PerBrush, b) => vec![b],
        (BrushUse::Optional, None) => vec![Some(Brush::Either)],
        (BrushUse::Optional, b) => vec![b],
        (BrushUse::None, None) => vec![None],
        (BrushUse::None, Some(b)) => {
            return Err(ctx.err(
                &key("brush"),
                format!("\"{}\"", b.key()),
                format!("`{}` is not a brush quantity", quantity.key()),
            ));
        }
    };
    let given_name = text("name")?.map(str::to_string);
    Ok(brushes
        .into_iter()
        .map(|b| {
            let mut c = Criterion {
                index: i,
                name: String::new(),
                quantity,
                brush: b,
                from,
                to,
                compare,
                limit,
                limit_text: limit_raw.to_string(),
            };
            let auto = match b {
                Some(b) if b != Brush::Either || given_name.is_none() => {
                    format!("{} [{}]", quantity.key(), b.key())
                }
                _ => quantity.key().to_string(),
            };
            c.name = match (&given_name, b) {
                (Some(n), Some(b)) if quantity.brush_use_is_per_brush() => {
                    format!("{n} [{}]", b.key())
                }
                (Some(n), _) => n.clone(),
                (None, _) if c.from.is_some() || c.to.is_some() => {
                    format!("{auto} {}", c.describe_window())
                }
                (None, _) => auto,
            };
            c
        })
        .collect())
}

impl Quantity {
    fn brush_use_is_per_brush(self) -> bool {
        matches!(self.brush_use(), BrushUse::PerBrush)
    }
}

fn unit_hint(q: Quantity) -> String {
    match q.measure() {
        Measure::Unit { kind, .. } => format!(" as {}", kind.describe()),
        Measure::Percent => " as a percentage, e.g. \"1 %\"".into(),
        Measure::Count => " as a count, e.g. 0".into(),
    }
}
