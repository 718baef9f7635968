//! Scenarios with the operator in the loop: re-judging a run folder with a tighter limit, the
//! control socket and live changes during `test` (recorded, replayed identical), progress
//! output into a pipe.

use std::path::Path;
use std::time::Duration;

use super::scenarios::*;

#[test]
fn replay_with_a_scenario_rejudges_a_run_folder_and_exits_1_on_a_tighter_limit() {
    let dir = tempfile::tempdir().unwrap();
    let sc = "hil-config/scenarios/resonance-dwell.toml";
    let run = bin()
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
        .arg(dir.path())
        .output()
        .unwrap();
    assert_eq!(
        run.status.code(),
        Some(0),
        "{}",
        String::from_utf8_lossy(&run.stdout)
    );
    let folder = dir.path().join("resonance-dwell");
    let same = bin()
        .arg("replay")
        .arg(&folder)
        .args(["--scenario", sc])
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&same.stdout);
    assert_eq!(same.status.code(), Some(0), "{stdout}");
    assert!(stdout.contains("PASS"), "{stdout}");
    let strict = dir.path().join("strict.toml");
    let text = std::fs::read_to_string(scenario_path("resonance-dwell.toml"))
        .unwrap()
        .replace(
            "config = \"../",
            &format!("config = \"{}/hil-config/", env!("CARGO_MANIFEST_DIR")),
        )
        .replace("limit = \"2 mm\"", "limit = \"0.01 mm\"");
    std::fs::write(&strict, text).unwrap();
    let tighter = bin()
        .arg("replay")
        .arg(&folder)
        .arg("--scenario")
        .arg(&strict)
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&tighter.stdout);
    assert_eq!(tighter.status.code(), Some(1), "{stdout}");
    assert!(
        stdout
            .lines()
            .any(|l| l.starts_with("oscillation_amplitude 10–20 s") && l.ends_with("FAIL")),
        "{stdout}"
    );
}

/// Issue 10: `test` serves live operation while a scenario runs (as `run` does): the
/// control socket answers with the running scenario's tick.
#[test]
fn test_serves_the_control_socket_while_a_scenario_runs() {
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("c.sock");
    let mut child = bin()
        .args(["test", "hil-config/scenarios/resonance-dwell.toml"])
        .args([
            "--interface",
            "inprocess",
            "--controller",
            "reference",
            "-o",
        ])
        .arg(dir.path().join("out"))
        .arg("--control-socket")
        .arg(&sock)
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let start = std::time::Instant::now();
    let tick = loop {
        let out = bin()
            .args(["ctl", "--json", "--socket"])
            .arg(&sock)
            .arg("status")
            .output()
            .unwrap();
        if out.status.success() {
            let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
            if let Some(t) = v["tick"].as_u64().filter(|t| *t > 0) {
                break t;
            }
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "no status from the control socket of `test`"
        );
        std::thread::sleep(Duration::from_millis(100));
    };
    let _ = child.kill();
    let _ = child.wait();
    assert!(tick > 0);
}

/// Issue 10: over `test`'s control socket a live `set` and a live fault are taken and
/// recorded into the scenario's folder (events.csv), so `replay FOLDER` stays identical
/// (and differs without the fault's row); the verdict notes the live inputs; record-start
/// is refused with the reason (the folder already is the recording). Lock-step, so no
/// tick depends on how the machine schedules the plant and the controller.
#[test]
fn test_takes_live_set_and_faults_into_its_recording_and_replays_identical() {
    let _cpu = super::cpu_heavy();
    let dir = tempfile::tempdir().unwrap();
    let sock = dir.path().join("c.sock");
    let scenario = dir.path().join("live-dwell.toml");
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("hil-config/closed-loop-demo.toml");
    std::fs::write(
        &scenario,
        format!(
            "config = {:?}\nspeed = \"52.5 mph\"\nduration = \"60 s\"\n\n[[criterion]]\nquantity = \"collector_displacement_max\"\nlimit = \"500 mm\"\n",
            config.display().to_string()
        ),
    )
    .unwrap();
    let out = dir.path().join("out");
    let child = bin()
        .arg("test")
        .arg(&scenario)
        .args(["--interface", "inprocess", "--controller", "reference"])
        // Lock-step: no tick depends on how the machine schedules the threads (60 s of
        // plant time take a few seconds, time enough for the requests below).
        .args([
            "--lockstep",
            "--lockstep-timeout",
            GENEROUS_LOCKSTEP_ARG,
            "-o",
        ])
        .arg(&out)
        .arg("--control-socket")
        .arg(&sock)
        .stdout(std::process::Stdio::piped())
        .stderr(std::process::Stdio::null())
        .spawn()
        .unwrap();
    let ctl = |args: &[&str]| {
        let o = bin()
            .args(["ctl", "--json", "--socket"])
            .arg(&sock)
            .args(args)
            .output()
            .unwrap();
        let v: serde_json::Value =
            serde_json::from_slice(&o.stdout).unwrap_or(serde_json::Value::Null);
        (o.status.success(), v)
    };
    let start = std::time::Instant::now();
    let wait_past = |tick: u64| loop {
        let (ok, v) = ctl(&["status"]);
        if ok && v["tick"].as_u64().is_some_and(|t| t > tick) {
            break;
        }
        assert!(
            start.elapsed() < Duration::from_secs(60),
            "the scenario did not reach tick {tick}"
        );
        std::thread::sleep(Duration::from_millis(50));
    };
    wait_past(500);
    let (ok, v) = ctl(&["set", "collector.damping_ratio=0.2"]);
    assert!(ok, "set: {v}");
    let set_at = v["tick"].as_u64().unwrap();
    let (ok, v) = ctl(&[
        "fault",
        "start",
        "noise signal=PlantMotion.CollectorVel sigma=5 seed=2 for_ticks=400",
    ]);
    assert!(ok, "fault start: {v}");
    let fault_at = v["tick"].as_u64().unwrap();
    let (ok, v) = ctl(&[
        "record-start",
        dir.path().join("elsewhere").to_str().unwrap(),
    ]);
    assert!(!ok, "record-start taken in test: {v}");
    assert!(
        v["error"]
            .as_str()
            .is_some_and(|e| e.contains("records every scenario run into its folder")),
        "{v}"
    );
    let done = child.wait_with_output().unwrap();
    let stdout = String::from_utf8_lossy(&done.stdout);
    assert!(done.status.success(), "{stdout}");
    assert!(
        stdout.contains("live inputs over the control socket changed this run")
            && stdout.contains("set collector.damping_ratio=0.2")
            && stdout.contains("fault-start noise"),
        "{stdout}"
    );
    let folder = out.join("live-dwell");
    let events = std::fs::read_to_string(folder.join("events.csv")).unwrap();
    assert!(
        events.contains(&format!("{set_at},set,collector.damping_ratio=0.2"))
            && events.contains(&format!(
                "{fault_at},fault-start,noise signal=PlantMotion.CollectorVel sigma=5.0 seed=2 at_tick={fault_at} for_ticks=400"
            )),
        "{events}"
    );
    let replay = |events: &str| {
        std::fs::write(folder.join("events.csv"), events).unwrap();
        // The inputs are edited on purpose (a what-if on events.csv): past the hash check.
        let o = bin()
            .args(["replay", "--no-verify"])
            .arg(&folder)
            .output()
            .unwrap();
        (
            o.status.code(),
            format!(
                "{}{}",
                String::from_utf8_lossy(&o.stdout),
                String::from_utf8_lossy(&o.stderr)
            ),
        )
    };
    let (code, text) = replay(&events);
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("identical: 60000 ticks"), "{text}");
    let without_fault: String = events
        .lines()
        .filter(|l| !l.contains(",fault-start,"))
        .map(|l| format!("{l}\n"))
        .collect();
    let (code, text) = replay(&without_fault);
    assert_eq!(code, Some(1), "{text}");
    assert!(text.contains("differs: first at tick"), "{text}");
}

/// `test` into a log: the progress line redrawn in place (`\r`) only on a terminal, so a
/// log file gets lines, not one 4 KB line per scenario.
#[test]
fn progress_is_not_redrawn_with_carriage_returns_into_a_pipe() {
    let _cpu = super::cpu_heavy();
    let out_dir = tempfile::tempdir().unwrap();
    let out = bin()
        .args(["test", "hil-config/scenarios/aerotrain-single-sided.toml"])
        .args(["--interface", "inprocess", "--controller", "reference"])
        .args([
            "--lockstep",
            "--lockstep-timeout",
            GENEROUS_LOCKSTEP_ARG,
            "-o",
        ])
        .arg(out_dir.path())
        .output()
        .unwrap();
    let stdout = String::from_utf8_lossy(&out.stdout);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(0), "{stdout}\n{stderr}");
    assert!(stdout.contains("aerotrain-single-sided — PASS"), "{stdout}");
    // The progress goes to stderr; neither stream may carry it redrawn in place.
    assert!(!stdout.contains('\r'), "{stdout:?}");
    assert!(!stderr.contains('\r'), "{stderr:?}");
}
