//! `monte-carlo`: the cases over seeded random track, percentiles per speed.

use std::path::Path;
use std::time::Instant;

use anyhow::{Result, bail};
use serde::{Deserialize, Serialize};

use collector_hil::config::Config;
use collector_hil::model::rail::LANES;

use collector_hil::model::rail::IrregularitySpec;
use collector_hil::model::rail::irregularity::{Band, Psd};
use collector_hil::offline::rail_setup;
use collector_hil::offline::rails::{MonteCarloPoint, monte_carlo, write_monte_carlo_csv};
use collector_hil::offline::settling::Settling;
use collector_hil::report::plot::panels;
use collector_hil::units::to_mph;

use super::args::MonteCarloArgs;
use super::charts::{band_shading, mc_charts};
use super::common::{bar, cases, describe, write_csv_file};
use crate::cli::args::{check_out_dir, write_text};
use crate::cli::shard;

/// `monte-carlo`.
pub fn monte_carlo_cmd(mut args: MonteCarloArgs) -> Result<()> {
    let shard = shard::resolve(&args.shard)?;
    let output = std::mem::take(&mut args.output);
    args.shard = Default::default();
    let arguments = shard::arguments(&args);
    let cfg = args.config.load()?;
    let speeds = args.grid.speeds(rail_setup::MONTE_CARLO_STEP)?;
    let cases = cases(&cfg, &args.window, &args.cases)?;
    if !(1..=10_000).contains(&args.seeds) {
        bail!("--seeds {}: must be within 1..=10000", args.seeds);
    }
    let spec = IrregularitySpec {
        psd: args.psd,
        band: Band {
            min_wavelength: args.min_wavelength.si(),
            max_wavelength: args.max_wavelength.si(),
        },
        dx: args.dx.si(),
        support_sigma: args.support_sigma.si(),
        correlation: args.correlation,
    };
    // Check the spectrum, band and spacing before the long work (a two-sample profile).
    spec.profiles(cfg.model.span, 2.0 * spec.dx, args.seed)
        .map_err(|e| {
            anyhow::anyhow!(
                "--psd/--min-wavelength/--max-wavelength/--dx/--support-sigma/--correlation: {e}"
            )
        })?;
    check_out_dir(&output)?;
    // Said before the long work, and again in the summary: an undamped collector or a
    // short run gives statistics that depend on the duration.
    let settling = Settling::new(
        &cfg.model,
        &cases,
        args.grid.duration.si(),
        args.grid.window.si(),
    );
    if let Some(w) = settling.warning() {
        eprintln!("monte-carlo: {w}");
    }
    // By whole lane blocks of speeds, every seed of a speed in one shard: the
    // percentiles over the seeds are the unsharded run's.
    let all_speeds = speeds;
    let range = match shard {
        Some(s) => s.block_range(all_speeds.len(), LANES),
        None => 0..all_speeds.len(),
    };
    let speeds = &all_speeds[range.clone()];
    let runs = cases.len() * speeds.len() * args.seeds;
    let pb = bar(runs, "monte-carlo");
    let started = Instant::now();
    let points = if speeds.is_empty() {
        Vec::new()
    } else {
        monte_carlo(
            &cfg.model,
            cfg.integration,
            &cases,
            &spec,
            speeds,
            args.seeds,
            args.seed,
            args.grid.duration.si(),
            args.grid.window.si(),
            &|| pb.inc(1),
        )?
    };
    pb.finish_and_clear();
    let secs = started.elapsed().as_secs_f64();
    let names: Vec<String> = cases.iter().map(|c| c.name.clone()).collect();
    let psd_name = match args.psd {
        Psd::FraClass(c) => format!("FRA class {c}"),
        Psd::PowerLaw {
            a,
            omega0,
            exponent,
        } => format!("power law {a:e}·(Ω/{omega0})^−{exponent}"),
    };
    let title = format!(
        "Monte Carlo, {}: {} seeds per speed, {psd_name} {:.1}–{:.0} m{}, {}",
        cfg.source.display(),
        args.seeds,
        spec.band.min_wavelength,
        spec.band.max_wavelength,
        if spec.support_sigma > 0.0 {
            format!(", support σ {:.1} mm", spec.support_sigma * 1e3)
        } else {
            String::new()
        } + &if spec.correlation > 0.0 {
            format!(", rails correlated ρ = {}", spec.correlation)
        } else {
            String::new()
        },
        describe(&cases)
    );
    let plan = McPlan {
        title,
        names,
        to: args.grid.to.si(),
        settling: settling.summary(),
    };
    eprintln!(
        "monte-carlo: {} cases × {} speeds × {} seeds × {} s in {:.1} s wall",
        cases.len(),
        speeds.len(),
        args.seeds,
        args.grid.duration.si(),
        secs
    );
    if let Some(shard) = shard {
        let job = shard::Job {
            command: "monte-carlo",
            arguments,
            cfg: &cfg,
            shard,
            units: all_speeds.len(),
            range,
        };
        return shard::write_part(&output, &job, &plan, &points);
    }
    write_mc(&cfg, &output, &plan, &points)
}

/// What the files of `monte-carlo` need beyond the points (a sharded run's plan).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct McPlan {
    /// Title of the chart and the summary.
    pub title: String,
    /// Case names, in order.
    pub names: Vec<String>,
    /// Highest speed of the grid, m/s (the bands).
    pub to: f64,
    /// The summary's settling lines (`Settling::summary`); empty in a part written
    /// before they existed.
    #[serde(default)]
    pub settling: String,
}

/// Write `monte-carlo.csv`, `monte-carlo.svg` and `summary.txt` (and print the summary).
pub fn write_mc(cfg: &Config, out: &Path, plan: &McPlan, points: &[MonteCarloPoint]) -> Result<()> {
    let (title, names) = (&plan.title, &plan.names);
    let (shade, _) = band_shading(cfg, plan.to);
    write_csv_file(&out.join("monte-carlo.csv"), |w| {
        write_monte_carlo_csv(w, points)
    })?;
    write_text(
        &out.join("monte-carlo.svg"),
        &panels(title, &mc_charts(points, names, &shade), 1),
    )?;
    let mut summary = format!(
        "{title}\n\n{:<15} {:>28} {:>28} {:>30}\n",
        "case",
        "largest median σ (N) @ mph",
        "largest p90 σ (N) @ mph",
        "max contact lost, either brush"
    );
    for n in names {
        let of: Vec<&MonteCarloPoint> = points.iter().filter(|p| &p.case == n).collect();
        let peak = |f: &dyn Fn(&MonteCarloPoint) -> f64| {
            of.iter()
                .map(|p| (f(p), to_mph(p.speed)))
                .fold(
                    (f64::NEG_INFINITY, 0.0),
                    |a, b| if b.0 > a.0 { b } else { a },
                )
        };
        let med = peak(&|p| p.std_n.median);
        let p90 = peak(&|p| p.std_n.p90);
        let lost = peak(&|p| p.contact_lost_either_percent.max);
        summary += &format!(
            "{:<15} {:>18.2} @{:>6.1} {:>18.2} @{:>6.1} {:>21.3} % @{:>5.1}\n",
            n, med.0, med.1, p90.0, p90.1, lost.0, lost.1
        );
    }
    if !plan.settling.is_empty() {
        summary += &format!("\n{}", plan.settling);
    }
    write_text(&out.join("summary.txt"), &summary)?;
    print!("{summary}");
    println!(
        "wrote {}/monte-carlo.csv, monte-carlo.svg, summary.txt",
        out.display()
    );
    Ok(())
}
