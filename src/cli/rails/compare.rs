//! `compare-rails`: every case over the speed grid, side by side.

use std::time::Instant;

use anyhow::{Result, bail};

use collector_hil::offline::converge::{check_compare, check_speeds};
use collector_hil::offline::rail_setup;
use collector_hil::offline::rails::{compare, compare_summary, write_compare_csv};
use collector_hil::report::plot::panels;
use collector_hil::units::to_mph;

use super::args::CompareRailsArgs;
use super::charts::{band_shading, compare_charts};
use super::common::{bar, cases, describe, write_csv_file};
use crate::cli::args::{check_out_dir, write_text};

/// `compare-rails`.
pub fn compare_rails(args: CompareRailsArgs) -> Result<()> {
    let cfg = args.config.load()?;
    let speeds = args.grid.speeds(rail_setup::COMPARE_STEP)?;
    let cases = cases(&cfg, &args.window, &args.cases)?;
    check_out_dir(&args.output)?;
    let runs = cases.len() * speeds.len();
    let pb = bar(runs, "compare-rails");
    let started = Instant::now();
    let points = compare(
        &cfg.model,
        cfg.integration,
        &cases,
        &speeds,
        args.grid.duration.si(),
        args.grid.window.si(),
        &|| pb.inc(1),
    )?;
    pb.finish_and_clear();
    let secs = started.elapsed().as_secs_f64();
    let checked = cases
        .iter()
        .filter(|c| c.window.support == collector_hil::model::rail::SupportKind::Continuous)
        .count();
    let pb = bar(checked * check_speeds(&speeds).len(), "convergence check");
    let check = check_compare(
        &cfg.model,
        cfg.integration,
        &cases,
        &points,
        &speeds,
        args.grid.duration.si(),
        args.grid.window.si(),
        &|| pb.inc(1),
    )?;
    pb.finish_and_clear();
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
    let names: Vec<String> = cases.iter().map(|c| c.name.clone()).collect();
    let (shade, rail_band) = band_shading(&cfg, args.grid.to.si());
    let out = &args.output;
    write_csv_file(&out.join("compare.csv"), |w| write_compare_csv(w, &points))?;
    let title = format!(
        "Rail comparison, {} ({}), {:.0}–{:.0} mph, {} s per run",
        cfg.source.display(),
        describe(&cases),
        to_mph(speeds[0]),
        to_mph(speeds[speeds.len() - 1]),
        args.grid.duration.si()
    );
    write_text(
        &out.join("compare.svg"),
        &panels(&title, &compare_charts(&points, &names, &shade), 2),
    )?;
    let band = if rail_band.0.is_finite() {
        (
            rail_band.0 * collector_hil::units::MPH,
            rail_band.1 * collector_hil::units::MPH,
        )
    } else {
        (speeds[0], speeds[speeds.len() - 1])
    };
    let mut summary = format!(
        "{title}\nrail band (eq 28b) {:.1}–{:.1} mph; ×: in-band rail amplitude over the report model's\n\n",
        to_mph(band.0),
        to_mph(band.1)
    );
    summary += &compare_summary(&points, band);
    summary += "\n";
    summary += &check.summary();
    write_text(&out.join("summary.txt"), &summary)?;
    print!("{summary}");
    if check.exceeds_bound() {
        eprintln!(
            "warning: compare-rails: the convergence check differs by more than the bound (summary.txt)"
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
    println!(
        "wrote {}/compare.csv, compare.svg, summary.txt",
        out.display()
    );
    Ok(())
}
