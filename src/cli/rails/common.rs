//! Shared by both commands: the cases from the flags, their summary, progress, CSV files.

use std::path::Path;

use anyhow::{Context, Result, bail};
use indicatif::{ProgressBar, ProgressStyle};

use collector_hil::config::Config;
use collector_hil::model::rail::{
    CONTINUOUS_SPANS_AHEAD, CONTINUOUS_SPANS_BEHIND, REAR_MARGIN_SPANS, SupportKind,
};
use collector_hil::offline::rails::{RailCase, standard_cases};
use collector_hil::report::output::write_atomically;
use collector_hil::units::Length;

use super::args::{CaseArg, WindowArgs};

/// Default spacing of the two-collector cases, spans (the documented main run).
const DEFAULT_SPACING_SPANS: f64 = 2.5;

/// The cases named on the command line, built from the window flags and the config.
pub(super) fn cases(cfg: &Config, w: &WindowArgs, wanted: &[CaseArg]) -> Result<Vec<RailCase>> {
    let from_cfg = cfg.rail_model.as_ref().map(|s| &s.window);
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
        .unwrap_or(8.max(cfg.model.modes));
    let joint = w.joint_every.or(from_cfg.and_then(|c| c.joint_every));
    let spacing = w
        .spacing
        .map(Length::si)
        .or(from_cfg.and_then(|c| c.second_collector))
        .unwrap_or(DEFAULT_SPACING_SPANS * cfg.model.span);
    let two = wanted
        .iter()
        .any(|c| matches!(c, CaseArg::Simple2c | CaseArg::Continuous2c));
    if two && !(spacing > 0.0 && spacing <= behind as f64 * cfg.model.span) {
        bail!(
            "--spacing {spacing:.3} m: the second collector must be behind the first and stay in the window: \
             0 < spacing ≤ --behind × span = {} × {:.3} m = {:.3} m (raise --behind or lower --spacing)",
            behind,
            cfg.model.span,
            behind as f64 * cfg.model.span
        );
    }
    let margin = REAR_MARGIN_SPANS;
    let near = behind.saturating_sub(margin) as f64 * cfg.model.span;
    if wanted.contains(&CaseArg::Continuous2c) && spacing > near {
        bail!(
            "--spacing {spacing:.3} m with --behind {behind}: on continuous rail the second collector \
             must stay at least {margin} spans from the window's clamped rear end (closer, its brush \
             force is more than 3 % off a long beam): at most (--behind − {margin}) × span = {near:.3} m \
             (raise --behind to at least {} or lower --spacing)",
            (spacing / cfg.model.span).ceil() as usize + margin
        );
    }
    let all = standard_cases(behind, ahead, elements, joint, spacing);
    let mut out = Vec::new();
    for c in wanted {
        if let Some(case) = all.iter().find(|k| k.name == c.name())
            && !out.iter().any(|o: &RailCase| o.name == case.name)
        {
            out.push(case.clone());
        }
    }
    for c in &out {
        c.window.validate(&cfg.model).map_err(|e| {
            anyhow::anyhow!(
                "case {} (--behind, --ahead, --elements-per-span): {e}",
                c.name
            )
        })?;
    }
    Ok(out)
}

pub(super) fn describe(cases: &[RailCase]) -> String {
    let w = cases
        .iter()
        .find(|c| c.window.spans() > 1)
        .map(|c| &c.window);
    match w {
        None => "one span".into(),
        Some(w) => {
            let mut s = format!(
                "window {} behind + 1 + {} ahead",
                w.spans_behind, w.spans_ahead
            );
            if cases
                .iter()
                .any(|c| c.window.support == SupportKind::Continuous)
            {
                s += &format!(", {} elements/span", w.elements_per_span);
                s += &match cases.iter().find_map(|c| c.window.joint_every) {
                    Some(k) => format!(", joint every {k}"),
                    None => ", welded".into(),
                };
            }
            if let Some(d) = cases.iter().find_map(|c| c.window.second_collector) {
                s += &format!(", 2nd collector {d:.2} m behind");
            }
            s
        }
    }
}

pub(super) fn bar(len: usize, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(len as u64);
    pb.set_style(
        ProgressStyle::with_template(
            "{msg} [{bar:40}] {pos}/{len} runs, {elapsed} elapsed, ETA {eta}",
        )
        .expect("static template")
        .progress_chars("=> "),
    );
    pb.set_message(what.to_string());
    pb
}

pub(super) fn write_csv_file(
    path: &Path,
    f: impl FnOnce(&mut dyn std::io::Write) -> std::io::Result<()>,
) -> Result<()> {
    write_atomically(path, |w| f(w)).with_context(|| format!("writing {}", path.display()))
}
