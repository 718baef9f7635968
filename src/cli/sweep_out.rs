//! One sweep: its runs (the whole grid, or a shard's speeds), the window model's
//! convergence check, and the files `sweep` writes (CSV, SVG), shared with `study`,
//! `reproduce` and `merge`.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

use collector_hil::config::{Config, SweepParams};
use collector_hil::offline::window::SweepPoint;
use collector_hil::offline::{analysis, converge, sweep};
use collector_hil::report::output::write_atomically;
use collector_hil::report::plot;
use collector_hil::units::to_mph;

use super::args::{progress, write_text};

/// A convergence check's summary, as written (a sharded run carries it to `merge`).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CheckText {
    /// [`converge::ConvergenceCheck::summary`].
    pub summary: String,
    /// [`converge::ConvergenceCheck::exceeds_bound`].
    pub exceeds: bool,
}

/// The config's window model for an offline run, refusing heave from the bus (there is
/// no bus offline).
pub fn offline_rail(cfg: &Config) -> Result<Option<&collector_hil::model::rail::RailSetup>> {
    match &cfg.rail_model {
        Some(r) if r.heave_from_bus => anyhow::bail!(
            "{}: rail_model.heave_from_bus = true: heave from VehicleMotion frames needs the \
             real-time loop (run/test); offline, give rail_model.heave_profile",
            cfg.source.display()
        ),
        r => Ok(r.as_ref()),
    }
}

/// Run one sweep with a progress bar; write CSV and SVG under `dir` with file stem `stem`.
pub fn run_sweep(
    cfg: &Config,
    grid: &SweepParams,
    dir: &Path,
    stem: &str,
    title: &str,
    si: bool,
) -> Result<Vec<SweepPoint>> {
    let speeds = grid.speeds();
    let points = compute(cfg, grid, &speeds, stem)?;
    let check = convergence(cfg, grid, &points, &speeds)?;
    write(cfg, grid.to, dir, stem, title, si, &points, check.as_ref())?;
    Ok(points)
}

/// The sweep's runs at `speeds` (all of the grid's, or a shard's), with a progress bar;
/// refused when any went non-finite.
pub fn compute(
    cfg: &Config,
    grid: &SweepParams,
    speeds: &[f64],
    stem: &str,
) -> Result<Vec<SweepPoint>> {
    if speeds.is_empty() {
        return Ok(Vec::new());
    }
    let pb = progress(speeds.len(), stem);
    let started = Instant::now();
    let points = match offline_rail(cfg)? {
        None => sweep::sweep(
            &cfg.model,
            cfg.integration,
            speeds,
            grid.duration,
            grid.window,
            &|| pb.inc(1),
        ),
        Some(setup) => sweep::sweep_window(
            &cfg.model,
            cfg.integration,
            setup,
            speeds,
            grid.duration,
            grid.window,
            &|| pb.inc(1),
        )
        .with_context(|| format!("[rail_model] in {}", cfg.source.display()))?,
    };
    pb.finish_and_clear();
    if let Some(p) = points.iter().find(|p| {
        ![
            p.collector_osc,
            p.collector_dc,
            p.rail_midspan_osc[0],
            p.rail_midspan_osc[1],
        ]
        .iter()
        .all(|x| x.is_finite())
    }) {
        anyhow::bail!(
            "{stem}: the sweep went non-finite (NaN or infinity) at {:.2} mph — the inputs \
             are outside the model's range; nothing written",
            to_mph(p.speed)
        );
    }
    let steps = speeds.len() as f64 * (grid.duration / cfg.integration.dt).round();
    let secs = started.elapsed().as_secs_f64();
    eprintln!(
        "{stem}: {} speeds × {:.0} s in {:.3} s wall ({:.2e} steps/s, {:.0}× real time)",
        speeds.len(),
        grid.duration,
        secs,
        steps / secs,
        speeds.len() as f64 * grid.duration / secs
    );
    Ok(points)
}

/// The window model's convergence check over the grid `speeds` against `points` (which
/// hold at least the checked speeds), `None` for the report model.
pub fn convergence(
    cfg: &Config,
    grid: &SweepParams,
    points: &[SweepPoint],
    speeds: &[f64],
) -> Result<Option<CheckText>> {
    let Some(setup) = offline_rail(cfg)? else {
        return Ok(None);
    };
    let pb = progress(
        converge::sweep_check_runs(setup, speeds),
        "convergence check",
    );
    let check = converge::check_sweep(
        &cfg.model,
        cfg.integration,
        setup,
        points,
        speeds,
        grid.duration,
        grid.window,
        &|| pb.inc(1),
    )
    .with_context(|| format!("[rail_model] in {}", cfg.source.display()))?;
    pb.finish_and_clear();
    Ok(Some(CheckText {
        summary: check.summary(),
        exceeds: check.exceeds_bound(),
    }))
}

/// Write the sweep's files under `dir` with stem `stem`: the convergence check's text
/// (window model), CSV, and the three SVG charts.
#[allow(clippy::too_many_arguments)]
pub fn write(
    cfg: &Config,
    to: f64,
    dir: &Path,
    stem: &str,
    title: &str,
    si: bool,
    points: &[SweepPoint],
    check: Option<&CheckText>,
) -> Result<()> {
    if let Some(check) = check {
        let text = &check.summary;
        write_text(&dir.join(format!("{stem}-convergence.txt")), text)?;
        eprint!("{stem}: {text}");
        if check.exceeds {
            eprintln!(
                "warning: {stem}: the convergence check differs by more than the bound ({stem}-convergence.txt)"
            );
        }
    }
    let csv = dir.join(format!("{stem}.csv"));
    write_atomically(&csv, |w| sweep::write_sweep_csv(w, points, si))
        .with_context(|| format!("writing {}", csv.display()))?;
    let a = analysis::analyze(&cfg.model, to, to);
    // The eq 28a collector band and its 1/n (the order-n resonances, n = 2..6).
    let bands = || -> Vec<plot::ShadedBand> {
        a.bands
            .iter()
            .filter(|b| b.mode == "collector")
            .flat_map(|b| {
                (1..=6).map(move |n| plot::ShadedBand {
                    name: if n == 1 {
                        "eq 28a collector band and its 1/n".to_string()
                    } else {
                        format!("eq 28a band / {n}")
                    },
                    from: b.speed_mph.0 / n as f64,
                    to: b.speed_mph.1 / n as f64,
                })
            })
            .collect()
    };
    let to_in = collector_hil::units::INCH;
    let chart = plot::Chart {
        title: title.to_string(),
        x_label: "speed (mph)".into(),
        y_label: "oscillatory amplitude, half peak-to-peak (in)".into(),
        log_y: true,
        series: vec![
            plot::Series {
                name: "collector displacement".into(),
                points: points
                    .iter()
                    .map(|p| (to_mph(p.speed), p.collector_osc / to_in))
                    .collect(),
                markers: false,
            },
            plot::Series {
                name: "upper rail midspan".into(),
                points: points
                    .iter()
                    .map(|p| (to_mph(p.speed), p.rail_midspan_osc[0] / to_in))
                    .collect(),
                markers: false,
            },
        ],
        bands: bands(),
    };
    let svg = dir.join(format!("{stem}.svg"));
    write_text(&svg, &chart.to_svg())?;
    let dc_chart = plot::Chart {
        title: format!("{title}: dc offset"),
        x_label: "speed (mph)".into(),
        y_label: "dc offset over the window (in)".into(),
        log_y: false,
        series: vec![
            plot::Series {
                name: "collector displacement".into(),
                points: points
                    .iter()
                    .map(|p| (to_mph(p.speed), p.collector_dc / to_in))
                    .collect(),
                markers: false,
            },
            plot::Series {
                name: "upper rail midspan".into(),
                points: points
                    .iter()
                    .map(|p| (to_mph(p.speed), p.rail_midspan_dc[0] / to_in))
                    .collect(),
                markers: false,
            },
        ],
        bands: bands(),
    };
    write_text(&dir.join(format!("{stem}-dc.svg")), &dc_chart.to_svg())?;
    let acc_chart = plot::Chart {
        title: format!("{title}: collector acceleration"),
        x_label: "speed (mph)".into(),
        y_label: "collector acceleration, half peak-to-peak (g)".into(),
        log_y: true,
        series: vec![plot::Series {
            name: "collector acceleration".into(),
            points: points
                .iter()
                .map(|p| {
                    (
                        to_mph(p.speed),
                        p.collector_acc_osc / collector_hil::units::G,
                    )
                })
                .collect(),
            markers: false,
        }],
        bands: vec![],
    };
    write_text(
        &dir.join(format!("{stem}-acceleration.svg")),
        &acc_chart.to_svg(),
    )?;
    Ok(())
}

/// Fig 9's collector amplitude with the report's linear contact and with one-sided
/// contact, the speeds where the linear model's brush pulls shaded.
pub fn contact_chart(
    c: &collector_hil::offline::contact::ContactComparison,
    linear: &[SweepPoint],
    one_sided: &[SweepPoint],
) -> plot::Chart {
    let to_in = collector_hil::units::INCH;
    // A band half a grid step either side, so a single speed still shows.
    let half = linear
        .windows(2)
        .next()
        .map_or(0.25, |w| 0.5 * (to_mph(w[1].speed) - to_mph(w[0].speed)));
    let series = |name: &str, v: &[SweepPoint]| plot::Series {
        name: name.into(),
        points: v
            .iter()
            .map(|p| (to_mph(p.speed), p.collector_osc / to_in))
            .collect(),
        markers: false,
    };
    plot::Chart {
        title: "Fig 9 with one-sided contact: collector amplitude, undamped".into(),
        x_label: "speed (mph)".into(),
        y_label: "collector amplitude, half peak-to-peak (in)".into(),
        log_y: true,
        series: vec![
            series("linear contact (the report's: a brush can pull)", linear),
            series("one-sided contact (a brush leaves the rail)", one_sided),
        ],
        bands: c
            .tension_mph
            .iter()
            .map(|&(from, to)| plot::ShadedBand {
                name: "linear model: a brush in tension".into(),
                from: from - half,
                to: to + half,
            })
            .collect(),
    }
}
