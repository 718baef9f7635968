//! Offline commands: analyze, simulate, sweep, study, reproduce.

use std::path::Path;
use std::time::Instant;

use anyhow::{Context, Result};
use serde::{Deserialize, Serialize};

use collector_hil::config::{Config, RunSpeed, SweepParams};
use collector_hil::model::SpeedProfile;
use collector_hil::model::rail::LANES;
use collector_hil::offline::window::SweepPoint;
use collector_hil::offline::{analysis, converge, simulate, study};
use collector_hil::report::output::write_atomically;

use super::args::*;
use super::shard::{self, ShardArgs};
use super::study_out::{self, overrides_note, run_study};
use super::sweep_out::{self, CheckText, offline_rail, run_sweep};

/// What `merge` needs of a sharded `sweep` beyond its points.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepPlan {
    /// Highest speed of the grid, m/s (the charts' bands).
    pub to: f64,
    /// File stem.
    pub stem: String,
    /// Chart title.
    pub title: String,
    /// SI columns.
    pub si: bool,
}

/// A `sweep` part's data.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SweepData {
    /// The shard's speeds' runs.
    pub points: Vec<SweepPoint>,
    /// The convergence check (first shard, window model).
    pub check: Option<CheckText>,
}

/// What `merge` needs of a sharded `study` beyond its units' results.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StudyPlan {
    /// Highest speed of the grid, m/s.
    pub to: f64,
    /// The parameters studied, by name, in order.
    pub parameters: Vec<String>,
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
    println!("contact: {}", contact_model_name(cfg.model.contact));
    println!("upper brush: {}", s.brush_upper);
    println!("lower brush: {}", s.brush_lower);
    println!(
        "either brush: contact lost {:.3} % of {} steps ({} losses, longest {:.4} s)",
        s.contact_lost_either_percent, s.steps, s.losses_either, s.longest_loss_either_s
    );
    Ok(())
}

/// How a summary names a contact model.
pub fn contact_model_name(c: collector_hil::model::ContactModel) -> &'static str {
    match c {
        collector_hil::model::ContactModel::Linear => {
            "linear (the report's: a brush in tension pulls; pressure <= 0 counts as lost)"
        }
        collector_hil::model::ContactModel::Unilateral => {
            "unilateral (a massless brush leaves the rail instead of pulling)"
        }
    }
}

/// `sweep`.
pub fn sweep(mut args: SweepArgs) -> Result<()> {
    let shard = shard::resolve(&args.shard)?;
    let output = std::mem::take(&mut args.output);
    args.shard = ShardArgs::default();
    let arguments = shard::arguments(&args);
    let SweepArgs {
        config, grid, si, ..
    } = args;
    let cfg = config.load()?;
    let grid = grid.apply(cfg.sweep)?;
    check_out_dir(&output)?;
    let plan = SweepPlan {
        to: grid.to,
        stem: "sweep".into(),
        title: format!(
            "Speed sweep, {}{}",
            cfg.source.display(),
            overrides_note(&config.overrides)
        ),
        si,
    };
    let Some(shard) = shard else {
        run_sweep(&cfg, &grid, &output, &plan.stem, &plan.title, si)?;
        println!(
            "wrote {}/sweep.csv, sweep.svg, sweep-dc.svg, sweep-acceleration.svg",
            output.display()
        );
        return Ok(());
    };
    let speeds = grid.speeds();
    let range = shard.block_range(speeds.len(), LANES);
    let points = sweep_out::compute(&cfg, &grid, &speeds[range.clone()], "sweep")?;
    // The first shard runs the convergence check: its speeds' runs are the same bits
    // in any shard (a lane's result does not depend on its neighbours).
    let check = match sweep_out::offline_rail(&cfg)? {
        Some(setup) if shard.index == 1 => {
            let runs = converge::sweep_check_runs(setup, &speeds);
            let at = if runs > 0 {
                sweep_out::compute(&cfg, &grid, &converge::check_speeds(&speeds), "sweep")?
            } else {
                Vec::new()
            };
            sweep_out::convergence(&cfg, &grid, &at, &speeds)?
        }
        _ => None,
    };
    let job = shard::Job {
        command: "sweep",
        arguments,
        cfg: &cfg,
        shard,
        units: speeds.len(),
        range,
    };
    shard::write_part(&output, &job, &plan, &SweepData { points, check })
}

/// `study`.
pub fn study(mut args: StudyArgs) -> Result<()> {
    let shard = shard::resolve(&args.shard)?;
    let output = std::mem::take(&mut args.output);
    args.shard = ShardArgs::default();
    let arguments = shard::arguments(&args);
    let StudyArgs {
        config,
        grid,
        parameter,
        ..
    } = args;
    let cfg = config.load()?;
    let grid = grid.apply(cfg.sweep)?;
    check_out_dir(&output)?;
    let params = match parameter {
        Some(p) => vec![p.into()],
        None => study::Parameter::ALL.to_vec(),
    };
    let Some(shard) = shard else {
        run_study(&config, &grid, &params, &output)?;
        println!(
            "wrote {}/study.csv and one SVG per parameter",
            output.display()
        );
        return Ok(());
    };
    let units = study_out::units(&params);
    let range = shard.range(units.len());
    let results = study_out::compute(&config, &grid, &units[range.clone()])?;
    let plan = StudyPlan {
        to: grid.to,
        parameters: params.iter().map(|p| p.name().to_string()).collect(),
    };
    let job = shard::Job {
        command: "study",
        arguments,
        cfg: &cfg,
        shard,
        units: units.len(),
        range,
    };
    shard::write_part(&output, &job, &plan, &results)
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
    // Beside fig 9: the same undamped sweep with one-sided contact (a file of its own; the
    // report's figures above are untouched).
    let one_sided_cfg = with(&["collector.contact=unilateral"])?;
    let one_sided = run_sweep(
        &one_sided_cfg,
        grid,
        out,
        "sweep-one-sided",
        "Rail-sag sweep, undamped, one-sided contact (a brush leaves the rail instead of pulling)",
        false,
    )?;
    let contact = collector_hil::offline::contact::ContactComparison::of(&undamped, &one_sided);
    write_text(
        &out.join("contact-fig9.svg"),
        &super::sweep_out::contact_chart(&contact, &undamped, &one_sided).to_svg(),
    )?;
    let mut summary = study::reproduction_summary(&a, &undamped, &damped, &rail_only, &cfg.model);
    summary.push_str(&contact.summary());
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
