//! `collector-hil test`: run scenarios one after the other, live progress, verdict table,
//! report folders; exit status by outcome (see [`TEST_EXIT_CODES`]).

use std::io::{IsTerminal as _, Write as _};
use std::path::PathBuf;
use std::time::Duration;

use anyhow::{Context, Result};

use collector_hil::scenario::outcome::{EXIT_PASS, suite_exit_code};
use collector_hil::scenario::output::write_outputs;
use collector_hil::scenario::run::{Controller, LiveServe, Progress, TestOptions, run_scenario};
use collector_hil::scenario::{Outcome, Scenario};
use collector_hil::units::{Kind, MPH, parse_quantity};

/// The exit status of `test` and `replay --scenario`, as `--help` shows it.
pub const TEST_EXIT_CODES: &str = "Exit status: 0 every scenario PASS; 1 a criterion FAILed; \
2 usage or configuration error; 3 INCONCLUSIVE (the run was not real-time faithful: overruns \
or skipped ticks above the scenario's realtime_tolerance, default 0.1 % of the ticks; or the \
evidence is incomplete; or speed = \"bus\" and no SpeedCommand arrived); 4 ABORTED (a signal \
ended the suite); 5 LOCK-STEP MISS (every criterion passed, but ticks ran without their \
command). Across scenarios the strongest decides: ABORTED > FAIL > LOCK-STEP MISS > INCONCLUSIVE > PASS (docs/scenarios.md).";

/// The verdicts were not all PASS: the exit status and one line per scenario that was not
/// (the tables are already printed).
#[derive(Debug)]
pub struct CriteriaFailed {
    /// Exit status (`collector_hil::scenario::outcome::EXIT_*`).
    pub code: u8,
    /// `scenario: OUTCOME: reason`, one per scenario that did not pass.
    pub lines: Vec<String>,
}

impl std::fmt::Display for CriteriaFailed {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}", self.lines.join("\n"))
    }
}

impl std::error::Error for CriteriaFailed {}

pub(super) fn conclude(outcomes: &[(String, Outcome)]) -> Result<()> {
    let code = suite_exit_code(outcomes.iter().map(|(_, o)| o));
    if code == EXIT_PASS {
        return Ok(());
    }
    Err(CriteriaFailed {
        code,
        lines: outcomes
            .iter()
            .filter(|(_, o)| *o != Outcome::Pass)
            .map(|(n, o)| format!("{n}: {}: {}", o.label(), o.reason()))
            .collect(),
    }
    .into())
}

/// Arguments of `test`.
#[derive(clap::Args)]
#[command(after_help = TEST_EXIT_CODES)]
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
    /// Lock-step: wait per tick before counting a miss, with unit (up to 60 s; far above the
    /// host's scheduling delays when a miss must be the controller's).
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
        Some(c) => Controller::parse(c)?,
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
    // Every folder before the first run: no scenario's evidence may replace another's,
    // nor a recording `test` did not make.
    let dirs = collector_hil::scenario::folders::output_folders(&a.output, &scenarios)?;
    let opts = TestOptions {
        interface: a.interface.clone(),
        controller,
        lockstep: a.lockstep,
        lockstep_timeout: Duration::from_secs_f64(timeout.max(1e-3)),
        record_dir: None,
        live: None,
        stop: Some(collector_hil::hil::signals::stop_flag()?),
        reference_on_thread: false,
    };
    let on_terminal = std::io::stderr().is_terminal();
    let mut summary = Vec::new();
    let mut outcomes: Vec<(String, Outcome)> = Vec::new();
    for (k, (sc, dir)) in scenarios.iter().zip(dirs).enumerate() {
        if k > 0 && !a.lockstep {
            settle_unless_stopped(Duration::from_secs_f64(settle.unwrap_or(sc.settle)));
        }
        if collector_hil::hil::signals::stop_requested() {
            println!(
                "\n== {} — ABORTED (not started: a signal stopped the test)",
                sc.name
            );
            let o = Outcome::Aborted {
                signal: "a signal (SIGINT, SIGTERM or SIGHUP) before it started".into(),
                ticks: 0,
                expected: sc.ticks(),
            };
            summary.push((sc.name.clone(), o.label(), 0, 0));
            outcomes.push((sc.name.clone(), o));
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
        let mut outcome = run_scenario(sc, &opts, Some(progress))
            .with_context(|| format!("running {}", sc.source.display()))?;
        if on_terminal {
            eprintln!();
        }
        // A full disk must not lose the verdict: it is printed whatever the files do.
        let written = write_outputs(&dir, sc, &outcome.verdict, &outcome.info, &outcome.samples);
        if let Err(e) = &written {
            outcome.verdict.set_evidence_incomplete(format!(
                "the verdict files could not be written into {} ({e})",
                dir.display()
            ));
        }
        let v = &outcome.verdict;
        println!(
            "\n== {} — {} ({} ticks, {:.1} s plant time in {:.1} s wall, real-time factor {:.2}{})",
            sc.name,
            v.outcome.label(),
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
        if let Err(e) = &written {
            println!(
                "warning: junit.xml, summary.json or report.html NOT WRITTEN into {}: {e}; the verdict above stands",
                dir.display()
            );
        }
        println!(
            "report: {}  (recording in the same folder: collector-hil replay {})",
            dir.join("report.html").display(),
            dir.display()
        );
        summary.push((
            sc.name.clone(),
            v.outcome.label(),
            v.rows.len(),
            v.failed().len(),
        ));
        outcomes.push((sc.name.clone(), v.outcome.clone()));
    }
    println!("\n== summary");
    for (name, label, n, f) in &summary {
        println!("{name:<40} {label}  ({n} criteria, {f} failed)");
    }
    conclude(&outcomes)
}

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
