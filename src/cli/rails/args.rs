//! The flags of `compare-rails` and `monte-carlo` and their value parsers.

use std::path::PathBuf;

use anyhow::Result;
use clap::Args;

use collector_hil::model::rail::irregularity::Psd;
use collector_hil::offline::rail_setup;
use collector_hil::units::{Duration, Length, Sign, Speed};

use crate::cli::args::{ConfigArgs, duration, positive_speed};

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
    pub(super) fn name(self) -> &'static str {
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
    rail_setup::parse_psd(s)
}

/// `--correlation`: a coefficient within 0..=1, refused by name otherwise.
fn correlation(s: &str) -> Result<f64, String> {
    let r: f64 = s
        .trim()
        .parse()
        .map_err(|_| format!("`{s}`: expected a number within 0..=1"))?;
    rail_setup::check_correlation(r)
}

/// The window shared by both commands.
#[derive(Args, Debug)]
pub struct WindowArgs {
    /// Spans kept behind the collector's span (default: the config's [rail_model], else
    /// the continuous-rail default, 23).
    #[arg(long)]
    pub behind: Option<usize>,
    /// Spans kept ahead of the collector's span (default: the config's [rail_model], else
    /// the continuous-rail default, 24).
    #[arg(long)]
    pub ahead: Option<usize>,
    /// Continuous rail: beam elements per span (default: the config's, else 8).
    #[arg(long)]
    pub elements_per_span: Option<usize>,
    /// Continuous rail: a rail joint every K supports (default: the config's, else welded).
    #[arg(long, value_name = "K")]
    pub joint_every: Option<usize>,
    /// Two-collector cases: the second collector's distance behind the first, with unit
    /// (default: the config's, else 2.5 spans).
    #[arg(long, value_parser = positive_length)]
    pub spacing: Option<Length>,
}

/// The speed grid shared by both commands.
#[derive(Args, Debug)]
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
    pub(super) fn speeds(&self, default_step: f64) -> Result<Vec<f64>> {
        Ok(rail_setup::rail_speeds(
            self.from.si(),
            self.to.si(),
            self.step.map_or(default_step, Speed::si),
            self.duration.si(),
            self.window.si(),
        )?)
    }
}

/// Arguments of `compare-rails`.
#[derive(Args, Debug)]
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
    #[command(flatten)]
    pub shard: crate::cli::shard::ShardArgs,
}

/// Arguments of `monte-carlo`.
#[derive(Args, Debug)]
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
    #[command(flatten)]
    pub shard: crate::cli::shard::ShardArgs,
}
