//! `compare-rails` and `monte-carlo`: the window model over a speed range,
//! CSV + SVG + a printed summary (docs/continuous-rail.md).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use collector_hil::config::Config;
use collector_hil::model::rail::irregularity::{Band, Psd};
use collector_hil::model::rail::{IrregularitySpec, SupportKind};
use collector_hil::model::{LOWER, UPPER};
use collector_hil::offline::analysis;
use collector_hil::offline::rails::{
    MonteCarloPoint, RailCase, RailPoint, compare, compare_summary, monte_carlo, standard_cases,
    write_compare_csv, write_monte_carlo_csv,
};
use collector_hil::report::output::write_atomically;
use collector_hil::report::plot::{Chart, Series, ShadedBand, panels};
use collector_hil::units::{Duration, Length, Sign, Speed, to_inch, to_mph};

use super::args::{ConfigArgs, check_out_dir, duration, positive_speed, write_text};

/// A case of the comparison, as named on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum CaseArg {
    /// The report model (one simply supported span, reset on entry).
    Report,
    /// Simply supported spans over the window, state kept (one collector).
    Simple,
    /// Continuous (welded) rail over the window (one collector).
    Continuous,
    /// Simply supported spans, two collectors.
    #[value(name = "simple-2c")]
    Simple2c,
    /// Continuous rail, two collectors.
    #[value(name = "continuous-2c")]
    Continuous2c,
}

impl CaseArg {
    fn name(self) -> &'static str {
        match self {
            CaseArg::Report => "report",
            CaseArg::Simple => "simple",
            CaseArg::Continuous => "continuous",
            CaseArg::Simple2c => "simple-2c",
            CaseArg::Continuous2c => "continuous-2c",
        }
    }
}

/// A length on the command line: greater than zero.
fn positive_length(s: &str) -> Result<Length, String> {
    Length::parse_signed(s, Sign::Positive).map_err(|e| e.to_string())
}

/// A length on the command line: zero or more.
fn length(s: &str) -> Result<Length, String> {
    Length::parse_signed(s, Sign::NonNegative).map_err(|e| e.to_string())
}

/// `--psd`: `fra-1` … `fra-6`, or `power-law:LEVEL,OMEGA0,EXPONENT` (m²/(rad/m), rad/m, –).
fn psd(s: &str) -> Result<Psd, String> {
    let p = if let Some(c) = s.strip_prefix("fra-") {
        match c.parse::<u8>() {
            Ok(c) => Psd::FraClass(c),
            Err(_) => return Err(format!("`{s}`: FRA class must be fra-1 … fra-6")),
        }
    } else if let Some(rest) = s.strip_prefix("power-law:") {
        let v: Vec<f64> = rest
            .split(',')
            .map(|x| x.trim().parse::<f64>())
            .collect::<Result<_, _>>()
            .map_err(|_| {
                format!("`{s}`: expected power-law:LEVEL,OMEGA0,EXPONENT (three numbers)")
            })?;
        if v.len() != 3 {
            return Err(format!(
                "`{s}`: expected power-law:LEVEL,OMEGA0,EXPONENT (three numbers)"
            ));
        }
        Psd::PowerLaw {
            a: v[0],
            omega0: v[1],
            exponent: v[2],
        }
    } else {
        return Err(format!(
            "`{s}`: expected fra-1 … fra-6 or power-law:LEVEL_m2_per_rad_per_m,OMEGA0_rad_per_m,EXPONENT"
        ));
    };
    p.validate().map_err(|e| e.to_string())?;
    Ok(p)
}

/// `--correlation`: a coefficient within 0..=1, refused by name otherwise.
fn correlation(s: &str) -> Result<f64, String> {
    let r: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}`: expected a number within 0..=1"))?;
    if (0.0..=1.0).contains(&r) {
        Ok(r)
    } else {
        Err(format!(
            "{r}: must be within 0..=1 (0: independent rails, 1: identical)"
        ))
    }
}

/// The window shared by both commands.
#[derive(Args)]
pub struct WindowArgs {
    /// Spans kept behind the collector's span (default: the config's [rail_model], else 3).
    #[arg(long)]
    pub behind: Option<usize>,
    /// Spans kept ahead of the collector's span (default: the config's [rail_model], else 4).
    #[arg(long)]
    pub ahead: Option<usize>,
    /// Continuous rail: beam elements per span (default: the config's, else 8).
    #[arg(long)]
    pub elements_per_span: Option<usize>,
    /// Continuous rail: a rail joint every K supports (default: the config's, else welded).
    #[arg(long, value_name = "K")]
    pub joint_every: Option<usize>,
    /// Two-collector cases: the second collector's distance behind the first, with unit
    /// (default: the config's, else spans behind − ½ spans: 2.5 spans for 3 behind).
    #[arg(long, value_parser = positive_length)]
    pub spacing: Option<Length>,
}

/// The speed grid shared by both commands.
#[derive(Args)]
pub struct RailGridArgs {
    /// Lowest speed, with unit.
    #[arg(long, default_value = "5 mph", value_parser = positive_speed)]
    pub from: Speed,
    /// Highest speed, with unit.
    #[arg(long, default_value = "300 mph", value_parser = positive_speed)]
    pub to: Speed,
    /// Speed increment, with unit [default: 2.5 mph for compare-rails, 10 mph for monte-carlo].
    #[arg(long, value_parser = positive_speed)]
    pub step: Option<Speed>,
    /// Simulated time per run, with unit.
    #[arg(long, default_value = "10 s", value_parser = duration)]
    pub duration: Duration,
    /// Final window the statistics are taken over, with unit.
    #[arg(long, default_value = "2 s", value_parser = duration)]
    pub window: Duration,
}

impl RailGridArgs {
    fn speeds(&self, default_step_mph: f64) -> Result<Vec<f64>> {
        let (from, to) = (self.from.si(), self.to.si());
        let step = self
            .step
            .map_or(default_step_mph * collector_hil::units::MPH, Speed::si);
        if to < from {
            bail!("--to: must not be below --from");
        }
        let n = ((to - from) / step + 1e-9).floor() + 1.0;
        if n > 10_000.0 {
            bail!(
                "--step: gives {n:.0} speeds from --from to --to; at most 10000: use a larger step"
            );
        }
        if self.window.si() > self.duration.si() {
            bail!("--window: must be at most --duration");
        }
        Ok((0..n as usize).map(|k| from + k as f64 * step).collect())
    }
}

/// Arguments of `compare-rails`.
#[derive(Args)]
pub struct CompareRailsArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    #[command(flatten)]
    pub grid: RailGridArgs,
    #[command(flatten)]
    pub window: WindowArgs,
    /// Cases to compare, comma-separated (default all five).
    #[arg(long, value_enum, value_delimiter = ',',
          default_values_t = [CaseArg::Report, CaseArg::Simple, CaseArg::Continuous, CaseArg::Simple2c, CaseArg::Continuous2c])]
    pub cases: Vec<CaseArg>,
    /// Output folder: compare.csv, compare.svg, summary.txt.
    #[arg(long, short, default_value = "out/compare-rails")]
    pub output: PathBuf,
}

/// Arguments of `monte-carlo`.
#[derive(Args)]
pub struct MonteCarloArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    #[command(flatten)]
    pub grid: RailGridArgs,
    #[command(flatten)]
    pub window: WindowArgs,
    /// Cases, comma-separated.
    #[arg(long, value_enum, value_delimiter = ',',
          default_values_t = [CaseArg::Simple, CaseArg::Continuous])]
    pub cases: Vec<CaseArg>,
    /// Random irregularities (seeds) per speed and case.
    #[arg(long, default_value_t = 8)]
    pub seeds: usize,
    /// First seed; run k uses seed + k (the same seeds at every speed and case).
    #[arg(long, default_value_t = 1)]
    pub seed: u64,
    /// Spectrum: fra-1 … fra-6 (FRA track classes, vertical profile) or
    /// power-law:LEVEL,OMEGA0,EXPONENT (m²/(rad/m), rad/m, –).
    #[arg(long, default_value = "fra-6", value_parser = psd)]
    pub psd: Psd,
    /// Shortest wavelength of the generated profile, with unit.
    #[arg(long, default_value = "1 m", value_parser = positive_length)]
    pub min_wavelength: Length,
    /// Longest wavelength, with unit.
    #[arg(long, default_value = "100 m", value_parser = positive_length)]
    pub max_wavelength: Length,
    /// Profile sample spacing, with unit.
    #[arg(long, default_value = "0.1 m", value_parser = positive_length)]
    pub dx: Length,
    /// Support-height scatter σ, with unit.
    #[arg(long, default_value = "0 mm", value_parser = length)]
    pub support_sigma: Length,
    /// Correlation coefficient between the two rails' profiles, 0..=1 (0: independent).
    #[arg(long, default_value_t = 0.0, value_parser = correlation)]
    pub correlation: f64,
    /// Output folder: monte-carlo.csv, monte-carlo.svg, summary.txt.
    #[arg(long, short, default_value = "out/monte-carlo")]
    pub output: PathBuf,
}

/// The cases named on the command line, built from the window flags and the config.
fn cases(cfg: &Config, w: &WindowArgs, wanted: &[CaseArg]) -> Result<Vec<RailCase>> {
    let from_cfg = cfg.rail_model.as_ref().map(|s| &s.window);
    let behind = w
        .behind
        .or(from_cfg.map(|c| c.spans_behind).filter(|&b| b > 0))
        .unwrap_or(3);
    let ahead = w
        .ahead
        .or(from_cfg.map(|c| c.spans_ahead).filter(|&a| a > 0))
        .unwrap_or(4);
    let elements = w
        .elements_per_span
        .or(from_cfg.map(|c| c.elements_per_span))
        .unwrap_or(8.max(cfg.model.modes));
    let joint = w.joint_every.or(from_cfg.and_then(|c| c.joint_every));
    let spacing = w
        .spacing
        .map(Length::si)
        .or(from_cfg.and_then(|c| c.second_collector))
        .unwrap_or((behind as f64 - 0.5).max(0.0) * cfg.model.span);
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

fn describe(cases: &[RailCase]) -> String {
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

fn bar(len: usize, what: &str) -> ProgressBar {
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

/// The eq 28b rail band and the eq 28a collector band, mph, for shading.
fn band_shading(cfg: &Config, to: f64) -> (Vec<ShadedBand>, (f64, f64)) {
    let a = analysis::analyze(&cfg.model, to, to);
    let rail = a
        .bands
        .iter()
        .filter(|b| b.mode.contains("rail"))
        .map(|b| b.speed_mph)
        .fold((f64::INFINITY, f64::NEG_INFINITY), |acc, b| {
            (acc.0.min(b.0), acc.1.max(b.1))
        });
    let collector: Vec<(f64, f64)> = a
        .bands
        .iter()
        .filter(|b| b.mode == "collector")
        .map(|b| b.speed_mph)
        .collect();
    let mut name = "eq 28 resonant bands:".to_string();
    for c in &collector {
        name += &format!(" collector {:.1}–{:.1} mph,", c.0, c.1);
    }
    if rail.0.is_finite() {
        name += &format!(" rail {:.1}–{:.1} mph", rail.0, rail.1);
    }
    let mut shade: Vec<ShadedBand> = collector
        .iter()
        .map(|c| ShadedBand {
            name: name.clone(),
            from: c.0,
            to: c.1,
        })
        .collect();
    if rail.0.is_finite() {
        shade.push(ShadedBand {
            name,
            from: rail.0,
            to: rail.1,
        });
    }
    (shade, rail)
}

fn series(
    points: &[RailPoint],
    case: &str,
    f: impl Fn(&RailPoint) -> Option<f64>,
) -> Vec<(f64, f64)> {
    points
        .iter()
        .filter(|p| p.case == case)
        .filter_map(|p| f(p).map(|y| (to_mph(p.speed), y)))
        .collect()
}

fn compare_charts(points: &[RailPoint], names: &[String], shade: &[ShadedBand]) -> Vec<Chart> {
    let chart = |title: &str, y: &str, log_y: bool, f: &dyn Fn(&RailPoint) -> Option<f64>| Chart {
        title: title.into(),
        x_label: "speed (mph)".into(),
        y_label: y.into(),
        log_y,
        series: names
            .iter()
            .map(|n| Series {
                // The report model is drawn as dots: with one collector `simple` lies on it.
                name: if n == "report" {
                    "report (dots)".into()
                } else {
                    n.clone()
                },
                points: series(points, n, f),
                markers: n == "report",
            })
            .collect(),
        bands: shade
            .iter()
            .map(|b| ShadedBand {
                name: b.name.clone(),
                from: b.from,
                to: b.to,
            })
            .collect(),
    };
    vec![
        chart(
            "Lower rail at midspan of the collector's span",
            "half peak-to-peak (in)",
            true,
            &|p| Some(to_inch(p.rail_midspan_osc)),
        ),
        chart(
            "Collector displacement (first collector)",
            "half peak-to-peak (in)",
            true,
            &|p| Some(to_inch(p.collector_osc)),
        ),
        chart(
            "Brush contact force σ (first collector, worse brush)",
            "standard deviation (N)",
            true,
            &|p| Some(p.worst_brush().std_n),
        ),
        chart(
            "Brush contact force σ (trailing collector, worse brush)",
            "standard deviation (N)",
            true,
            &|p| p.trailing_brush.map(|t| t[UPPER].std_n.max(t[LOWER].std_n)),
        ),
        chart(
            "Smallest brush contact force (either brush, either collector)",
            "minimum over the window (N)",
            false,
            &|p| {
                let mut m = p.brush[UPPER].min_n.min(p.brush[LOWER].min_n);
                if let Some(t) = &p.trailing_brush {
                    m = m.min(t[UPPER].min_n).min(t[LOWER].min_n);
                }
                Some(m)
            },
        ),
        chart(
            "Lower rail under the first collector: largest displacement",
            "largest |displacement| over the window (in)",
            false,
            &|p| Some(to_inch(p.rail_under_max)),
        ),
    ]
}

fn write_csv_file(
    path: &Path,
    f: impl FnOnce(&mut dyn std::io::Write) -> std::io::Result<()>,
) -> Result<()> {
    write_atomically(path, |w| f(w)).with_context(|| format!("writing {}", path.display()))
}

/// `compare-rails`.
pub fn compare_rails(args: CompareRailsArgs) -> Result<()> {
    let cfg = args.config.load()?;
    let speeds = args.grid.speeds(2.5)?;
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
    write_text(&out.join("summary.txt"), &summary)?;
    print!("{summary}");
    eprintln!(
        "compare-rails: {} cases × {} speeds × {} s in {:.1} s wall",
        cases.len(),
        speeds.len(),
        args.grid.duration.si(),
        secs
    );
    println!(
        "wrote {}/compare.csv, compare.svg, summary.txt",
        out.display()
    );
    Ok(())
}

fn mc_charts(points: &[MonteCarloPoint], names: &[String], shade: &[ShadedBand]) -> Vec<Chart> {
    let chart = |title: &str, y: &str, log_y: bool, f: &dyn Fn(&MonteCarloPoint) -> [f64; 3]| {
        let mut series = Vec::new();
        for n in names {
            let of: Vec<&MonteCarloPoint> = points.iter().filter(|p| &p.case == n).collect();
            for (q, label) in [(0, "p10"), (1, "median"), (2, "p90")] {
                series.push(Series {
                    name: format!("{n} {label}"),
                    points: of.iter().map(|p| (to_mph(p.speed), f(p)[q])).collect(),
                    markers: q != 1,
                });
            }
        }
        Chart {
            title: title.into(),
            x_label: "speed (mph)".into(),
            y_label: y.into(),
            log_y,
            series,
            bands: shade
                .iter()
                .map(|b| ShadedBand {
                    name: b.name.clone(),
                    from: b.from,
                    to: b.to,
                })
                .collect(),
        }
    };
    vec![
        chart(
            "Brush contact force σ (worse brush): p10, median, p90 over the seeds",
            "standard deviation (N)",
            true,
            &|p| [p.std_n.p10, p.std_n.median, p.std_n.p90],
        ),
        chart(
            "Smallest brush contact force: p10, median, p90 over the seeds",
            "minimum over the window (N)",
            false,
            &|p| [p.min_n.p10, p.min_n.median, p.min_n.p90],
        ),
    ]
}

/// `monte-carlo`.
pub fn monte_carlo_cmd(args: MonteCarloArgs) -> Result<()> {
    let cfg = args.config.load()?;
    let speeds = args.grid.speeds(10.0)?;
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
    check_out_dir(&args.output)?;
    let runs = cases.len() * speeds.len() * args.seeds;
    let pb = bar(runs, "monte-carlo");
    let started = Instant::now();
    let points = monte_carlo(
        &cfg.model,
        cfg.integration,
        &cases,
        &spec,
        &speeds,
        args.seeds,
        args.seed,
        args.grid.duration.si(),
        args.grid.window.si(),
        &|| pb.inc(1),
    )?;
    pb.finish_and_clear();
    let secs = started.elapsed().as_secs_f64();
    let names: Vec<String> = cases.iter().map(|c| c.name.clone()).collect();
    let (shade, _) = band_shading(&cfg, args.grid.to.si());
    let out = &args.output;
    write_csv_file(&out.join("monte-carlo.csv"), |w| {
        write_monte_carlo_csv(w, &points)
    })?;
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
    write_text(
        &out.join("monte-carlo.svg"),
        &panels(&title, &mc_charts(&points, &names, &shade), 1),
    )?;
    let mut summary = format!(
        "{title}\n\n{:<15} {:>28} {:>28} {:>16}\n",
        "case", "largest median σ (N) @ mph", "largest p90 σ (N) @ mph", "max contact lost"
    );
    for n in &names {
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
        let lost = peak(&|p| p.contact_lost_percent.max);
        summary += &format!(
            "{:<15} {:>18.2} @{:>6.1} {:>18.2} @{:>6.1} {:>8.3} % @{:>5.1}\n",
            n, med.0, med.1, p90.0, p90.1, lost.0, lost.1
        );
    }
    write_text(&out.join("summary.txt"), &summary)?;
    print!("{summary}");
    eprintln!(
        "monte-carlo: {} cases × {} speeds × {} seeds × {} s in {:.1} s wall",
        cases.len(),
        speeds.len(),
        args.seeds,
        args.grid.duration.si(),
        secs
    );
    println!(
        "wrote {}/monte-carlo.csv, monte-carlo.svg, summary.txt",
        out.display()
    );
    Ok(())
}
