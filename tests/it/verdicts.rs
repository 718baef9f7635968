//! Verdict outcomes beyond PASS and FAIL, and what every output says about them:
//! INCONCLUSIVE when a real-time run was not faithful (figures fed to the judge, so the
//! test does not depend on host speed) or the evidence is incomplete, ABORTED, LOCK-STEP
//! MISS; the exit status of `test` agreeing with summary.json; a fault test's report
//! showing its faults.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use collector_hil::scenario::output::write_outputs;
use collector_hil::scenario::run::{Controller, RunOutcome, TestOptions, run_scenario};
use collector_hil::scenario::{Inconclusive, Outcome, RunTiming, Scenario};

fn root() -> &'static Path {
    Path::new(env!("CARGO_MANIFEST_DIR"))
}

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_collector-hil"));
    c.current_dir(root());
    c
}

/// A 3 s dwell at the resonance with a stale-time criterion (fails passive) and a loose
/// displacement one (passes either way); `extra` goes on top of the file.
fn short_scenario(dir: &Path, extra: &str) -> PathBuf {
    let path = dir.join("short-dwell.toml");
    let cfg = root().join("hil-config/closed-loop-demo.toml");
    std::fs::write(
        &path,
        format!(
            "{extra}\nconfig = {:?}\nspeed = \"52.5 mph\"\nduration = \"3 s\"\n\
             [[criterion]]\nquantity = \"collector_displacement_max\"\nlimit = \"500 mm\"\n\
             [[criterion]]\nquantity = \"stale_command_time\"\nfrom = \"0.5 s\"\nlimit = \"0 s\"\n",
            cfg.display().to_string()
        ),
    )
    .unwrap();
    path
}

fn lockstep_run(sc: &Scenario, controller: Controller) -> RunOutcome {
    let opts = TestOptions {
        interface: Some("inprocess".into()),
        controller,
        lockstep: true,
        lockstep_timeout: match controller {
            Controller::External => Duration::from_millis(5),
            // Far above any scheduling delay: a miss must not depend on host speed.
            Controller::Reference { .. } => Duration::from_secs(10),
        },
        record_dir: None,
        live: None,
        stop: None,
        reference_on_thread: false,
    };
    run_scenario(sc, &opts, None).unwrap()
}

/// The figures of the loaded-host run of the issue, scaled to `ticks`.
fn loaded_host(ticks: u64) -> RunTiming {
    RunTiming {
        lockstep: false,
        ticks,
        overruns: 787 * ticks / 20_000,
        skipped_ticks: 1430 * ticks / 20_000,
        latency_p50_us: Some(12.0),
        latency_p99_us: Some(900.0),
        latency_max_us: Some(41_000.0),
        compute_p50_us: Some(3.0),
        compute_p99_us: Some(20.0),
        compute_max_us: Some(300.0),
        ..RunTiming::default()
    }
}

fn read(dir: &Path, f: &str) -> String {
    std::fs::read_to_string(dir.join(f)).unwrap_or_else(|e| panic!("{f}: {e}"))
}

fn summary(dir: &Path) -> serde_json::Value {
    serde_json::from_str(&read(dir, "summary.json")).unwrap()
}

#[test]
fn a_real_time_run_that_was_not_faithful_is_inconclusive_not_fail_in_every_output() {
    let dir = tempfile::tempdir().unwrap();
    let sc = Scenario::load(&short_scenario(dir.path(), "")).unwrap();
    // A starved controller: the stale-time criterion fails, as on the loaded host.
    let mut run = lockstep_run(&sc, Controller::External);
    assert!(matches!(run.verdict.outcome, Outcome::Fail { .. }));
    run.info.lockstep = false;
    run.verdict.set_timing(loaded_host(run.info.ticks));
    let v = &run.verdict;
    assert!(
        matches!(
            &v.outcome,
            Outcome::Inconclusive(Inconclusive::NotRealTime { timing, .. })
                if timing.overruns == 118 && timing.skipped_ticks == 214
        ),
        "{:?}",
        v.outcome
    );
    let table = v.table();
    println!("{table}");
    assert!(table.contains("outcome: INCONCLUSIVE: the run was not real-time faithful: 118 overruns (3.93 %), 214 skipped ticks (7.13 %) in 3000 ticks (tolerance 0.1 %"), "{table}");
    // The timing-dependent row says so; the displacement row does not.
    let stale = &v.rows[1];
    assert!(!stale.passed && stale.timing_note.is_some(), "{stale:?}");
    assert!(v.rows[0].timing_note.is_none());
    assert!(
        table
            .lines()
            .any(|l| l.starts_with("stale_command_time") && l.ends_with("FAIL*")),
        "{table}"
    );

    let out = dir.path().join("out");
    write_outputs(&out, &sc, v, &run.info, &run.samples).unwrap();
    let junit = read(&out, "junit.xml");
    assert!(!junit.contains("<failure"), "{junit}");
    assert_eq!(junit.matches("<skipped ").count(), 2, "{junit}");
    assert!(
        junit.contains("type=\"inconclusive_not_real_time\"")
            && junit.contains("skipped=\"2\"")
            && junit.contains("<property name=\"outcome\" value=\"inconclusive\"/>"),
        "{junit}"
    );
    let s = summary(&out);
    assert_eq!(s["outcome"], "inconclusive", "{s}");
    assert_eq!(s["passed"], false);
    assert_eq!(s["timing"]["overruns"], 118);
    assert_eq!(s["timing"]["skipped_ticks"], 214);
    assert_eq!(s["timing"]["ticks"], 3000);
    assert_eq!(s["timing"]["latency_p99_us"], 900.0);
    assert!(
        s["outcome_reason"]
            .as_str()
            .unwrap()
            .contains("not real-time faithful")
    );
    let html = read(&out, "report.html");
    assert!(
        html.contains("<div class=\"banner inconclusive\" id=\"outcome\"><b>INCONCLUSIVE</b>: the run was not real-time faithful"),
        "{html}"
    );
    assert!(
        html.contains("<td class=\"timing\">timing-dependent: the run was not real-time faithful")
    );
    assert!(html.contains("latency p50 12.0 µs"), "real-time timing row");
}

#[test]
fn a_scenario_sets_its_own_realtime_tolerance_and_lockstep_is_never_inconclusive() {
    let dir = tempfile::tempdir().unwrap();
    let one = |ticks| RunTiming {
        ticks,
        overruns: 1,
        ..RunTiming::default()
    };
    // The reference controller passes; one overrun in 3000 ticks is within the default 0.1 %.
    let sc = Scenario::load(&short_scenario(dir.path(), "")).unwrap();
    assert_eq!(sc.realtime_tolerance, 1e-3);
    let mut v = lockstep_run(&sc, Controller::Reference { gain: 2000.0 }).verdict;
    assert_eq!(v.outcome, Outcome::Pass, "{}", v.table());
    v.set_timing(one(3000));
    assert_eq!(v.outcome, Outcome::Pass);
    // A scenario that allows none: the same figures are INCONCLUSIVE.
    let strict =
        Scenario::load(&short_scenario(dir.path(), "realtime_tolerance = \"0 %\"")).unwrap();
    let mut v = lockstep_run(&strict, Controller::Reference { gain: 2000.0 }).verdict;
    v.set_timing(one(3000));
    assert!(
        matches!(v.outcome, Outcome::Inconclusive(_)),
        "{}",
        v.table()
    );
    // …and one that allows 5 % takes 3.3 %.
    let loose = Scenario::load(&short_scenario(dir.path(), "realtime_tolerance = 5")).unwrap();
    let mut v = lockstep_run(&loose, Controller::Reference { gain: 2000.0 }).verdict;
    v.set_timing(RunTiming {
        overruns: 100,
        ..one(3000)
    });
    assert_eq!(v.outcome, Outcome::Pass, "{}", v.table());
    // Lock-step: host load never makes it INCONCLUSIVE (the clock is simulated).
    v.set_timing(RunTiming {
        lockstep: true,
        overruns: 3000,
        skipped_ticks: 3000,
        ..one(3000)
    });
    assert_eq!(v.outcome, Outcome::Pass);
    for bad in ["\"-1 %\"", "\"lots\"", "101", "true"] {
        let e = Scenario::load(&short_scenario(
            dir.path(),
            &format!("realtime_tolerance = {bad}"),
        ))
        .err()
        .unwrap_or_else(|| panic!("accepted {bad}"));
        assert_eq!(e.key, "realtime_tolerance", "{e}");
    }
}

#[test]
fn a_lockstep_miss_is_its_own_outcome_an_error_in_junit_and_noted_in_timing_rows() {
    let dir = tempfile::tempdir().unwrap();
    let sc = Scenario::load(&short_scenario(dir.path(), "")).unwrap();
    let mut run = lockstep_run(&sc, Controller::Reference { gain: 2000.0 });
    let mut t = run.verdict.timing.expect("timing");
    assert!(t.lockstep && t.latency_p50_us.is_none(), "{t:?}");
    t.lockstep_misses = 3;
    run.verdict.set_timing(t);
    assert_eq!(
        run.verdict.outcome,
        Outcome::LockstepMiss {
            misses: 3,
            ticks: 3000
        }
    );
    assert!(
        run.verdict.rows[1]
            .timing_note
            .as_ref()
            .unwrap()
            .contains("3 of 3000 lock-step ticks")
    );
    let out = dir.path().join("out");
    write_outputs(&out, &sc, &run.verdict, &run.info, &run.samples).unwrap();
    let junit = read(&out, "junit.xml");
    assert_eq!(junit.matches("<error ").count(), 2, "{junit}");
    assert!(junit.contains("type=\"lockstep_miss\""), "{junit}");
    let s = summary(&out);
    assert_eq!(s["outcome"], "lockstep_miss");
    assert_eq!(s["criteria_passed"], true);
    assert_eq!(s["timing"]["lockstep_misses"], 3);
    // Lock-step has no wall-clock figures: null, not 0.
    assert!(s["timing"]["latency_p50_us"].is_null(), "{s}");
    let html = read(&out, "report.html");
    assert!(html.contains("class=\"banner lockstep_miss\""));
}

#[test]
fn aborted_and_incomplete_evidence_are_written_as_junit_readers_expect() {
    let dir = tempfile::tempdir().unwrap();
    let sc = Scenario::load(&short_scenario(dir.path(), "")).unwrap();
    let run = lockstep_run(&sc, Controller::Reference { gain: 2000.0 });

    let mut incomplete = run.verdict.clone();
    incomplete.set_evidence_incomplete("ticks.csv: No space left on device at tick 2100");
    let out = dir.path().join("incomplete");
    write_outputs(&out, &sc, &incomplete, &run.info, &run.samples).unwrap();
    let junit = read(&out, "junit.xml");
    assert!(
        junit.matches("<skipped ").count() == 2
            && junit.contains("type=\"inconclusive_evidence_incomplete\"")
            && junit.contains("No space left on device"),
        "{junit}"
    );
    assert_eq!(summary(&out)["outcome"], "inconclusive");

    let mut aborted = incomplete.clone();
    aborted.set_aborted("SIGTERM");
    assert!(
        matches!(aborted.outcome, Outcome::Aborted { .. }),
        "ABORTED comes first"
    );
    let out = dir.path().join("aborted");
    write_outputs(&out, &sc, &aborted, &run.info, &run.samples).unwrap();
    let junit = read(&out, "junit.xml");
    assert!(
        junit.matches("<error ").count() == 2
            && junit.contains("type=\"aborted\"")
            && junit.contains("errors=\"2\"")
            && junit.contains("SIGTERM ended the scenario after 3000 of 3000 ticks"),
        "{junit}"
    );
    let s = summary(&out);
    assert_eq!(s["outcome"], "aborted");
    assert!(
        read(&out, "report.html")
            .contains("<div class=\"banner aborted\" id=\"outcome\"><b>ABORTED</b>: SIGTERM")
    );
}

/// Real time on whatever this machine is doing: the exit status and every output agree
/// with the outcome (0 PASS, 1 FAIL, 3 INCONCLUSIVE); a loaded host gives 3, never 1.
#[test]
fn test_exits_with_the_code_of_its_outcome_in_real_time() {
    let _cpu = super::cpu_heavy();
    let dir = tempfile::tempdir().unwrap();
    let sc = short_scenario(dir.path(), "");
    let out = dir.path().join("out");
    let run = bin()
        .arg("test")
        .arg(&sc)
        .args([
            "--interface",
            "inprocess",
            "--controller",
            "reference",
            "-o",
        ])
        .arg(&out)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&run.stdout);
    let folder = out.join("short-dwell");
    let s = summary(&folder);
    let outcome = s["outcome"].as_str().unwrap().to_string();
    println!("{stdout}\noutcome {outcome}, timing {}", s["timing"]);
    let want = match outcome.as_str() {
        "pass" => 0,
        "inconclusive" => 3,
        other => panic!("the reference controller on a 3 s dwell: {other}\n{stdout}"),
    };
    assert_eq!(run.status.code(), Some(want), "{stdout}");
    let label = if want == 0 { "PASS" } else { "INCONCLUSIVE" };
    assert!(
        stdout.contains(&format!("short-dwell — {label}")),
        "{stdout}"
    );
    assert!(
        s["timing"]["overruns"].is_u64() && s["timing"]["ticks"] == 3000,
        "{s}"
    );
    let junit = read(&folder, "junit.xml");
    assert!(!junit.contains("<failure"), "{junit}");
}

#[test]
fn a_fault_test_report_shows_its_faults_and_lockstep_says_simulated_clock() {
    let sc = Scenario::load(&root().join("hil-config/scenarios/actuator-cut-at-resonance.toml"))
        .unwrap_or_else(|e| panic!("{e}"));
    let run = lockstep_run(&sc, Controller::Reference { gain: 2000.0 });
    assert_eq!(
        run.verdict.outcome,
        Outcome::Pass,
        "{}",
        run.verdict.table()
    );
    let faults = &run.info.faults;
    assert_eq!(faults.len(), 2, "{faults:?}");
    assert_eq!((faults[0].from_s, faults[0].to_s), (6.0, Some(6.5)));
    assert_eq!((faults[1].from_s, faults[1].to_s), (9.0, Some(10.0)));
    let dir = tempfile::tempdir().unwrap();
    write_outputs(dir.path(), &sc, &run.verdict, &run.info, &run.samples).unwrap();
    let html = read(dir.path(), "report.html");
    // The Run table lists the timeline.
    assert!(
        html.contains("<tr class=\"fault\"><th>fault 6–6.5 s</th><td>actuator-passive")
            && html.contains("<tr class=\"fault\"><th>fault 9–10 s</th><td>noise"),
        "{html}"
    );
    // Every time plot (speed, displacement, forces, damper, flags; no loop timing in
    // lock-step) shades both intervals, named, with one legend row.
    let plots = html.matches("<svg ").count();
    assert_eq!(plots, 5, "no empty loop-timing plot in lock-step");
    assert_eq!(
        html.matches("fill=\"#ffd54f\" fill-opacity").count(),
        2 * plots
    );
    assert_eq!(html.matches(">fault active (shaded)</text>").count(), plots);
    assert!(
        html.contains("<title>actuator-passive</title>") && html.contains("<title>noise</title>")
    );
    // Lock-step says "simulated clock", not zero latencies.
    assert!(!html.contains("latency p50 0.0"), "zero latencies shown");
    assert!(html.contains("simulated clock (lock-step): no wall-clock latency"));
    // ± limits: one series each (one colour, one legend row), dashed.
    assert!(!html.contains("(−)"), "a ± limit drawn as two series");
    assert!(html.contains("limit: collector_displacement_max &lt;= 8 mm (±)"));
    assert!(html.contains("stroke-dasharray"));
    let s = summary(dir.path());
    assert_eq!(s["faults"].as_array().map(Vec::len), Some(2), "{s}");
    assert_eq!(s["faults"][0]["from_s"], 6.0);
}
