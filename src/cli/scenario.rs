//! `collector-hil test`: run scenarios one after the other, live progress, verdict table,
//! report folders; exit 0 all pass, 1 a criterion failed, 2 usage/config error.

use std::io::{IsTerminal as _, Write as _};
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result};

use collector_hil::scenario::Scenario;
use collector_hil::scenario::output::write_outputs;
use collector_hil::scenario::run::{Controller, LiveServe, Progress, TestOptions, run_scenario};
use collector_hil::units::{MPH, Quantity as Kind, parse_quantity};

/// A criterion failed (exit status 1; the table is already printed).
#[derive(Debug)]
pub struct CriteriaFailed(pub Vec<String>);

impl std::fmt::Display for CriteriaFailed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "criteria failed: {}", self.0.join(", "))
    }
}

impl std::error::Error for CriteriaFailed {}

/// Arguments of `test`.
#[derive(clap::Args)]
pub struct TestArgs {
    /// Scenario files (hil-config/scenarios/*.toml), run in this order.
    #[arg(required = true)]
    scenarios: Vec<PathBuf>,
    /// CAN interface: vcan0, can0, … or `inprocess` (default: the plant config's hil.interface).
    #[arg(long)]
    interface: Option<String>,
    /// Device under test started by `test` itself: `reference` or `reference:GAIN` (skyhook, N*s/m).
    /// Without it, whatever controller is on the bus is tested.
    #[arg(long)]
    controller: Option<String>,
    /// Lock-step (software in the loop): each tick waits for the controller's command, simulated clock.
    #[arg(long)]
    lockstep: bool,
    /// Lock-step: wait per tick before counting a miss, with unit.
    #[arg(long, default_value = "200 ms")]
    lockstep_timeout: String,
    /// Settle time between scenarios, with unit (default: each scenario's `settle`, 1 s).
    #[arg(long)]
    settle: Option<String>,
    /// Output folder: one sub-folder per scenario.
    #[arg(long, short, default_value = "out/test")]
    output: PathBuf,
    /// Serve the control socket here while each scenario runs (`ctl --socket PATH`).
    #[arg(long, value_name = "PATH")]
    control_socket: Option<PathBuf>,
    /// Serve the web dashboard here while each scenario runs, e.g. 127.0.0.1:8080.
    #[arg(long, value_name = "ADDR:PORT")]
    http: Option<std::net::SocketAddr>,
    /// Serve Prometheus metrics at /metrics here while each scenario runs.
    #[arg(long, value_name = "ADDR:PORT")]
    metrics: Option<std::net::SocketAddr>,
}

/// Wall time between progress lines when stderr is not a terminal (a log), s.
///
/// A log cannot take a line redrawn with `\r` four times a second (it became one 4 KB
/// line per scenario); an occasional plain line still shows that a slow real-time run is
/// alive, as CI systems stop jobs that stay silent. Lock-step runs mostly end before one.
const PLAIN_PROGRESS_EVERY_S: f64 = 10.0;

fn time_arg(text: &str, name: &str) -> Result<f64> {
    let t =
        parse_quantity(text, Kind::Time).map_err(|e| anyhow::anyhow!("--{name} {text}: {e}"))?;
    anyhow::ensure!(
        (0.0..=60.0).contains(&t),
        "--{name} {text}: must be within 0 s ..= 60 s"
    );
    Ok(t)
}

/// `test`.
pub fn test(a: TestArgs) -> Result<()> {
    let controller = match &a.controller {
        Some(c) => Controller::parse(c).map_err(anyhow::Error::msg)?,
        None => Controller::External,
    };
    let timeout = time_arg(&a.lockstep_timeout, "lockstep-timeout")?;
    let settle = a
        .settle
        .as_deref()
        .map(|s| time_arg(s, "settle"))
        .transpose()?;
    // Load every scenario first: a bad file stops before anything runs.
    let scenarios: Vec<Scenario> = a
        .scenarios
        .iter()
        .map(|p| Scenario::load(p))
        .collect::<Result<_, _>>()?;
    let opts = TestOptions {
        interface: a.interface.clone(),
        controller,
        lockstep: a.lockstep,
        lockstep_timeout: Duration::from_secs_f64(timeout.max(1e-3)),
        record_dir: None,
        live: None,
        stop: Some(collector_hil::hil::signals::stop_flag()?),
    };
    let on_terminal = std::io::stderr().is_terminal();
    let mut summary = Vec::new();
    let mut failed = Vec::new();
    let mut aborted = false;
    for (k, sc) in scenarios.iter().enumerate() {
        if k > 0 && !a.lockstep {
            settle_unless_stopped(Duration::from_secs_f64(settle.unwrap_or(sc.settle)));
        }
        if collector_hil::hil::signals::stop_requested() {
            println!(
                "\n== {} — ABORTED (not started: a signal stopped the test)",
                sc.name
            );
            summary.push((sc.name.clone(), false, 0, 0));
            aborted = true;
            continue;
        }
        let mut next_plain_line_s = PLAIN_PROGRESS_EVERY_S;
        let progress = Box::new(move |p: &Progress| {
            let line = format!(
                "{}: {:6.2}/{:.2} s  {:6.1} mph  |Yc| max {:6.2} mm  {}  {:5.1} s wall",
                p.scenario,
                p.time_s,
                p.duration_s,
                p.speed_m_per_s / MPH,
                p.max_disp_m * 1e3,
                if p.stale {
                    "PASSIVE (no commands)"
                } else {
                    "commanded           "
                },
                p.wall_s
            );
            let mut e = std::io::stderr().lock();
            if on_terminal {
                let _ = write!(e, "\r{line} ");
                let _ = e.flush();
            } else if p.wall_s >= next_plain_line_s {
                next_plain_line_s = p.wall_s + PLAIN_PROGRESS_EVERY_S;
                let _ = writeln!(e, "{line}");
            }
        });
        let dir = a.output.join(&sc.name);
        let live =
            (a.control_socket.is_some() || a.http.is_some() || a.metrics.is_some()).then(|| {
                LiveServe {
                    control_socket: a.control_socket.clone(),
                    http: a.http,
                    metrics: a.metrics,
                    allow_remote: sc.config.hil.http_allow_remote,
                }
            });
        let opts = TestOptions {
            record_dir: Some(dir.clone()),
            live,
            ..opts.clone()
        };
        let outcome = run_scenario(sc, &opts, Some(progress))
            .with_context(|| format!("running {}", sc.source.display()))?;
        if on_terminal {
            eprintln!();
        }
        write_outputs(&dir, sc, &outcome.verdict, &outcome.info, &outcome.samples)
            .with_context(|| format!("writing {}", dir.display()))?;
        let v = &outcome.verdict;
        let stopped = outcome.ended == collector_hil::hil::session::Ended::Stopped;
        aborted |= stopped;
        println!(
            "\n== {} — {} ({} ticks, {:.1} s plant time in {:.1} s wall, real-time factor {:.2}{})",
            sc.name,
            if stopped {
                "ABORTED"
            } else if v.passed() {
                "PASS"
            } else {
                "FAIL"
            },
            outcome.info.ticks,
            outcome.info.sim_seconds,
            outcome.info.wall_seconds,
            outcome.info.realtime_factor,
            if a.lockstep {
                format!(", lock-step misses {}", outcome.info.lockstep_misses)
            } else {
                String::new()
            }
        );
        print!("{}", v.table());
        println!(
            "report: {}  (recording in the same folder: collector-hil replay {})",
            dir.join("report.html").display(),
            dir.display()
        );
        summary.push((sc.name.clone(), v.passed(), v.rows.len(), v.failed().len()));
        failed.extend(v.failed().iter().map(|f| format!("{}: {f}", sc.name)));
    }
    println!("\n== summary");
    for (name, pass, n, f) in &summary {
        println!(
            "{:<40} {}  ({} criteria, {} failed)",
            name,
            if *pass { "PASS" } else { "FAIL" },
            n,
            f
        );
    }
    if aborted {
        Err(TestAborted.into())
    } else if failed.is_empty() {
        Ok(())
    } else {
        Err(CriteriaFailed(failed).into())
    }
}

/// A signal stopped `test`: the scenario in progress was judged ABORTED, later ones not run.
#[derive(Debug, thiserror::Error)]
#[error(
    "test ABORTED by a signal: the scenario in progress was cut short, later scenarios not run"
)]
pub struct TestAborted;

/// Sleep `d` (the settle time between scenarios), returning early on a signal.
fn settle_unless_stopped(d: Duration) {
    let end = std::time::Instant::now() + d;
    while !collector_hil::hil::signals::stop_requested() {
        let now = std::time::Instant::now();
        if now >= end {
            return;
        }
        std::thread::sleep((end - now).min(Duration::from_millis(20)));
    }
}
