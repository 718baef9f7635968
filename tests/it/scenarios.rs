//! Scenarios end to end: verdicts (reference passes, passive fails, the failing criterion
//! named in the table, junit.xml and exit code), lock-step (ticks, misses, outputs equal
//! to a replay of the same commands), re-judging a run folder, a full recording that
//! replays identical. Everything on the in-process bus; the vcan variants are in `vcan.rs`,
//! bad scenario files in `scenario_files.rs`, the operator's part in `scenario_live.rs`.

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use collector_hil::scenario::output::write_outputs;
use collector_hil::scenario::run::{Controller, TestOptions, replay_frames, run_scenario};
use collector_hil::scenario::{Inconclusive, Outcome, Scenario, judge, read_ticks_csv};

pub(super) fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_collector-hil"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

pub(super) fn scenario_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("hil-config/scenarios")
        .join(name)
}

pub(super) fn shipped(name: &str) -> Scenario {
    Scenario::load(&scenario_path(name)).unwrap_or_else(|e| panic!("{e}"))
}

pub(super) fn lockstep(controller: Controller) -> TestOptions {
    TestOptions {
        interface: Some("inprocess".into()),
        lockstep: true,
        // With a controller, a wait no scheduler delay reaches (a miss is then the
        // controller's, not the host's); passive runs wait this long for the first misses
        // only (then the bus stops waiting).
        lockstep_timeout: if matches!(controller, Controller::Reference { .. }) {
            GENEROUS_LOCKSTEP_TIMEOUT
        } else {
            Duration::from_millis(5)
        },
        controller,
        record_dir: None,
        live: None,
        stop: None,
        reference_on_thread: false,
    }
}

pub(super) const REFERENCE: Controller = Controller::Reference { gain: 2000.0 };

/// Lock-step wait per tick in tests with a controller: far above any scheduling delay of a
/// loaded machine (a late answer at 500 ms was seen), so a miss never depends on host speed.
pub(super) const GENEROUS_LOCKSTEP_TIMEOUT: Duration = Duration::from_secs(10);
/// The same, as `--lockstep-timeout` takes it.
pub(super) const GENEROUS_LOCKSTEP_ARG: &str = "10 s";

#[test]
fn every_shipped_scenario_passes_with_the_reference_controller_and_fails_passive() {
    let _cpu = super::cpu_heavy();
    let dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("hil-config/scenarios");
    let mut names: Vec<String> = std::fs::read_dir(&dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|n| n.ends_with(".toml"))
        .collect();
    names.sort();
    assert!(names.len() >= 5, "{names:?}");
    for n in &names {
        let sc = shipped(n);
        let active = run_scenario(&sc, &lockstep(REFERENCE), None).unwrap();
        println!("{n} reference:\n{}", active.verdict.table());
        assert_eq!(
            active.verdict.outcome,
            Outcome::Pass,
            "{n} with the reference controller:\n{}",
            active.verdict.table()
        );
        assert_eq!(active.info.ticks, sc.ticks());
        assert_eq!(active.info.lockstep_misses, 0);
        let passive = run_scenario(&sc, &lockstep(Controller::External), None).unwrap();
        println!("{n} passive:\n{}", passive.verdict.table());
        // Lock-step is judged on the simulated clock: passive is a FAIL (its misses are the
        // absent controller's), never INCONCLUSIVE.
        assert!(
            matches!(passive.verdict.outcome, Outcome::Fail { .. }),
            "{n} passive:\n{}",
            passive.verdict.table()
        );
        assert!(
            passive
                .verdict
                .notes
                .iter()
                .any(|x| x.contains("ran passive after its watchdog")),
            "{:?}",
            passive.verdict.notes
        );
    }
}

#[test]
fn cli_exit_codes_verdict_table_and_junit_name_the_failing_criterion() {
    let out_dir = tempfile::tempdir().unwrap();
    let sc = "hil-config/scenarios/resonance-crossing.toml";
    let pass = bin()
        .args([
            "test",
            sc,
            "--interface",
            "inprocess",
            "--controller",
            "reference",
            "--lockstep",
            "--lockstep-timeout",
            GENEROUS_LOCKSTEP_ARG,
            "-o",
        ])
        .arg(out_dir.path().join("ref"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&pass.stdout);
    assert_eq!(
        pass.status.code(),
        Some(0),
        "{stdout}\n{}",
        String::from_utf8_lossy(&pass.stderr)
    );
    assert!(stdout.contains("resonance-crossing — PASS"), "{stdout}");
    assert!(stdout.contains("real-time factor"), "{stdout}");
    let folder = out_dir.path().join("ref/resonance-crossing");
    let junit = std::fs::read_to_string(folder.join("junit.xml")).unwrap();
    assert!(!junit.contains("<failure"), "{junit}");
    assert_eq!(junit.matches("<testcase ").count(), 8, "{junit}");
    let html = std::fs::read_to_string(folder.join("report.html")).unwrap();
    assert!(html.contains("<svg"), "no inline plots");
    assert!(
        !html.contains("<script src") && !html.contains("<link "),
        "report must be self-contained"
    );
    let summary: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(folder.join("summary.json")).unwrap())
            .unwrap();
    assert_eq!(summary["passed"], true);
    assert_eq!(summary["run"]["ticks"], 20000);

    let fail = bin()
        .args([
            "test",
            sc,
            "--interface",
            "inprocess",
            "--lockstep",
            "--lockstep-timeout",
            "5 ms",
            "-o",
        ])
        .arg(out_dir.path().join("passive"))
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&fail.stdout);
    assert_eq!(
        fail.status.code(),
        Some(1),
        "{stdout}\n{}",
        String::from_utf8_lossy(&fail.stderr)
    );
    let row = stdout
        .lines()
        .find(|l| l.starts_with("collector_displacement_max"))
        .unwrap_or_else(|| panic!("{stdout}"));
    assert!(row.ends_with("FAIL"), "{row}");
    assert!(stdout.contains("no controller"), "{stdout}");
    let junit =
        std::fs::read_to_string(out_dir.path().join("passive/resonance-crossing/junit.xml"))
            .unwrap();
    assert!(
        junit.contains("<failure message=\"collector_displacement_max: measured"),
        "{junit}"
    );
    let summary: serde_json::Value = serde_json::from_str(
        &std::fs::read_to_string(
            out_dir
                .path()
                .join("passive/resonance-crossing/summary.json"),
        )
        .unwrap(),
    )
    .unwrap();
    assert_eq!(summary["passed"], false);
    assert!(
        summary["failed"]
            .as_array()
            .unwrap()
            .iter()
            .any(|f| f == "collector_displacement_max")
    );
}

#[test]
fn lockstep_runs_60_s_of_plant_time_and_equals_a_replay_of_its_commands() {
    let _cpu = super::cpu_heavy();
    let sc = shipped("accel-300mph.toml");
    assert_eq!(sc.duration, 60.0);
    let run = run_scenario(&sc, &lockstep(REFERENCE), None).unwrap();
    println!(
        "lock-step: {} ticks, {:.1} s plant time in {:.2} s wall, real-time factor {:.1}",
        run.info.ticks, run.info.sim_seconds, run.info.wall_seconds, run.info.realtime_factor
    );
    assert_eq!(run.info.ticks, 60_000);
    assert_eq!(run.samples.len(), 60_000);
    assert_eq!(run.info.lockstep_misses, 0);
    // Every tick after the first waited for, and got, the command answering the one before.
    assert_eq!(run.info.lockstep_matched, 59_999);
    assert_eq!(run.info.counters.rejected_commands(), 0);
    assert_eq!(run.info.counters.commands_received, 60_000 - 1);
    // How much faster than real time is a benchmark (scripts/bench-lockstep, BENCHMARKS.md),
    // not a test: a loaded machine took 65 s of wall time for these 60 s.
    assert_eq!(
        run.verdict.outcome,
        Outcome::Pass,
        "{}",
        run.verdict.table()
    );
    let replayed = replay_frames(&sc, &run.rx_log, run.info.ticks);
    assert_eq!(replayed.len(), run.samples.len());
    if let Some(k) = (0..replayed.len()).find(|&k| replayed[k] != run.samples[k]) {
        panic!(
            "tick {}: loop {:?} vs replay {:?}",
            k + 1,
            run.samples[k],
            replayed[k]
        );
    }
}

#[test]
fn a_real_time_run_judges_the_same_way_and_rejudging_its_folder_reproduces_the_verdict() {
    let _cpu = super::cpu_heavy();
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("short-dwell.toml");
    let cfg = Path::new(env!("CARGO_MANIFEST_DIR")).join("hil-config/closed-loop-demo.toml");
    std::fs::write(
        &path,
        format!(
            r#"config = "{}"
speed = "52.5 mph"
duration = "3 s"
[[criterion]]
quantity = "oscillation_amplitude"
window = ["1 s", "3 s"]
limit = "2 mm"
[[criterion]]
quantity = "stale_command_time"
from = "0.5 s"
limit = "0 s"
"#,
            cfg.display()
        ),
    )
    .unwrap();
    let sc = Scenario::load(&path).unwrap();
    let rec = dir.path().join("run");
    let opts = TestOptions {
        interface: Some("inprocess".into()),
        controller: REFERENCE,
        lockstep: false,
        record_dir: Some(rec.clone()),
        ..TestOptions::default()
    };
    let run = run_scenario(&sc, &opts, None).unwrap();
    println!("real time:\n{}\n{}", run.verdict.table(), run.info.timing);
    assert_eq!(run.info.ticks, 3000);
    assert_eq!(run.samples.len(), 3000);
    let timing = run.verdict.timing.expect("a run gives its timing");
    assert_eq!((timing.ticks, timing.lockstep), (3000, false));
    // A loaded machine may starve the loop: then the verdict is INCONCLUSIVE (the host
    // failed), never a FAIL; on a faithful run the controller keeps the amplitude.
    match &run.verdict.outcome {
        Outcome::Inconclusive(Inconclusive::NotRealTime { .. }) => {
            assert!(timing.unfaithful(sc.realtime_tolerance), "{timing:?}")
        }
        _ => {
            assert!(!timing.unfaithful(sc.realtime_tolerance), "{timing:?}");
            assert!(run.verdict.rows[0].passed, "{}", run.verdict.table());
        }
    }
    let manifest = run.manifest.as_ref().expect("recorded");
    assert_eq!(
        (manifest.ticks, manifest.exit_reason.as_str()),
        (3000, "ticks")
    );
    assert!(manifest.records.complete, "{:?}", manifest.records);
    write_outputs(&rec, &sc, &run.verdict, &run.info, &run.samples).unwrap();
    // Re-judge the folder (its ticks.csv is the recording's): same samples bit for bit, same verdict.
    let back = read_ticks_csv(&rec.join("ticks.csv")).unwrap();
    assert_eq!(back.len(), run.samples.len());
    if let Some(k) = (0..back.len()).find(|&k| back[k] != run.samples[k]) {
        panic!("row {k}: ticks.csv {:?}, run {:?}", back[k], run.samples[k]);
    }
    let mut again = judge(&sc, &back, 1000.0);
    again.set_timing(timing);
    again.notes = run.verdict.notes.clone();
    assert_eq!(again, run.verdict);
    // A tighter limit on the same recording fails, naming the criterion.
    let strict = std::fs::read_to_string(&path)
        .unwrap()
        .replace("\"2 mm\"", "\"0.001 mm\"");
    let strict = Scenario::parse(&strict, &path).unwrap();
    let mut v = judge(&strict, &back, 1000.0);
    v.set_timing(timing);
    // What the real-time run failed already (a loaded machine can starve the controller:
    // stale commands) plus the tightened criterion, nothing else.
    let want: Vec<&str> = run
        .verdict
        .rows
        .iter()
        .filter(|r| !r.passed || r.criterion.name == "oscillation_amplitude 1–3 s")
        .map(|r| r.criterion.name.as_str())
        .collect();
    assert_eq!(v.failed(), want);
    // The recording replays: the plant fed the recorded frames and speeds sends the same frames.
    let out = bin().arg("replay").arg(&rec).output().unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(stdout.contains("identical: 3000 ticks"), "{stdout}");
}

/// Issue 9: `test` keeps the evidence. Each scenario's folder is a full recording (every
/// frame as candump and CSV, every tick as CSV and MDF 4, manifest, copies of the config and
/// the scenario) beside the report; `replay FOLDER` reproduces the run byte for byte and
/// `replay FOLDER --scenario` re-judges it.
#[test]
fn test_keeps_a_full_recording_that_replays_identical_and_rejudges() {
    let out = tempfile::tempdir().unwrap();
    let scenario = "hil-config/scenarios/resonance-crossing.toml";
    let run = bin()
        .args([
            "test",
            scenario,
            "--interface",
            "inprocess",
            "--controller",
            "reference",
        ])
        .args([
            "--lockstep",
            "--lockstep-timeout",
            GENEROUS_LOCKSTEP_ARG,
            "-o",
        ])
        .arg(out.path())
        .output()
        .unwrap();
    let text = format!(
        "{}{}",
        String::from_utf8_lossy(&run.stdout),
        String::from_utf8_lossy(&run.stderr)
    );
    assert!(run.status.success(), "{text}");
    let dir = out.path().join("resonance-crossing");
    for f in [
        "report.html",
        "junit.xml",
        "summary.json",
        "ticks.csv",
        "frames.csv",
        "bus.log",
        "ticks.mf4",
        "manifest.json",
        "config.toml",
        "scenario.toml",
    ] {
        assert!(dir.join(f).is_file(), "no {f} in {}: {text}", dir.display());
    }
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("manifest.json")).unwrap()).unwrap();
    let summary: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("summary.json")).unwrap()).unwrap();
    assert_eq!(manifest["exit_reason"], "ticks", "{manifest}");
    assert_eq!(manifest["records"]["complete"], true, "{manifest}");
    assert_eq!(manifest["command"], "test --lockstep");
    assert!(manifest["scenario"]["sha256"].is_string(), "{manifest}");
    let ticks = manifest["ticks"].as_u64().unwrap();
    assert!(ticks > 1000, "{manifest}");
    assert_eq!(summary["run"]["ticks"].as_u64(), Some(ticks), "{summary}");
    // One candump line per frame kept on the bus.
    let frames = std::fs::read_to_string(dir.join("bus.log"))
        .unwrap()
        .lines()
        .count();
    assert!(
        frames as u64 >= 3 * ticks,
        "{frames} frames for {ticks} ticks"
    );

    let replay = bin().arg("replay").arg(&dir).output().unwrap();
    let stdout = String::from_utf8_lossy(&replay.stdout);
    assert!(
        replay.status.success(),
        "{stdout}{}",
        String::from_utf8_lossy(&replay.stderr)
    );
    assert!(
        stdout.contains(&format!("identical: {ticks} ticks")),
        "{stdout}"
    );

    let rejudge = bin()
        .arg("replay")
        .arg(&dir)
        .args(["--scenario", scenario])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&rejudge.stdout);
    assert!(rejudge.status.success(), "{stdout}");
    assert!(
        stdout.contains(&format!("({ticks} ticks)")) && stdout.contains("PASS"),
        "{stdout}"
    );
}
