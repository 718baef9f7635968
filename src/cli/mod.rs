//! The `collector-hil` command line: clap types, one function per command, exit codes.
//! The only place that uses `anyhow`.

mod args;
mod ctl;
mod fmu;
mod hil;
mod merge;
mod offline;
mod rails;
mod replay;
mod scenario;
mod shard;
mod study_out;
mod sweep_out;

use std::process::ExitCode;

use anyhow::Result;
use clap::{Parser, Subcommand};

use args::*;

#[derive(Parser)]
#[command(
    name = "collector-hil",
    version,
    about = "Power-rail current collector plant emulator (1972 report model)"
)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
    /// Log format: `auto` is journald under systemd, colour text on a terminal, plain text otherwise.
    #[arg(long, global = true, value_enum, default_value_t = LogFormat::Auto)]
    log_format: LogFormat,
}

#[derive(Subcommand)]
pub enum Command {
    /// The report's analytic results for a config: frequencies, eigenvalues, bands, Mathieu a/b, tuned brush.
    Analyze(AnalyzeArgs),
    /// One run at constant speed or through a speed profile, written as a CSV time series.
    Simulate(SimulateArgs),
    /// Speed sweep (report figs 9–11): amplitude and dc offset versus speed, CSV and SVG.
    Sweep(SweepArgs),
    /// Parametric study of Table 2 (figs 12–15): resonant speed versus each parameter.
    Study(StudyArgs),
    /// Run the plant in real time on the configured CAN interface until SIGINT/SIGTERM.
    Run(RunArgs),
    /// Re-run a recording (`run --record DIR`) offline and compare every output frame with
    /// it; with `--config`/`--set`, the same inputs against changed parameters, side by side.
    Replay(ReplayArgs),
    /// Talk to a running plant through its control socket (docs/control.md).
    Ctl(ctl::CtlArgs),
    /// Validate a config and print the derived figures (bus load, RK4 margin, ticks) without running.
    CheckConfig(CheckConfigArgs),
    /// Reference controller: skyhook damping force −c·CollectorVel over CAN.
    Controller(ControllerArgs),
    /// Play a speed profile CSV as SpeedCommand frames.
    ReplayProfile(ReplayProfileArgs),
    /// Closed-loop demo: plant + reference controller at 1 kHz through a speed profile, passive vs controlled.
    Demo(DemoArgs),
    /// Loop timing benchmark (cyclictest-style): wake-up latency and tick compute time.
    BenchLoop(BenchLoopArgs),
    /// Print the DBC of the CAN contract for a config's ids and rate (for the default
    /// config this is hil-config/collector-hil.dbc).
    Dbc(DbcArgs),
    /// Test a controller: run scenarios (hil-config/scenarios/*.toml), verdict table, report folders.
    Test(scenario::TestArgs),
    /// Reproduce the report in one go: analyze, sweeps (undamped, damped, rail damping only), study.
    Reproduce(ReproduceArgs),
    /// Single span versus spans ahead and continuous rail, one and two collectors, over a
    /// speed range: amplitudes and contact-force statistics side by side (CSV, SVG, summary).
    CompareRails(rails::CompareRailsArgs),
    /// Monte Carlo over random rail irregularity: N seeds per speed, bands of the
    /// contact-force statistics versus speed (CSV, SVG, summary), parallel over cores.
    MonteCarlo(rails::MonteCarloArgs),
    /// Join the parts of a sharded sweep, study, compare-rails or monte-carlo (`--shard
    /// K/N`) into the files the unsharded run writes (docs/cluster.md).
    Merge(merge::MergeArgs),
    /// The plant of a config as an FMI 3.0 co-simulation FMU (.fmu) for fmpy, Simulink,
    /// OpenModelica and other importers (docs/fmu.md).
    Fmu(fmu::FmuArgs),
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

/// Let a closed stdout (`| head`) end the process quietly, as it does other Unix tools.
///
/// Rust ignores SIGPIPE so that a write to a hung-up socket returns EPIPE; the
/// commands that serve the control socket, the dashboard or the metrics must keep
/// that, or one client going away would kill the plant. Output files are written
/// through a temporary and a rename, so being stopped mid-way leaves no torn file.
fn die_on_closed_stdout() {
    // SAFETY: plain syscall with constants; a process-wide disposition, no handler.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

impl Command {
    /// The command only computes and prints or writes files: it serves no socket.
    fn prints_only(&self) -> bool {
        // Exhaustive on purpose: a new command has to decide.
        match self {
            Command::Analyze(_)
            | Command::Simulate(_)
            | Command::Sweep(_)
            | Command::Study(_)
            | Command::Reproduce(_)
            | Command::Replay(_)
            | Command::CheckConfig(_)
            | Command::Dbc(_)
            | Command::CompareRails(_)
            | Command::MonteCarlo(_)
            | Command::Merge(_) => true,
            Command::Fmu(_) => true,
            // `ctl` talks to the plant first and restores the default itself before it
            // prints (see `ctl::ctl`).
            Command::Ctl(_) => false,
            Command::Run(_)
            | Command::Controller(_)
            | Command::ReplayProfile(_)
            | Command::Demo(_)
            | Command::BenchLoop(_)
            | Command::Test(_) => false,
        }
    }
}

impl Command {
    /// The command ends cleanly on SIGINT, SIGTERM and SIGHUP (its loop stops, its files
    /// are closed complete, its summary printed); the others keep the default action.
    fn stops_on_signal(&self) -> bool {
        matches!(
            self,
            Command::Run(_) | Command::Controller(_) | Command::ReplayProfile(_) | Command::Test(_)
        )
    }
}

fn run(cli: Cli) -> Result<()> {
    if cli.command.prints_only() {
        die_on_closed_stdout();
    }
    match cli.command {
        Command::Analyze(a) => offline::analyze(a),
        Command::Simulate(a) => offline::simulate(a),
        Command::Sweep(a) => offline::sweep(a),
        Command::Study(a) => offline::study(a),
        Command::Reproduce(a) => offline::reproduce(a),
        Command::Run(a) => hil::run(a),
        Command::Replay(a) => replay::replay(a),
        Command::Ctl(a) => ctl::ctl(a),
        Command::CheckConfig(a) => hil::check_config(a),
        Command::Controller(a) => hil::controller(a),
        Command::ReplayProfile(a) => hil::replay_profile(a),
        Command::Demo(a) => hil::demo(a),
        Command::BenchLoop(a) => hil::bench_loop(a),
        Command::Dbc(a) => hil::dbc(a),
        Command::Test(a) => scenario::test(a),
        Command::CompareRails(a) => rails::compare_rails(a),
        Command::MonteCarlo(a) => rails::monte_carlo_cmd(a),
        Command::Merge(a) => merge::merge(a),
        Command::Fmu(a) => fmu::fmu(a),
    }
}

/// Parse arguments, install logging, run the command; errors exit 2, verdicts by outcome
/// (`test`: 1 fail, 3 inconclusive, 4 aborted, 5 lock-step miss).
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    // Before anything else: a signal during start-up must still end the run cleanly.
    if cli.command.stops_on_signal()
        && let Err(e) = collector_hil::hil::signals::stop_flag()
    {
        eprintln!("error: installing the SIGINT/SIGTERM/SIGHUP handler: {e}");
        return ExitCode::from(2);
    }
    if let Err(e) = init_logging(cli.log_format) {
        eprintln!("error: {e:#}");
        return ExitCode::from(2);
    }
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        // A replay that differs is a finding, not a usage error.
        Err(e) if e.downcast_ref::<replay::ReplayDiffers>().is_some() => {
            eprintln!("{e:#}");
            ExitCode::from(1)
        }
        Err(e) if e.downcast_ref::<scenario::CriteriaFailed>().is_some() => {
            eprintln!("{e}");
            ExitCode::from(
                e.downcast_ref::<scenario::CriteriaFailed>()
                    .map_or(1, |c| c.code),
            )
        }
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
