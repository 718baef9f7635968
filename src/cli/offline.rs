//! Offline commands: analyze, simulate, sweep, study, reproduce.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};

use collector_hil::config::{Config, RunSpeed, SweepParams};
use collector_hil::model::SpeedProfile;
use collector_hil::offline::window::SweepPoint;
use collector_hil::offline::{analysis, converge, simulate, study, sweep};
use collector_hil::report::output::write_atomically;
use collector_hil::report::plot;
use collector_hil::units::to_mph;

use super::args::*;

/// `" (--set a=1, b=2)"` for a plot title, or nothing: a plot says what it was run with.
fn overrides_note(overrides: &[String]) -> String {
    if overrides.is_empty() {
        String::new()
    } else {
        format!(" (--set {})", overrides.join(", "))
    }
}

/// `analyze`.
pub fn analyze(args: AnalyzeArgs) -> Result<()> {
    let AnalyzeArgs {
        config,
        json,
        max_speed,
        nominal_speed,
    } = args;
    let cfg = config.load()?;
    let a = analysis::analyze(&cfg.model, max_speed.si(), nominal_speed.si());
    if json {
        println!("{}", serde_json::to_string_pretty(&a)?);
    } else {
        println!("{}: {}\n", cfg.source.display(), cfg.description);
        print!("{a}");
        println!(
            "RK4 stability margin at h = {} ms: {:.2}",
            cfg.integration.h() * 1e3,
            collector_hil::model::rk4_stability_margin(&cfg.model, cfg.integration.h())
        );
    }
    Ok(())
}

/// `simulate`.
pub fn simulate(args: SimulateArgs) -> Result<()> {
    let SimulateArgs {
        config,
        speed,
        profile,
        duration,
        output,
    } = args;
    let cfg = config.load()?;
    check_out_file(&output)?;
    let from_cli = speed.is_some() || profile.is_some();
    let source = match (speed, profile) {
        (Some(s), _) => RunSpeed::Constant(s.si()),
        (None, Some(p)) => RunSpeed::Profile(p),
        (None, None) => cfg.run.speed.clone(),
    };
    let (profile, profile_len) = match &source {
        RunSpeed::Constant(v) => (SpeedProfile::constant(*v), None),
        RunSpeed::Profile(p) => {
            let prof = collector_hil::config::load_profile(p)?;
            let len = prof.end_time();
            (prof, Some(len))
        }
    };
    // A profile named on the command line runs to its end unless --duration says otherwise.
    let config_duration = if from_cli { None } else { cfg.run.duration };
    let duration = match duration {
        Some(d) => d.si(),
        None => config_duration
            .or(profile_len)
            .or(cfg.run.duration)
            .unwrap_or(10.0),
    };
    let mut summary = None;
    match offline_rail(&cfg)? {
        None => write_atomically(&output, |w| {
            summary = Some(simulate::simulate(
                &cfg.model,
                cfg.integration,
                &profile,
                duration,
                Some(w),
            )?);
            Ok(())
        })
        .with_context(|| format!("writing {}", output.display()))?,
        Some(setup) => {
            let mut failed = None;
            write_atomically(&output, |w| {
                match simulate::simulate_window(
                    &cfg.model,
                    cfg.integration,
                    setup,
                    &profile,
                    duration,
                    Some(w),
                ) {
                    Ok(s) => summary = Some(s),
                    Err(simulate::WindowRunError::Io(e)) => return Err(e),
                    Err(e) => {
                        failed = Some(e.to_string());
                        return Err(std::io::Error::other("window model"));
                    }
                }
                Ok(())
            })
            .map_err(|e| match failed.take() {
                // A parameter error leaves no file behind and names the model, not the file.
                Some(p) => anyhow::anyhow!("[rail_model] in {}: {p}", cfg.source.display()),
                None => anyhow::Error::new(e).context(format!("writing {}", output.display())),
            })?;
        }
    }
    let s = summary.expect("set by the writer");
    let finite = [
        s.collector_dc_m,
        s.collector_osc_m,
        s.collector_rel_dc_m,
        s.rail_under_dc_m[0],
        s.rail_under_dc_m[1],
    ]
    .iter()
    .all(|x| x.is_finite());
    if !finite {
        anyhow::bail!(
            "the simulation went non-finite (NaN or infinity) — the inputs are outside the \
             model's range; {} holds the time series up to that point",
            output.display()
        );
    }
    println!(
        "wrote {} ({} steps, {:.3} s simulated, {} spans entered)",
        output.display(),
        s.steps,
        s.duration_s,
        s.spans_entered
    );
    let inch = collector_hil::units::INCH;
    println!(
        "collector: dc {:.4} in, ±{:.4} in; relative to the rails' midpoint {:.4} in; rails under it: dc {:.4} in upper, {:.4} in lower",
        s.collector_dc_m / inch,
        s.collector_osc_m / inch,
        s.collector_rel_dc_m / inch,
        s.rail_under_dc_m[0] / inch,
        s.rail_under_dc_m[1] / inch
    );
    println!("upper brush: {}", s.brush_upper);
    println!("lower brush: {}", s.brush_lower);
    Ok(())
}

/// `sweep`.
pub fn sweep(args: SweepArgs) -> Result<()> {
    let SweepArgs {
        config,
        grid,
        output,
        si,
    } = args;
    let cfg = config.load()?;
    let grid = grid.apply(cfg.sweep)?;
    check_out_dir(&output)?;
    run_sweep(
        &cfg,
        &grid,
        &output,
        "sweep",
        &format!(
            "Speed sweep, {}{}",
            cfg.source.display(),
            overrides_note(&config.overrides)
        ),
        si,
    )?;
    println!(
        "wrote {}/sweep.csv, sweep.svg, sweep-dc.svg, sweep-acceleration.svg",
        output.display()
    );
    Ok(())
}

/// `study`.
pub fn study(args: StudyArgs) -> Result<()> {
    let StudyArgs {
        config,
        grid,
        parameter,
        output,
    } = args;
    let grid = grid.apply(config.load()?.sweep)?;
    check_out_dir(&output)?;
    let params = match parameter {
        Some(p) => vec![p.into()],
        None => study::Parameter::ALL.to_vec(),
    };
    run_study(&config, &grid, &params, &output)?;
    println!(
        "wrote {}/study.csv and one SVG per parameter",
        output.display()
    );
    Ok(())
}

/// `reproduce`.
pub fn reproduce(args: ReproduceArgs) -> Result<()> {
    let ReproduceArgs {
        config,
        grid,
        output,
        no_study,
    } = args;
    let cfg = config.load()?;
    let grid = grid.apply(cfg.sweep)?;
    check_out_dir(&output)?;
    reproduce_all(&config, &cfg, &grid, &output, no_study)?;
    Ok(())
}

pub fn run_study(
    config: &ConfigArgs,
    grid: &SweepParams,
    params: &[study::Parameter],
    output: &Path,
) -> Result<Vec<study::StudyRow>> {
    let mut rows = Vec::new();
    for &param in params {
        for &value in param.values() {
            let mut overrides = config.overrides.clone();
            overrides.push(param.override_for(value));
            let cfg = Config::load_with_overrides(&config.config, &overrides)?;
            let stem = format!("{}-{}", param.name(), value);
            let points = run_sweep(
                &cfg,
                grid,
                &output.join("sweeps"),
                &stem,
                &format!(
                    "Sweep, {} = {} {}{}",
                    param.name(),
                    value,
                    param.unit(),
                    overrides_note(&config.overrides)
                ),
                false,
            )?;
            rows.push(study::StudyRow::new(
                param, value, &cfg.model, &points, grid.to,
            ));
        }
        let [frequency, speed] = study::charts(param, &rows);
        let name = param.name();
        write_text(
            &output.join(format!("{name}-frequency.svg")),
            &frequency.to_svg(),
        )?;
        write_text(&output.join(format!("{name}-speed.svg")), &speed.to_svg())?;
    }
    write_atomically(&output.join("study.csv"), |w| study::write_csv(w, &rows))
        .context("writing study.csv")?;
    Ok(rows)
}

pub fn reproduce_all(
    args: &ConfigArgs,
    cfg: &Config,
    grid: &SweepParams,
    out: &Path,
    no_study: bool,
) -> Result<()> {
    let started = Instant::now();
    let a = analysis::analyze(&cfg.model, grid.to, grid.to);
    write_text(&out.join("analysis.txt"), &a.to_string())?;
    write_text(
        &out.join("analysis.json"),
        &serde_json::to_string_pretty(&a)?,
    )?;
    print!("{a}");
    let undamped = run_sweep(
        cfg,
        grid,
        out,
        "sweep-undamped",
        "Rail-sag sweep, undamped collector (figs 9–11)",
        false,
    )?;
    let with = |extra: &[&str]| -> Result<Config> {
        let mut o = args.overrides.clone();
        o.extend(extra.iter().map(|s| s.to_string()));
        Ok(Config::load_with_overrides(&args.config, &o)?)
    };
    let damped_cfg = with(&["collector.damping_ratio=0.1"])?;
    let damped = run_sweep(
        &damped_cfg,
        grid,
        out,
        "sweep-collector-damping",
        "Rail-sag sweep, collector–brush damping ξc = 0.1",
        false,
    )?;
    let rail_cfg = with(&["rails.damping_ratio=0.2"])?;
    let rail_only = run_sweep(
        &rail_cfg,
        grid,
        out,
        "sweep-rail-damping",
        "Rail-sag sweep, rail damping ξ = 0.2 only",
        false,
    )?;
    let summary = study::reproduction_summary(&a, &undamped, &damped, &rail_only, &cfg.model);
    let study_rows = if no_study {
        Vec::new()
    } else {
        run_study(args, grid, study::Parameter::ALL, &out.join("study"))?
    };
    let mut text = summary;
    if !study_rows.is_empty() {
        text.push_str(&study::summary_table(&study_rows));
    }
    write_text(&out.join("summary.md"), &text)?;
    println!("\n{text}");
    println!(
        "wrote {} ({:.0} s)",
        out.display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}

/// The config's window model for an offline run, refusing heave from the bus (there is
/// no bus offline).
fn offline_rail(cfg: &Config) -> Result<Option<&collector_hil::model::rail::RailSetup>> {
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
    let pb = progress(speeds.len(), stem);
    let started = Instant::now();
    let points = match offline_rail(cfg)? {
        None => sweep::sweep(
            &cfg.model,
            cfg.integration,
            &speeds,
            grid.duration,
            grid.window,
            &|| pb.inc(1),
        ),
        Some(setup) => sweep::sweep_window(
            &cfg.model,
            cfg.integration,
            setup,
            &speeds,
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
    if let Some(setup) = offline_rail(cfg)? {
        let pb = progress(
            converge::sweep_check_runs(setup, &speeds),
            "convergence check",
        );
        let check = converge::check_sweep(
            &cfg.model,
            cfg.integration,
            setup,
            &points,
            &speeds,
            grid.duration,
            grid.window,
            &|| pb.inc(1),
        )
        .with_context(|| format!("[rail_model] in {}", cfg.source.display()))?;
        pb.finish_and_clear();
        let text = check.summary();
        write_text(&dir.join(format!("{stem}-convergence.txt")), &text)?;
        eprint!("{stem}: {text}");
        if check.exceeds_bound() {
            eprintln!(
                "warning: {stem}: the convergence check differs by more than the bound ({stem}-convergence.txt)"
            );
        }
    }
    let csv = dir.join(format!("{stem}.csv"));
    write_atomically(&csv, |w| sweep::write_sweep_csv(w, &points, si))
        .with_context(|| format!("writing {}", csv.display()))?;
    let a = analysis::analyze(&cfg.model, grid.to, grid.to);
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
    Ok(points)
}
