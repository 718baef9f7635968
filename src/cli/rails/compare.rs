//! `compare-rails`: every case over the speed grid, side by side.

use std::path::Path;
use std::time::Instant;

use anyhow::{Result, bail};
use serde::{Deserialize, Serialize};

use collector_hil::config::Config;
use collector_hil::model::rail::LANES;
use collector_hil::offline::converge::{check_compare, check_speeds};
use collector_hil::offline::rail_setup;
use collector_hil::offline::rails::{RailPoint, compare, compare_summary, write_compare_csv};
use collector_hil::report::plot::panels;
use collector_hil::units::to_mph;

use super::args::CompareRailsArgs;
use super::charts::{band_shading, compare_charts};
use super::common::{bar, cases, describe, write_csv_file};
use crate::cli::args::{check_out_dir, write_text};
use crate::cli::shard;
use crate::cli::sweep_out::CheckText;

/// What the files of `compare-rails` need beyond the points (a sharded run's plan).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ComparePlan {
    /// Title of the charts and the summary.
    pub title: String,
    /// Case names, in order.
    pub names: Vec<String>,
    /// Highest speed of the grid, m/s (the bands).
    pub to: f64,
    /// Lowest and highest speed run, m/s (the band when the rails have none).
    pub speeds: (f64, f64),
}

/// A `compare-rails` part's data.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CompareData {
    /// Every case at the shard's speeds, by case then speed.
    pub points: Vec<RailPoint>,
    /// The convergence check (first shard only).
    pub check: Option<CheckText>,
}

/// `compare-rails`.
pub fn compare_rails(mut args: CompareRailsArgs) -> Result<()> {
    let shard = shard::resolve(&args.shard)?;
    let output = std::mem::take(&mut args.output);
    args.shard = Default::default();
    let arguments = shard::arguments(&args);
    let cfg = args.config.load()?;
    let all_speeds = args.grid.speeds(rail_setup::COMPARE_STEP)?;
    let cases = cases(&cfg, &args.window, &args.cases)?;
    check_out_dir(&output)?;
    let plan = ComparePlan {
        title: format!(
            "Rail comparison, {} ({}), {:.0}–{:.0} mph, {} s per run",
            cfg.source.display(),
            describe(&cases),
            to_mph(all_speeds[0]),
            to_mph(all_speeds[all_speeds.len() - 1]),
            args.grid.duration.si()
        ),
        names: cases.iter().map(|c| c.name.clone()).collect(),
        to: args.grid.to.si(),
        speeds: (all_speeds[0], all_speeds[all_speeds.len() - 1]),
    };
    let range = match shard {
        Some(s) => s.block_range(all_speeds.len(), LANES),
        None => 0..all_speeds.len(),
    };
    let speeds = &all_speeds[range.clone()];
    let (duration, window) = (args.grid.duration.si(), args.grid.window.si());
    let run = |speeds: &[f64]| -> Result<Vec<RailPoint>> {
        if speeds.is_empty() {
            return Ok(Vec::new());
        }
        let pb = bar(cases.len() * speeds.len(), "compare-rails");
        let points = compare(
            &cfg.model,
            cfg.integration,
            &cases,
            speeds,
            duration,
            window,
            &|| pb.inc(1),
        )?;
        pb.finish_and_clear();
        Ok(points)
    };
    let started = Instant::now();
    let points = run(speeds)?;
    let secs = started.elapsed().as_secs_f64();
    // The check runs in the unsharded run and in the first shard, which runs the checked
    // speeds again for it (the same bits: a lane's result does not depend on its neighbours).
    let check = if shard.is_none_or(|s| s.index == 1) {
        let at = if shard.is_some() {
            run(&check_speeds(&all_speeds))?
        } else {
            points.clone()
        };
        let checked = cases
            .iter()
            .filter(|c| c.window.support == collector_hil::model::rail::SupportKind::Continuous)
            .count();
        let pb = bar(
            checked * check_speeds(&all_speeds).len(),
            "convergence check",
        );
        let check = check_compare(
            &cfg.model,
            cfg.integration,
            &cases,
            &at,
            &all_speeds,
            duration,
            window,
            &|| pb.inc(1),
        )?;
        pb.finish_and_clear();
        Some(CheckText {
            summary: check.summary(),
            exceeds: check.exceeds_bound(),
        })
    } else {
        None
    };
    let check_secs = started.elapsed().as_secs_f64() - secs;
    if let Some(p) = points
        .iter()
        .find(|p| !(p.rail_midspan_osc.is_finite() && p.collector_osc.is_finite()))
    {
        bail!(
            "case {} went non-finite at {:.1} mph: the inputs are outside the model's range; nothing written",
            p.case,
            to_mph(p.speed)
        );
    }
    eprintln!(
        "compare-rails: {} cases × {} speeds × {} s in {:.1} s wall, convergence check {:.1} s",
        cases.len(),
        speeds.len(),
        args.grid.duration.si(),
        secs,
        check_secs
    );
    if let Some(shard) = shard {
        let job = shard::Job {
            command: "compare-rails",
            arguments,
            cfg: &cfg,
            shard,
            units: all_speeds.len(),
            range,
        };
        return shard::write_part(&output, &job, &plan, &CompareData { points, check });
    }
    let check = check.expect("the unsharded run checks");
    write_compare(&cfg, &output, &plan, &points, &check)
}

/// Write `compare.csv`, `compare.svg` and `summary.txt` (and print the summary).
pub fn write_compare(
    cfg: &Config,
    out: &Path,
    plan: &ComparePlan,
    points: &[RailPoint],
    check: &CheckText,
) -> Result<()> {
    let (shade, rail_band) = band_shading(cfg, plan.to);
    write_csv_file(&out.join("compare.csv"), |w| write_compare_csv(w, points))?;
    let title = &plan.title;
    write_text(
        &out.join("compare.svg"),
        &panels(title, &compare_charts(points, &plan.names, &shade), 2),
    )?;
    let band = if rail_band.0.is_finite() {
        (
            rail_band.0 * collector_hil::units::MPH,
            rail_band.1 * collector_hil::units::MPH,
        )
    } else {
        plan.speeds
    };
    let mut summary = format!(
        "{title}\nrail band (eq 28b) {:.1}–{:.1} mph; ×: in-band rail amplitude over the report model's\n\n",
        to_mph(band.0),
        to_mph(band.1)
    );
    summary += &compare_summary(points, band);
    summary += "\n";
    summary += &check.summary;
    write_text(&out.join("summary.txt"), &summary)?;
    print!("{summary}");
    if check.exceeds {
        eprintln!(
            "warning: compare-rails: the convergence check differs by more than the bound (summary.txt)"
        );
    }
    println!(
        "wrote {}/compare.csv, compare.svg, summary.txt",
        out.display()
    );
    Ok(())
}
