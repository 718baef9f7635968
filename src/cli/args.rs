//! Argument types shared by the commands, and small helpers.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use collector_hil::config::{Config, SweepParams, validate_sweep};
use collector_hil::report::output::write_atomically;
use collector_hil::units::{Quantity, parse_quantity};

#[derive(Args)]
pub struct ConfigArgs {
    /// Configuration file (hil-config/*.toml).
    #[arg(long, short, default_value = "hil-config/tacrv-1972.toml")]
    pub config: PathBuf,
    /// Override a configuration key before validation, e.g. `collector.damping_ratio=0.1`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
}

impl ConfigArgs {
    pub fn load(&self) -> Result<Config> {
        Ok(Config::load_with_overrides(&self.config, &self.overrides)?)
    }

    /// Load, with `--interface` (if given) replacing `hil.interface`.
    pub fn load_on(&self, interface: Option<String>) -> Result<Config> {
        let mut cfg = self.load()?;
        if let Some(i) = interface {
            cfg.hil.interface = i;
        }
        Ok(cfg)
    }
}

#[derive(Args)]
pub struct GridArgs {
    /// Lowest speed, with unit (default from the config's [sweep]).
    #[arg(long)]
    pub from: Option<String>,
    /// Highest speed, with unit.
    #[arg(long)]
    pub to: Option<String>,
    /// Speed increment, with unit.
    #[arg(long)]
    pub step: Option<String>,
    /// Simulated time per speed, with unit.
    #[arg(long)]
    pub duration: Option<String>,
    /// Final window for the amplitudes, with unit.
    #[arg(long)]
    pub window: Option<String>,
}

impl GridArgs {
    pub fn apply(&self, mut s: SweepParams) -> Result<SweepParams> {
        let q = |v: &Option<String>, kind: Quantity, name: &str, into: &mut f64| -> Result<()> {
            if let Some(text) = v {
                *into = parse_quantity(text, kind)
                    .map_err(|e| anyhow::anyhow!("--{name} {text}: {e}"))?;
            }
            Ok(())
        };
        q(&self.from, Quantity::Speed, "from", &mut s.from)?;
        q(&self.to, Quantity::Speed, "to", &mut s.to)?;
        q(&self.step, Quantity::Speed, "step", &mut s.step)?;
        q(&self.duration, Quantity::Time, "duration", &mut s.duration)?;
        q(&self.window, Quantity::Time, "window", &mut s.window)?;
        validate_sweep(&s).map_err(|(key, p)| anyhow::anyhow!("{key}: {p}"))?;
        Ok(s)
    }
}

/// Arguments of `analyze`.
#[derive(Args)]
pub struct AnalyzeArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Print JSON instead of text.
    #[arg(long)]
    pub json: bool,
    /// Highest speed considered (Mathieu range, eq 7 table).
    #[arg(long, default_value = "300 mph")]
    pub max_speed: String,
    /// Nominal speed of the tuned brush (eq 5).
    #[arg(long, default_value = "300 mph")]
    pub nominal_speed: String,
}

/// Arguments of `simulate`.
#[derive(Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Constant speed with unit (overrides the config's [run]).
    #[arg(long, conflicts_with = "profile")]
    pub speed: Option<String>,
    /// Speed profile CSV (time, speed with units in the header).
    #[arg(long)]
    pub profile: Option<PathBuf>,
    /// Simulated time with unit (default: [run].duration, or the profile's length).
    #[arg(long)]
    pub duration: Option<String>,
    /// Output CSV.
    #[arg(long, short, default_value = "out/simulate.csv")]
    pub output: PathBuf,
}

/// Arguments of `sweep`.
#[derive(Args)]
pub struct SweepArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    #[command(flatten)]
    pub grid: GridArgs,
    /// Output folder.
    #[arg(long, short, default_value = "out/sweep")]
    pub output: PathBuf,
    /// Write SI columns instead of the report's units.
    #[arg(long)]
    pub si: bool,
}

/// Arguments of `study`.
#[derive(Args)]
pub struct StudyArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    #[command(flatten)]
    pub grid: GridArgs,
    /// Only this parameter: rail-frequency, spring-rate, collector-weight, span.
    #[arg(long)]
    pub parameter: Option<String>,
    /// Output folder.
    #[arg(long, short, default_value = "out/study")]
    pub output: PathBuf,
}

/// Arguments of `run`.
#[derive(Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// CAN interface (overrides hil.interface); `inprocess` for no bus.
    #[arg(long)]
    pub interface: Option<String>,
    /// Write every tick's telemetry to this CSV.
    #[arg(long)]
    pub telemetry: Option<PathBuf>,
    /// Record the run into this folder: bus.log (candump), frames.csv, ticks.csv,
    /// ticks.mf4, manifest.json (docs/recording.md); `collector-hil replay DIR` re-runs it.
    #[arg(long, value_name = "DIR")]
    pub record: Option<PathBuf>,
    /// Stop after this many ticks.
    #[arg(long)]
    pub ticks: Option<u64>,
    #[command(flatten)]
    pub live: super::ctl::LiveArgs,
}

/// Arguments of `replay`.
#[derive(Args)]
pub struct ReplayArgs {
    /// The recording folder (`run --record DIR`).
    pub dir: PathBuf,
    /// Replay against this config instead of the recorded one.
    #[arg(long, short)]
    pub config: Option<PathBuf>,
    /// Override a key of the (recorded or given) config, e.g. `rails.natural_frequency="120 rad/s"`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Folder for replay.md, replay.json and the plots (default DIR/replay).
    #[arg(long, short)]
    pub output: Option<PathBuf>,
    /// Only re-judge DIR/ticks.csv against this scenario's (possibly changed) criteria; nothing is run.
    #[arg(long, conflicts_with_all = ["config", "overrides", "output"])]
    pub scenario: Option<PathBuf>,
}

/// Arguments of `check-config`.
#[derive(Args)]
pub struct CheckConfigArgs {
    /// Configuration file.
    pub file: PathBuf,
    /// Override a configuration key before validation.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
}

/// Arguments of `controller`.
#[derive(Args)]
pub struct ControllerArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// CAN interface (overrides hil.interface).
    #[arg(long)]
    pub interface: Option<String>,
    /// Skyhook damping coefficient, with unit.
    #[arg(long, default_value = "2000 N*s/m")]
    pub damping: String,
    /// Stop after this many periods.
    #[arg(long)]
    pub ticks: Option<u64>,
}

/// Arguments of `replay-profile`.
#[derive(Args)]
pub struct ReplayProfileArgs {
    /// Speed profile CSV (time, speed with units in the header).
    pub profile: PathBuf,
    #[command(flatten)]
    pub config: ConfigArgs,
    /// CAN interface (overrides hil.interface).
    #[arg(long)]
    pub interface: Option<String>,
    /// Frame rate.
    #[arg(long, default_value = "100 Hz")]
    pub rate: String,
}

/// Arguments of `demo`.
#[derive(Args)]
pub struct DemoArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Length of each run, with unit.
    #[arg(long, default_value = "20 s")]
    pub duration: String,
    /// Output folder.
    #[arg(long, short, default_value = "out/demo")]
    pub output: PathBuf,
}

/// Arguments of `bench-loop`.
#[derive(Args)]
pub struct BenchLoopArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Tick rate (overrides hil.rate; bus-load limits do not apply to the in-process bus).
    #[arg(long, default_value = "1 kHz")]
    pub rate: String,
    /// Ticks to run.
    #[arg(long, default_value_t = 10_000)]
    pub ticks: u64,
    /// Attach and exercise the live link (requests, telemetry, metrics) while measuring.
    #[arg(long)]
    pub live: bool,
}

/// Arguments of `dbc`.
#[derive(Args)]
pub struct DbcArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
}

/// Arguments of `reproduce`.
#[derive(Args)]
pub struct ReproduceArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    #[command(flatten)]
    pub grid: GridArgs,
    /// Output folder.
    #[arg(long, short, default_value = "out/report")]
    pub output: PathBuf,
    /// Skip the parametric study (16 more sweeps).
    #[arg(long)]
    pub no_study: bool,
}

pub fn progress(len: usize, what: &str) -> ProgressBar {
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

pub fn speed_arg(text: &str, name: &str) -> Result<f64> {
    parse_quantity(text, Quantity::Speed).map_err(|e| anyhow::anyhow!("--{name} {text}: {e}"))
}

pub fn write_text(path: &Path, text: &str) -> Result<()> {
    write_atomically(path, |w| w.write_all(text.as_bytes()))
        .with_context(|| format!("writing {}", path.display()))
}
