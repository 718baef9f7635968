//! Argument types shared by the commands, and small helpers.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result};
use clap::Args;
use indicatif::{ProgressBar, ProgressStyle};

use collector_hil::config::{Config, SweepParams, validate_sweep};
use collector_hil::hil::daemon::LiveOptions;
use collector_hil::hil::live::control::SocketSetting;
use collector_hil::offline::study::Parameter;
use collector_hil::report::output::write_atomically;
use collector_hil::units::{Damping, Duration, Rate, Sign, Speed};

/// Highest frame rate `replay-profile` sends at (the plant's own tick limit).
pub const MAX_FRAME_RATE_HZ: f64 = 10_000.0;

/// `--speed`-like arguments: a speed, zero or more.
pub fn speed(s: &str) -> Result<Speed, String> {
    Speed::parse_signed(s, Sign::NonNegative).map_err(|e| e.to_string())
}

/// Grid speeds (`--from`, `--to`, `--step`, `--max-speed`): greater than zero.
pub fn positive_speed(s: &str) -> Result<Speed, String> {
    Speed::parse_signed(s, Sign::Positive).map_err(|e| e.to_string())
}

/// Durations and windows: greater than zero.
pub fn duration(s: &str) -> Result<Duration, String> {
    Duration::parse_signed(s, Sign::Positive).map_err(|e| e.to_string())
}

/// Frame and tick rates: greater than zero, at most [`MAX_FRAME_RATE_HZ`].
pub fn rate(s: &str) -> Result<Rate, String> {
    let r = Rate::parse_signed(s, Sign::Positive).map_err(|e| e.to_string())?;
    if r.si() > MAX_FRAME_RATE_HZ {
        return Err(format!("must be at most {} kHz", MAX_FRAME_RATE_HZ / 1e3));
    }
    Ok(r)
}

/// Damping coefficients: zero or more.
pub fn damping(s: &str) -> Result<Damping, String> {
    Damping::parse_signed(s, Sign::NonNegative).map_err(|e| e.to_string())
}

/// SocketCAN interfaces on this machine (`/sys/class/net/*/type` = 280, ARPHRD_CAN).
pub fn can_interfaces() -> Vec<String> {
    let mut names: Vec<String> = std::fs::read_dir("/sys/class/net")
        .into_iter()
        .flatten()
        .flatten()
        .filter(|e| std::fs::read_to_string(e.path().join("type")).is_ok_and(|t| t.trim() == "280"))
        .filter_map(|e| e.file_name().into_string().ok())
        .collect();
    names.sort();
    names
}

/// `--interface`: `inprocess` or an existing SocketCAN interface; the error lists the valid ones.
/// A `--fault` value: the text form of `hil::fault` (docs/faults.md), checked as it is read.
pub fn fault(s: &str) -> Result<collector_hil::hil::fault::TimedFault, String> {
    collector_hil::hil::fault::TimedFault::parse(s).map_err(|e| e.to_string())
}

/// A CAN interface that exists here (or `inprocess`).
pub fn interface(s: &str) -> Result<String, String> {
    let cans = can_interfaces();
    if s == "inprocess" || cans.iter().any(|c| c == s) {
        return Ok(s.to_string());
    }
    let here = if cans.is_empty() {
        "none on this machine; create a virtual one with \
         `sudo ip link add dev vcan0 type vcan && sudo ip link set up vcan0`"
            .to_string()
    } else {
        cans.join(", ")
    };
    Err(format!(
        "`{s}` is neither `inprocess` (no bus, plant and controller in one process) \
         nor a SocketCAN interface (here: {here})"
    ))
}

/// The parameters of the study (Table 2), as named on the command line.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum ParameterArg {
    /// Rail first-mode natural frequency (fig 12).
    RailFrequency,
    /// Collector weight (fig 13).
    CollectorWeight,
    /// Collector-to-brush spring rate (fig 14).
    SpringRate,
    /// Rail span (fig 15).
    Span,
}

impl From<ParameterArg> for Parameter {
    fn from(p: ParameterArg) -> Parameter {
        match p {
            ParameterArg::RailFrequency => Parameter::RailFrequency,
            ParameterArg::CollectorWeight => Parameter::CollectorWeight,
            ParameterArg::SpringRate => Parameter::SpringRate,
            ParameterArg::Span => Parameter::Span,
        }
    }
}

/// `--config`: a file, or a name looked up in `.`, `./hil-config/`, `/etc/collector-hil/`
/// and the presets embedded in the binary.
pub fn config_path(s: &str) -> Result<PathBuf, collector_hil::config::presets::NotFound> {
    collector_hil::config::presets::locate(s)
}

#[derive(Args, Debug)]
pub struct ConfigArgs {
    /// Configuration: a file, or a name looked up in the current folder, ./hil-config/,
    /// /etc/collector-hil/, then the presets built in (tacrv-1972, closed-loop-demo,
    /// collector-sag, aerotrain-preload).
    #[arg(long, short, default_value = "tacrv-1972", value_parser = config_path)]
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

#[derive(Args, Debug)]
pub struct GridArgs {
    /// Lowest speed, with unit (default from the config's [sweep]).
    #[arg(long, value_parser = positive_speed)]
    pub from: Option<Speed>,
    /// Highest speed, with unit.
    #[arg(long, value_parser = positive_speed)]
    pub to: Option<Speed>,
    /// Speed increment, with unit.
    #[arg(long, value_parser = positive_speed)]
    pub step: Option<Speed>,
    /// Simulated time per speed, with unit.
    #[arg(long, value_parser = duration)]
    pub duration: Option<Duration>,
    /// Final window for the amplitudes, with unit.
    #[arg(long, value_parser = duration)]
    pub window: Option<Duration>,
}

impl GridArgs {
    /// The config's grid with the flags given here replacing its keys, checked as the config is.
    pub fn apply(&self, mut s: SweepParams) -> Result<SweepParams> {
        let flags = [
            (self.from.map(Speed::si), &mut s.from),
            (self.to.map(Speed::si), &mut s.to),
            (self.step.map(Speed::si), &mut s.step),
            (self.duration.map(Duration::si), &mut s.duration),
            (self.window.map(Duration::si), &mut s.window),
        ];
        for (v, into) in flags {
            if let Some(v) = v {
                *into = v;
            }
        }
        validate_sweep(&s).map_err(|(key, p)| {
            let name = key.trim_start_matches("sweep.");
            let given = match name {
                "from" => self.from.is_some(),
                "to" => self.to.is_some(),
                "step" => self.step.is_some(),
                "duration" => self.duration.is_some(),
                _ => self.window.is_some(),
            };
            // Name the flag the user typed, or the config key the value came from.
            if given {
                anyhow::anyhow!("--{name}: {}", p.replace("sweep.", "--"))
            } else {
                anyhow::anyhow!("{key} (from the config): {p}")
            }
        })?;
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
    #[arg(long, default_value = "300 mph", value_parser = positive_speed)]
    pub max_speed: Speed,
    /// Nominal speed of the tuned brush (eq 5).
    #[arg(long, default_value = "300 mph", value_parser = positive_speed)]
    pub nominal_speed: Speed,
}

/// Arguments of `simulate`.
#[derive(Args)]
pub struct SimulateArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Constant speed with unit (overrides the config's [run]).
    #[arg(long, conflicts_with = "profile", value_parser = speed)]
    pub speed: Option<Speed>,
    /// Speed profile CSV (time, speed with units in the header).
    #[arg(long)]
    pub profile: Option<PathBuf>,
    /// Simulated time with unit (default: [run].duration, or the profile's length).
    #[arg(long, value_parser = duration)]
    pub duration: Option<Duration>,
    /// Output CSV.
    #[arg(long, short, default_value = "out/simulate.csv")]
    pub output: PathBuf,
}

/// Arguments of `sweep`.
#[derive(Args, Debug)]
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
    #[command(flatten)]
    pub shard: super::shard::ShardArgs,
}

/// Arguments of `study`.
#[derive(Args, Debug)]
pub struct StudyArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    #[command(flatten)]
    pub grid: GridArgs,
    /// Only this parameter (default: all four).
    #[arg(long, value_enum)]
    pub parameter: Option<ParameterArg>,
    /// Output folder.
    #[arg(long, short, default_value = "out/study")]
    pub output: PathBuf,
    #[command(flatten)]
    pub shard: super::shard::ShardArgs,
}

/// Arguments of `run`.
#[derive(Args)]
pub struct RunArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// CAN interface (overrides hil.interface); `inprocess` for no bus.
    #[arg(long, value_parser = interface)]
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
    /// Insert a fault (repeatable), e.g. 'drop message=PlantMotion at=5s for=500ms'
    /// (docs/faults.md); entry i is fault id i.
    #[arg(long = "fault", value_name = "FAULT", value_parser = fault)]
    pub faults: Vec<collector_hil::hil::fault::TimedFault>,
    /// Run the reference controller in this process, at the bus's other end (the
    /// in-process bus's peer or a second socket): it answers each PlantMotion frame at
    /// once with Counter = PlantForces.Tick (low 8 bits), skyhook 2000 N*s/m.
    #[arg(long, value_parser = ["reference"])]
    pub controller: Option<String>,
    /// Print the command round trip at the end: PlantForces out to the DamperCommand whose
    /// Counter echoes its tick taken (needs an echoing controller: --controller reference
    /// or `controller --echo-tick`).
    #[arg(long)]
    pub round_trip: bool,
    #[command(flatten)]
    pub live: LiveArgs,
}

/// Arguments of `replay`.
#[derive(Args)]
pub struct ReplayArgs {
    /// The recording folder (`run --record DIR`).
    pub dir: PathBuf,
    /// Replay against this config (a file or a preset name) instead of the recorded one.
    #[arg(long, short, value_parser = config_path)]
    pub config: Option<PathBuf>,
    /// Override a key of the (recorded or given) config, e.g. `rails.natural_frequency="120 rad/s"`.
    #[arg(long = "set", value_name = "KEY=VALUE")]
    pub overrides: Vec<String>,
    /// Folder for what replay writes (replay.md, replay.json and the plots; with
    /// `--scenario` summary.json, junit.xml, report.html); default out/replay/NAME, never DIR.
    #[arg(long, short)]
    pub output: Option<PathBuf>,
    /// Re-judge the recorded ticks against this scenario's (possibly changed) criteria,
    /// once DIR verifies and replays identical.
    #[arg(long, conflicts_with_all = ["config", "overrides"])]
    pub scenario: Option<PathBuf>,
    /// Read DIR without checking its files against the manifest's sizes and hashes (a
    /// recording that was never closed); everything printed then says UNVERIFIED.
    #[arg(long)]
    pub no_verify: bool,
}

/// Arguments of `check-config`.
#[derive(Args)]
pub struct CheckConfigArgs {
    /// Configuration: a file or a preset name (as `--config`).
    #[arg(value_parser = config_path)]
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
    #[arg(long, value_parser = interface)]
    pub interface: Option<String>,
    /// Skyhook damping coefficient, with unit.
    #[arg(long, default_value = "2000 N*s/m", value_parser = damping)]
    pub damping: Damping,
    /// Stop after this many periods (with --echo-tick: commands).
    #[arg(long)]
    pub ticks: Option<u64>,
    /// Answer each PlantMotion frame at once (no clock of its own) with Counter = the low 8
    /// bits of that tick's PlantForces.Tick, for `run --round-trip` on the other end.
    #[arg(long)]
    pub echo_tick: bool,
}

/// Arguments of `replay-profile`.
#[derive(Args)]
pub struct ReplayProfileArgs {
    /// Speed profile CSV (time, speed with units in the header).
    pub profile: PathBuf,
    #[command(flatten)]
    pub config: ConfigArgs,
    /// CAN interface (overrides hil.interface).
    #[arg(long, value_parser = interface)]
    pub interface: Option<String>,
    /// Frame rate (at most 10 kHz).
    #[arg(long, default_value = "100 Hz", value_parser = rate)]
    pub rate: Rate,
}

/// Arguments of `demo`.
#[derive(Args)]
pub struct DemoArgs {
    #[command(flatten)]
    pub config: ConfigArgs,
    /// Length of each run, with unit.
    #[arg(long, default_value = "20 s", value_parser = duration)]
    pub duration: Duration,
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
    #[arg(long, default_value = "1 kHz", value_parser = rate)]
    pub rate: Rate,
    /// Ticks to run.
    #[arg(long, default_value_t = 10_000)]
    pub ticks: u64,
    /// Attach and exercise the live link (requests, telemetry, metrics) while measuring.
    #[arg(long)]
    pub live: bool,
    /// Run with a fault (repeatable), the `run --fault` text form, e.g.
    /// 'noise signal=PlantMotion.CollectorVel sigma=5 seed=1' (docs/faults.md).
    #[arg(long = "fault", value_name = "FAULT", value_parser = fault)]
    pub faults: Vec<collector_hil::hil::fault::TimedFault>,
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

/// Fail before running if the output folder `dir` cannot be written, naming it.
pub fn check_out_dir(dir: &Path) -> Result<()> {
    collector_hil::report::output::check_writable_dir(dir)
        .with_context(|| format!("output folder {}: cannot write there", dir.display()))
}

/// Fail before running if the output file `path` cannot be written, naming it.
pub fn check_out_file(path: &Path) -> Result<()> {
    collector_hil::report::output::check_writable_file(path)
        .with_context(|| format!("output file {}: cannot write there", path.display()))
}

pub fn write_text(path: &Path, text: &str) -> Result<()> {
    write_atomically(path, |w| w.write_all(text.as_bytes()))
        .with_context(|| format!("writing {}", path.display()))
}

/// Live operation of `run`: dashboard and metrics (the control socket is `hil.control_socket`).
#[derive(Args)]
pub struct LiveArgs {
    /// Serve the web dashboard here (loopback unless hil.http_allow_remote), e.g. 127.0.0.1:8080.
    #[arg(long, value_name = "ADDR:PORT")]
    pub http: Option<std::net::SocketAddr>,
    /// Serve Prometheus metrics at /metrics here, e.g. 127.0.0.1:9100.
    #[arg(long, value_name = "ADDR:PORT")]
    pub metrics: Option<std::net::SocketAddr>,
    /// Also accept requests whose Host header is HOST (or HOST:PORT; without a port, the
    /// bound one), e.g. a name this machine has on the lab network; repeatable. The bound
    /// address (and localhost for a loopback bind) is always accepted, others get 421.
    #[arg(long = "http-allow-host", value_name = "HOST[:PORT]")]
    pub http_allow_host: Vec<String>,
    /// Dashboard `/events` readers served at once (more get 503).
    #[arg(long, value_name = "N", default_value_t = collector_hil::hil::live::http::MAX_EVENT_READERS)]
    pub http_max_event_readers: usize,
    /// Connections each of the dashboard and metrics servers takes at once (more get 503).
    #[arg(long, value_name = "N", default_value_t = collector_hil::hil::live::http::MAX_CONNECTIONS)]
    pub http_max_connections: usize,
}

impl LiveArgs {
    /// The daemon's live options for `cfg`, loaded from `args`: parameter changes are
    /// validated against the text `cfg` was loaded from, with its overrides plus the live ones.
    pub fn options(&self, args: &ConfigArgs, cfg: &Config) -> LiveOptions {
        let validator = Box::new(cfg.live_validator());
        LiveOptions {
            control_socket: cfg.hil.control_socket.path(),
            control_socket_required: matches!(cfg.hil.control_socket, SocketSetting::Path(_)),
            http: self.http,
            metrics: self.metrics,
            allow_remote: cfg.hil.http_allow_remote,
            http_limits: collector_hil::hil::live::http::HttpLimits {
                allowed_hosts: self.http_allow_host.clone(),
                max_connections: self.http_max_connections,
                max_event_readers: self.http_max_event_readers,
                avoid_cpu: cfg.hil.cpu,
            },
            validator: Some(validator),
            config_name: args.config.display().to_string(),
            record: Default::default(),
        }
    }
}
