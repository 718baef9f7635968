//! Nothing lost at the edges (issue 27 §2): output folders that two scenarios or another
//! recording would share, a control socket that is no longer ours, a recording into a
//! non-empty folder, a refused `record-start` and its retry, faults past a scenario's
//! end, a bus speed that never came.

use std::os::unix::net::UnixListener;
use std::path::{Path, PathBuf};
use std::process::{Child, Output, Stdio};
use std::time::{Duration, Instant};

use collector_hil::hil::live::Request;
use collector_hil::hil::live::control;
use collector_hil::scenario::Scenario;

use super::live::{Running, bin};
use super::scenarios::GENEROUS_LOCKSTEP_ARG;

/// A short scenario on the built-in closed-loop demo plant (a preset: no file beside it).
fn scenario_text(speed: &str, extra: &str) -> String {
    format!(
        "config = \"closed-loop-demo\"\nspeed = {speed}\nduration = \"0.5 s\"\n{extra}\n\
         [[criterion]]\nquantity = \"collector_displacement_max\"\nlimit = \"100 mm\"\n"
    )
}

fn write(path: &Path, text: &str) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, text).unwrap();
}

/// `collector-hil test SCENARIOS… -o OUT` in lock-step with the reference controller.
fn test_cmd(scenarios: &[&Path], out: &Path) -> Output {
    bin()
        .arg("test")
        .args(scenarios)
        .args(["--lockstep", "--controller", "reference", "--interface"])
        .args([
            "inprocess",
            "--lockstep-timeout",
            GENEROUS_LOCKSTEP_ARG,
            "-o",
        ])
        .arg(out)
        .output()
        .unwrap()
}

fn text(o: &Output) -> String {
    String::from_utf8_lossy(&o.stdout).into_owned() + &String::from_utf8_lossy(&o.stderr)
}

/// The names in `dir`, sorted.
fn listing(dir: &Path) -> Vec<String> {
    let mut v: Vec<String> = std::fs::read_dir(dir)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .collect();
    v.sort();
    v
}

#[test]
fn two_scenarios_with_one_stem_are_refused_before_anything_runs() {
    let tmp = tempfile::tempdir().unwrap();
    let (a, b) = (
        tmp.path().join("a/check.toml"),
        tmp.path().join("b/check.toml"),
    );
    write(&a, &scenario_text("\"52.5 mph\"", ""));
    write(&b, &scenario_text("\"52.5 mph\"", ""));
    let out = tmp.path().join("out");
    let o = test_cmd(&[&a, &b], &out);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    let folder = out.join("check");
    for p in [&a, &b, &folder] {
        assert!(
            t.contains(&p.display().to_string()),
            "{} not named: {t}",
            p.display()
        );
    }
    assert!(!out.exists(), "something ran: {t}");
}

#[test]
fn test_replaces_only_its_own_output_of_the_same_scenario() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = tmp.path().join("check.toml");
    write(&sc, &scenario_text("\"52.5 mph\"", ""));
    let out = tmp.path().join("out");
    let dir = out.join("check");

    // A `run --record` recording where the scenario's folder would go: refused, kept.
    let rec = bin()
        .args([
            "run",
            "--interface",
            "inprocess",
            "--ticks",
            "50",
            "--record",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    assert!(rec.status.success(), "{}", text(&rec));
    let before = listing(&dir);
    let manifest = std::fs::read(dir.join("manifest.json")).unwrap();
    let o = test_cmd(&[&sc], &out);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    assert!(
        t.contains(&dir.display().to_string()) && t.contains("`run`"),
        "{t}"
    );
    assert_eq!(listing(&dir), before);
    assert_eq!(std::fs::read(dir.join("manifest.json")).unwrap(), manifest);

    // Its own earlier output is replaced, as documented.
    std::fs::remove_dir_all(&dir).unwrap();
    for _ in 0..2 {
        let o = test_cmd(&[&sc], &out);
        assert_eq!(o.status.code(), Some(0), "{}", text(&o));
    }

    // Another scenario file with the same stem, in a later invocation: refused.
    let other = tmp.path().join("elsewhere/check.toml");
    write(&other, &scenario_text("\"52.5 mph\"", ""));
    let o = test_cmd(&[&other], &out);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    assert!(t.contains("another scenario file"), "{t}");

    // A file no test writes: refused, naming it.
    std::fs::write(dir.join("README"), "keep").unwrap();
    let o = test_cmd(&[&sc], &out);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    assert!(t.contains("README"), "{t}");
    assert_eq!(std::fs::read_to_string(dir.join("README")).unwrap(), "keep");
}

#[test]
fn run_record_into_a_non_empty_folder_is_refused_at_the_start() {
    let tmp = tempfile::tempdir().unwrap();
    let dir = tmp.path().join("rec");
    write(&dir.join("README"), "notes");
    let start = Instant::now();
    let o = bin()
        .args([
            "run",
            "--interface",
            "inprocess",
            "--ticks",
            "3000",
            "--record",
        ])
        .arg(&dir)
        .output()
        .unwrap();
    let t = text(&o);
    assert_eq!(o.status.code(), Some(2), "{t}");
    assert!(
        t.contains(&dir.display().to_string()) && t.contains("README"),
        "{t}"
    );
    assert_eq!(listing(&dir), ["README"]);
    // Refused before the 3 s run, not after it.
    assert!(start.elapsed() < Duration::from_secs(3), "{t}");
}

#[test]
fn a_refused_record_start_leaves_nothing_and_a_retry_records() {
    let run = Running::start(&[]);
    let tmp = tempfile::tempdir().unwrap();
    let rec = tmp.path().join("live-rec");
    std::fs::create_dir(&rec).unwrap();
    let fifo = std::ffi::CString::new(rec.join("bus.log").to_str().unwrap()).unwrap();
    // SAFETY: mkfifo(3) on a NUL-terminated path.
    assert_eq!(unsafe { libc::mkfifo(fifo.as_ptr(), 0o644) }, 0);
    let (ok, out) = run.ctl(&["record-start", rec.to_str().unwrap()]);
    assert!(!ok && out.contains("bus.log"), "{out}");
    assert_eq!(listing(&rec), ["bus.log"], "{out}");

    std::fs::remove_file(rec.join("bus.log")).unwrap();
    let (ok, out) = run.ctl(&["record-start", rec.to_str().unwrap()]);
    assert!(ok, "the retry: {out}");
    let t = run.json(&Request::Status)["tick"].as_u64().unwrap();
    run.wait_past(t + 50);
    let (ok, out) = run.ctl(&["record-stop"]);
    assert!(ok, "record-stop: {out}");
    assert!(run.stop().success());
    let names = listing(&rec);
    assert!(
        names.iter().any(|n| n == "manifest.json") && names.iter().any(|n| n.starts_with("input.")),
        "{names:?}"
    );
    let m: serde_json::Value =
        serde_json::from_slice(&std::fs::read(rec.join("manifest.json")).unwrap()).unwrap();
    assert!(
        m["exit_reason"]
            .as_str()
            .is_some_and(|r| r.starts_with("record-stop at tick")),
        "{m}"
    );
}

/// `run` serving its control socket at `socket`, once the socket answers.
fn plant_at(socket: &Path) -> Child {
    let child = bin()
        .args([
            "run",
            "-c",
            "hil-config/closed-loop-demo.toml",
            "--interface",
            "inprocess",
        ])
        .arg("--set")
        .arg(format!("hil.control_socket=\"{}\"", socket.display()))
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let start = Instant::now();
    while !answers(socket) {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "no socket at {}",
            socket.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    child
}

fn answers(socket: &Path) -> bool {
    control::send(socket, &Request::Status, Duration::from_secs(5)).is_ok_and(|v| v["ok"] == true)
}

/// SIGINT, as a person stops it; whether it exited 0.
fn stop(mut c: Child) -> bool {
    // SAFETY: kill(2) on our own child's pid.
    unsafe { libc::kill(c.id() as i32, libc::SIGINT) };
    c.wait().unwrap().success()
}

#[test]
fn a_stopped_plant_removes_only_the_socket_it_bound() {
    let tmp = tempfile::tempdir().unwrap();
    let path: PathBuf = tmp.path().join("shared.sock");
    let a = plant_at(&path);
    std::fs::remove_file(&path).unwrap();
    let b = plant_at(&path);
    assert!(stop(a));
    assert!(
        answers(&path),
        "plant B's live socket was removed by A's exit"
    );
    assert!(stop(b));
    assert!(!path.exists(), "B's own socket stays after B stopped");

    // A regular file put in the socket's place is left alone.
    let c = plant_at(&path);
    std::fs::remove_file(&path).unwrap();
    std::fs::write(&path, "precious").unwrap();
    assert!(stop(c));
    assert_eq!(std::fs::read_to_string(&path).unwrap(), "precious");

    // So is a socket someone else bound there (not a plant: nobody answers it).
    std::fs::remove_file(&path).unwrap();
    let d = plant_at(&path);
    std::fs::remove_file(&path).unwrap();
    let _other = UnixListener::bind(&path).unwrap();
    assert!(stop(d));
    assert!(path.exists());
}

#[test]
fn a_fault_at_or_after_the_end_or_running_past_it_is_refused() {
    let tmp = tempfile::tempdir().unwrap();
    let path = tmp.path().join("faults.toml");
    let parse = |fault: &str| {
        let t = format!(
            "config = \"closed-loop-demo\"\nspeed = \"52.5 mph\"\nduration = \"5 s\"\n\
             [[fault]]\nkind = \"actuator-passive\"\n{fault}\n\
             [[criterion]]\nquantity = \"collector_displacement_max\"\nlimit = \"100 mm\"\n"
        );
        Scenario::parse(&t, &path)
            .map(|_| ())
            .map_err(|e| e.to_string())
    };
    let e = parse("at = \"6 s\"\nfor = \"2 s\"").unwrap_err();
    assert!(
        e.contains("fault[0].at") && e.contains("6 s") && e.contains("never happen"),
        "{e}"
    );
    let e = parse("at = \"5 s\"").unwrap_err();
    assert!(e.contains("fault[0].at"), "{e}");
    let e = parse("at_tick = 5000").unwrap_err();
    assert!(e.contains("fault[0].at_tick"), "{e}");
    let e = parse("at = \"4 s\"\nfor = \"2 s\"").unwrap_err();
    assert!(
        e.contains("fault[0].for") && e.contains("6 s") && e.contains("past"),
        "{e}"
    );
    let e = parse("at = \"4 s\"\nfor_ticks = 1001").unwrap_err();
    assert!(e.contains("fault[0].for_ticks"), "{e}");
    // Up to the last tick, or open-ended (until the end): accepted.
    parse("at = \"4 s\"\nfor = \"1 s\"").unwrap();
    parse("at = \"4 s\"").unwrap();
    parse("at_tick = 4999\nfor_ticks = 1").unwrap();
}

#[test]
fn a_bus_speed_with_no_speed_command_is_inconclusive_with_a_note() {
    let tmp = tempfile::tempdir().unwrap();
    let sc = tmp.path().join("bus-speed.toml");
    write(&sc, &scenario_text("\"bus\"", ""));
    let out = tmp.path().join("out");
    let o = test_cmd(&[&sc], &out);
    let t = text(&o);
    assert_eq!(o.status.code(), Some(3), "{t}");
    assert!(
        t.contains("INCONCLUSIVE") && t.contains("no valid SpeedCommand arrived"),
        "{t}"
    );
    let s: serde_json::Value =
        serde_json::from_slice(&std::fs::read(out.join("bus-speed/summary.json")).unwrap())
            .unwrap();
    assert_eq!(s["outcome"], "inconclusive", "{s}");
    assert!(
        s["verdict"]["notes"]
            .to_string()
            .contains("no valid SpeedCommand arrived"),
        "{s}"
    );
    let junit = std::fs::read_to_string(out.join("bus-speed/junit.xml")).unwrap();
    assert!(junit.contains("inconclusive_no_speed_input"), "{junit}");

    // The same plant at a constant speed passes: the rule is the bus's silence.
    let sc = tmp.path().join("constant.toml");
    write(&sc, &scenario_text("\"52.5 mph\"", ""));
    let o = test_cmd(&[&sc], &out);
    assert_eq!(o.status.code(), Some(0), "{}", text(&o));
}
