//! Shared by both commands: the cases from the flags, their summary, progress, CSV files.

use std::path::Path;

use anyhow::{Context, Result};
use indicatif::{ProgressBar, ProgressStyle};

use collector_hil::config::Config;
use collector_hil::model::rail::SupportKind;
use collector_hil::offline::rail_setup::{self, WindowOptions};
use collector_hil::offline::rails::RailCase;
use collector_hil::report::output::write_atomically;
use collector_hil::units::Length;

use super::args::{CaseArg, WindowArgs};

/// The cases named on the command line, built from the window flags and the config
/// (the library's `rail_setup::cases`, shared with the Python package).
pub(super) fn cases(cfg: &Config, w: &WindowArgs, wanted: &[CaseArg]) -> Result<Vec<RailCase>> {
    let opts = WindowOptions {
        behind: w.behind,
        ahead: w.ahead,
        elements_per_span: w.elements_per_span,
        joint_every: w.joint_every,
        spacing: w.spacing.map(Length::si),
    };
    let names: Vec<&str> = wanted.iter().map(|c| c.name()).collect();
    Ok(rail_setup::cases(
        &cfg.model,
        cfg.rail_model.as_ref().map(|s| &s.window),
        &opts,
        &names,
    )?)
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
