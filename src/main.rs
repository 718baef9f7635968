//! `collector-hil` command line: offline analysis, simulation, sweeps and the parametric study.

use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Args, Parser, Subcommand};
use indicatif::{ProgressBar, ProgressStyle};

use collector_hil::config::{Config, SpeedSource, SweepParams, validate_sweep};
use collector_hil::profile::SpeedProfile;
use collector_hil::simulate::{self, write_atomically};
use collector_hil::units::{Kind, parse_quantity, to_mph};
use collector_hil::{analysis, plot, study};

#[derive(Parser)]
#[command(
    name = "collector-hil",
    version,
    about = "Power-rail current collector plant emulator (1972 report model)"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Log format: `auto` is journald under systemd, colour text on a terminal, plain text otherwise.
    #[arg(long, global = true, value_enum, default_value_t = LogFormat::Auto)]
    log_format: LogFormat,
}

/// Where and how logs are written.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
enum LogFormat {
    /// journald when run by systemd, else text (colour only on a terminal).
    Auto,
    /// Human-readable lines on stderr.
    Text,
    /// One JSON object per line on stderr.
    Json,
    /// The journal's native protocol (fields, priorities), via /run/systemd/journal/socket.
    Journald,
}

/// Install the log subscriber for `format`.
fn init_logging(format: LogFormat) -> Result<()> {
    use std::io::IsTerminal;
    use tracing_subscriber::prelude::*;
    let under_systemd = std::env::var_os("JOURNAL_STREAM").is_some();
    let format = match format {
        LogFormat::Auto if under_systemd => match tracing_journald::layer() {
            Ok(layer) => {
                tracing_subscriber::registry().with(layer).init();
                return Ok(());
            }
            // The stream is still the journal: plain lines, it adds the timestamps.
            Err(_) => LogFormat::Text,
        },
        LogFormat::Auto => LogFormat::Text,
        f => f,
    };
    let stderr = tracing_subscriber::fmt()
        .with_writer(std::io::stderr)
        .with_ansi(std::io::stderr().is_terminal());
    match format {
        LogFormat::Journald => {
            let layer = tracing_journald::layer().map_err(|e| {
                anyhow::anyhow!(
                    "--log-format journald: cannot open the journal socket \
                     /run/systemd/journal/socket: {e}"
                )
            })?;
            tracing_subscriber::registry().with(layer).init();
        }
        LogFormat::Json => stderr.json().with_ansi(false).init(),
        _ if under_systemd => stderr.without_time().init(),
        _ => stderr.init(),
    }
    Ok(())
}

#[derive(Args)]
struct ConfigArgs {
    /// Configuration file (hil-config/*.toml).
    #[arg(long, short, default_value = "hil-config/tacrv-1972.toml")]
    config: PathBuf,
    /// Override a configuration key before validation, e.g. `collector.damping_ratio=0.1`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    overrides: Vec<String>,
}

impl ConfigArgs {
    fn load(&self) -> Result<Config> {
        Ok(Config::load_with_overrides(&self.config, &self.overrides)?)
    }

    /// Load, with `--interface` (if given) replacing `hil.interface`.
    fn load_on(&self, interface: Option<String>) -> Result<Config> {
        let mut cfg = self.load()?;
        if let Some(i) = interface {
            cfg.hil.interface = i;
        }
        Ok(cfg)
    }
}

#[derive(Args)]
struct SweepArgs {
    /// Lowest speed, with unit (default from the config's [sweep]).
    #[arg(long)]
    from: Option<String>,
    /// Highest speed, with unit.
    #[arg(long)]
    to: Option<String>,
    /// Speed increment, with unit.
    #[arg(long)]
    step: Option<String>,
    /// Simulated time per speed, with unit.
    #[arg(long)]
    duration: Option<String>,
    /// Final window for the amplitudes, with unit.
    #[arg(long)]
    window: Option<String>,
}

impl SweepArgs {
    fn apply(&self, mut s: SweepParams) -> Result<SweepParams> {
        let q = |v: &Option<String>, kind: Kind, name: &str, into: &mut f64| -> Result<()> {
            if let Some(text) = v {
                *into = parse_quantity(text, kind)
                    .map_err(|e| anyhow::anyhow!("--{name} {text}: {e}"))?;
            }
            Ok(())
        };
        q(&self.from, Kind::Speed, "from", &mut s.from)?;
        q(&self.to, Kind::Speed, "to", &mut s.to)?;
        q(&self.step, Kind::Speed, "step", &mut s.step)?;
        q(&self.duration, Kind::Time, "duration", &mut s.duration)?;
        q(&self.window, Kind::Time, "window", &mut s.window)?;
        validate_sweep(&s).map_err(|(key, p)| anyhow::anyhow!("{key}: {p}"))?;
        Ok(s)
    }
}

#[derive(Subcommand)]
enum Command {
    /// The report's analytic results for a config: frequencies, eigenvalues, bands, Mathieu a/b, tuned brush.
    Analyze {
        #[command(flatten)]
        config: ConfigArgs,
        /// Print JSON instead of text.
        #[arg(long)]
        json: bool,
        /// Highest speed considered (Mathieu range, eq 7 table).
        #[arg(long, default_value = "300 mph")]
        max_speed: String,
        /// Nominal speed of the tuned brush (eq 5).
        #[arg(long, default_value = "300 mph")]
        nominal_speed: String,
    },
    /// One run at constant speed or through a speed profile, written as a CSV time series.
    Simulate {
        #[command(flatten)]
        config: ConfigArgs,
        /// Constant speed with unit (overrides the config's [run]).
        #[arg(long, conflicts_with = "profile")]
        speed: Option<String>,
        /// Speed profile CSV (time, speed with units in the header).
        #[arg(long)]
        profile: Option<PathBuf>,
        /// Simulated time with unit (default: [run].duration, or the profile's length).
        #[arg(long)]
        duration: Option<String>,
        /// Output CSV.
        #[arg(long, short, default_value = "out/simulate.csv")]
        output: PathBuf,
    },
    /// Speed sweep (report figs 9–11): amplitude and dc offset versus speed, CSV and SVG.
    Sweep {
        #[command(flatten)]
        config: ConfigArgs,
        #[command(flatten)]
        grid: SweepArgs,
        /// Output folder.
        #[arg(long, short, default_value = "out/sweep")]
        output: PathBuf,
        /// Write SI columns instead of the report's units.
        #[arg(long)]
        si: bool,
    },
    /// Parametric study of Table 2 (figs 12–15): resonant speed versus each parameter.
    Study {
        #[command(flatten)]
        config: ConfigArgs,
        #[command(flatten)]
        grid: SweepArgs,
        /// Only this parameter: rail-frequency, spring-rate, collector-weight, span.
        #[arg(long)]
        parameter: Option<String>,
        /// Output folder.
        #[arg(long, short, default_value = "out/study")]
        output: PathBuf,
    },
    /// Run the plant in real time on the configured CAN interface until SIGINT/SIGTERM.
    Run {
        #[command(flatten)]
        config: ConfigArgs,
        /// CAN interface (overrides hil.interface); `inprocess` for no bus.
        #[arg(long)]
        interface: Option<String>,
        /// Write every tick's telemetry to this CSV.
        #[arg(long)]
        telemetry: Option<PathBuf>,
        /// Stop after this many ticks.
        #[arg(long)]
        ticks: Option<u64>,
    },
    /// Validate a config and print the derived figures (bus load, RK4 margin, ticks) without running.
    CheckConfig {
        /// Configuration file.
        file: PathBuf,
        /// Override a configuration key before validation.
        #[arg(long = "set", value_name = "KEY=VALUE")]
        overrides: Vec<String>,
    },
    /// Reference controller: skyhook damping force −c·CollectorVel over CAN.
    Controller {
        #[command(flatten)]
        config: ConfigArgs,
        /// CAN interface (overrides hil.interface).
        #[arg(long)]
        interface: Option<String>,
        /// Skyhook damping coefficient, with unit.
        #[arg(long, default_value = "2000 N*s/m")]
        damping: String,
        /// Stop after this many periods.
        #[arg(long)]
        ticks: Option<u64>,
    },
    /// Play a speed profile CSV as SpeedCommand frames.
    ReplayProfile {
        /// Speed profile CSV (time, speed with units in the header).
        profile: PathBuf,
        #[command(flatten)]
        config: ConfigArgs,
        /// CAN interface (overrides hil.interface).
        #[arg(long)]
        interface: Option<String>,
        /// Frame rate.
        #[arg(long, default_value = "100 Hz")]
        rate: String,
    },
    /// Closed-loop demo: plant + reference controller at 1 kHz through a speed profile, passive vs controlled.
    Demo {
        #[command(flatten)]
        config: ConfigArgs,
        /// Length of each run, with unit.
        #[arg(long, default_value = "20 s")]
        duration: String,
        /// Output folder.
        #[arg(long, short, default_value = "out/demo")]
        output: PathBuf,
    },
    /// Loop timing benchmark (cyclictest-style): wake-up latency and tick compute time.
    BenchLoop {
        #[command(flatten)]
        config: ConfigArgs,
        /// Tick rate (overrides hil.rate; bus-load limits do not apply to the in-process bus).
        #[arg(long, default_value = "1 kHz")]
        rate: String,
        /// Ticks to run.
        #[arg(long, default_value_t = 10_000)]
        ticks: u64,
    },
    /// Print the DBC of the CAN contract for a config's ids and rate (for the default
    /// config this is hil-config/collector-hil.dbc).
    Dbc {
        #[command(flatten)]
        config: ConfigArgs,
    },
    /// Reproduce the report in one go: analyze, sweeps (undamped, damped, rail damping only), study.
    Reproduce {
        #[command(flatten)]
        config: ConfigArgs,
        #[command(flatten)]
        grid: SweepArgs,
        /// Output folder.
        #[arg(long, short, default_value = "out/report")]
        output: PathBuf,
        /// Skip the parametric study (16 more sweeps).
        #[arg(long)]
        no_study: bool,
    },
}

fn progress(len: usize, what: &str) -> ProgressBar {
    let pb = ProgressBar::new(len as u64);
    pb.set_style(
        ProgressStyle::with_template(
            "{msg} [{bar:40}] {pos}/{len} speeds, {elapsed} elapsed, ETA {eta}",
        )
        .expect("static template")
        .progress_chars("=> "),
    );
    pb.set_message(what.to_string());
    pb
}

fn speed_arg(text: &str, name: &str) -> Result<f64> {
    parse_quantity(text, Kind::Speed).map_err(|e| anyhow::anyhow!("--{name} {text}: {e}"))
}

fn write_text(path: &Path, text: &str) -> Result<()> {
    write_atomically(path, |w| w.write_all(text.as_bytes()))
        .with_context(|| format!("writing {}", path.display()))
}

/// Run one sweep with a progress bar; write CSV and SVG under `dir` with file stem `stem`.
fn run_sweep(
    cfg: &Config,
    grid: &SweepParams,
    dir: &Path,
    stem: &str,
    title: &str,
    si: bool,
) -> Result<Vec<simulate::SweepPoint>> {
    let speeds = grid.speeds();
    let pb = progress(speeds.len(), stem);
    let started = Instant::now();
    let points = simulate::sweep(
        &cfg.model,
        cfg.integration,
        &speeds,
        grid.duration,
        grid.window,
        &|| pb.inc(1),
    );
    pb.finish_and_clear();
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
    let csv = dir.join(format!("{stem}.csv"));
    write_atomically(&csv, |w| simulate::write_sweep_csv(w, &points, si))
        .with_context(|| format!("writing {}", csv.display()))?;
    let a = analysis::analyze(&cfg.model, grid.to, grid.to);
    let bands = a
        .bands
        .iter()
        .filter(|b| b.mode == "collector")
        .map(|b| plot::Band {
            name: format!("eq 28 {} band", b.mode),
            from: b.speed_mph.0,
            to: b.speed_mph.1,
        })
        .collect();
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
        bands,
    };
    let svg = dir.join(format!("{stem}.svg"));
    write_text(&svg, &chart.to_svg())?;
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

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Analyze {
            config,
            json,
            max_speed,
            nominal_speed,
        } => {
            let cfg = config.load()?;
            let a = analysis::analyze(
                &cfg.model,
                speed_arg(&max_speed, "max-speed")?,
                speed_arg(&nominal_speed, "nominal-speed")?,
            );
            if json {
                println!("{}", serde_json::to_string_pretty(&a)?);
            } else {
                println!("{}: {}\n", cfg.source.display(), cfg.description);
                print!("{a}");
                println!(
                    "RK4 stability margin at h = {} ms: {:.2}",
                    cfg.integration.h() * 1e3,
                    analysis::rk4_stability_margin(&cfg.model, cfg.integration.h())
                );
            }
        }
        Command::Simulate {
            config,
            speed,
            profile,
            duration,
            output,
        } => {
            let cfg = config.load()?;
            let from_cli = speed.is_some() || profile.is_some();
            let source = match (speed, profile) {
                (Some(s), _) => SpeedSource::Constant(speed_arg(&s, "speed")?),
                (None, Some(p)) => SpeedSource::Profile(p),
                (None, None) => cfg.run.speed.clone(),
            };
            let (profile, profile_len) = match &source {
                SpeedSource::Constant(v) => (SpeedProfile::constant(*v), None),
                SpeedSource::Profile(p) => {
                    let prof = SpeedProfile::load(p)?;
                    let len = prof.end_time();
                    (prof, Some(len))
                }
            };
            // A profile named on the command line runs to its end unless --duration says otherwise.
            let config_duration = if from_cli { None } else { cfg.run.duration };
            let duration = match duration {
                Some(d) => parse_quantity(&d, Kind::Time)
                    .map_err(|e| anyhow::anyhow!("--duration {d}: {e}"))?,
                None => config_duration
                    .or(profile_len)
                    .or(cfg.run.duration)
                    .unwrap_or(10.0),
            };
            let mut summary = None;
            write_atomically(&output, |w| {
                summary = Some(simulate::simulate(
                    &cfg.model,
                    cfg.integration,
                    &profile,
                    duration,
                    Some(w),
                )?);
                Ok(())
            })
            .with_context(|| format!("writing {}", output.display()))?;
            let s = summary.expect("set by the writer");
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
        }
        Command::Sweep {
            config,
            grid,
            output,
            si,
        } => {
            let cfg = config.load()?;
            let grid = grid.apply(cfg.sweep)?;
            run_sweep(
                &cfg,
                &grid,
                &output,
                "sweep",
                &format!("Speed sweep, {}", cfg.source.display()),
                si,
            )?;
            println!(
                "wrote {}/sweep.csv, sweep.svg, sweep-acceleration.svg",
                output.display()
            );
        }
        Command::Study {
            config,
            grid,
            parameter,
            output,
        } => {
            let grid = grid.apply(config.load()?.sweep)?;
            let params = match parameter {
                Some(p) => vec![study::Parameter::parse(&p).ok_or_else(|| {
                    anyhow::anyhow!(
                        "--parameter {p}: expected one of {}",
                        study::Parameter::NAMES
                    )
                })?],
                None => study::Parameter::ALL.to_vec(),
            };
            run_study(&config, &grid, &params, &output)?;
            println!(
                "wrote {}/study.csv and one SVG per parameter",
                output.display()
            );
        }
        Command::Run {
            config,
            interface,
            telemetry,
            ticks,
        } => {
            let cfg = config.load_on(interface)?;
            collector_hil::daemon::run(&cfg, telemetry.as_deref(), ticks)?;
        }
        Command::CheckConfig { file, overrides } => {
            let cfg = Config::load_with_overrides(&file, &overrides)?;
            let h = &cfg.hil;
            println!("{}: valid", file.display());
            println!(
                "  model: {} rail mode(s), RK4 step {:.4} ms, stability margin {:.1}",
                cfg.model.modes,
                h.integration.h() * 1e3,
                analysis::rk4_stability_margin(&cfg.model, h.integration.h())
            );
            println!(
                "  loop: {:.0} Hz, {} substep(s) per tick, overrun policy {:?}",
                h.plant.rate_hz, h.integration.substeps, h.overrun
            );
            println!(
                "  bus: {} at {}, load {:.1} % (limit {:.0} %)",
                h.interface,
                collector_hil::config::describe_bitrate(h.bitrate, h.data_bitrate),
                h.bus_load * 100.0,
                collector_hil::config::MAX_BUS_LOAD * 100.0
            );
            println!(
                "  watchdog: {} ticks, resync after {} commands",
                h.plant.watchdog_ticks, h.plant.resync_commands
            );
            println!("  ids: {:X?}", h.plant.ids);
            println!("  actuator: {:?}", h.plant.actuator);
        }
        Command::Controller {
            config,
            interface,
            damping,
            ticks,
        } => {
            let cfg = config.load_on(interface)?;
            let c = parse_quantity(&damping, Kind::DampingCoefficient)
                .map_err(|e| anyhow::anyhow!("--damping {damping}: {e}"))?;
            let stop = collector_hil::rt::stop_on_signal()?;
            let ctl = collector_hil::daemon::controller(&cfg, c, ticks, stop)?;
            println!(
                "controller stopped after plant tick {}",
                ctl.observed().tick
            );
        }
        Command::ReplayProfile {
            profile,
            config,
            interface,
            rate,
        } => {
            let cfg = config.load_on(interface)?;
            let p = SpeedProfile::load(&profile)?;
            let hz = parse_quantity(&rate, Kind::Rate)
                .map_err(|e| anyhow::anyhow!("--rate {rate}: {e}"))?
                / std::f64::consts::TAU;
            let stop = collector_hil::rt::stop_on_signal()?;
            let n = collector_hil::daemon::replay_profile(&cfg, &p, hz, stop)?;
            println!("sent {n} SpeedCommand frames");
        }
        Command::Demo {
            config,
            duration,
            output,
        } => {
            let cfg = config.load()?;
            let d = parse_quantity(&duration, Kind::Time)
                .map_err(|e| anyhow::anyhow!("--duration {duration}: {e}"))?;
            collector_hil::daemon::demo(&cfg, &output, d)?;
        }
        Command::BenchLoop {
            mut config,
            rate,
            ticks,
        } => {
            // The in-process bus has no bit rate: give the load check a fast one.
            config.overrides.push(format!("hil.rate=\"{rate}\""));
            config
                .overrides
                .push("hil.bitrate_bit_per_s=8000000".into());
            config.overrides.push("hil.status_every_ticks=100".into());
            let cfg = config.load()?;
            print!("{}", collector_hil::daemon::bench_loop(&cfg, ticks)?);
        }
        Command::Dbc { config } => {
            use collector_hil::dbc::{Layout, dbc_text};
            print!("{}", dbc_text(&Layout::of(&config.load()?.hil.plant)));
        }
        Command::Reproduce {
            config,
            grid,
            output,
            no_study,
        } => {
            let cfg = config.load()?;
            let grid = grid.apply(cfg.sweep)?;
            reproduce(&config, &cfg, &grid, &output, no_study)?;
        }
    }
    Ok(())
}

fn run_study(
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
                &format!("Sweep, {} = {} {}", param.name(), value, param.unit()),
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

fn reproduce(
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

fn main() -> ExitCode {
    let cli = Cli::parse();
    if let Err(e) = init_logging(cli.log_format) {
        eprintln!("error: {e:#}");
        return ExitCode::from(2);
    }
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
