//! Nothing lost at the edges (issue 27 §2): output folders that two scenarios or another
//! recording would share, a control socket that is no longer ours, a recording into a
//! non-empty folder, a refused `record-start` and its retry, faults past a scenario's
//! end, a bus speed that never came.

use std::path::Path;
use std::process::Output;
use std::time::{Duration, Instant};

use collector_hil::hil::live::Request;

use super::live::{Running, bin};

fn write(path: &Path, text: &str) {
    std::fs::create_dir_all(path.parent().unwrap()).unwrap();
    std::fs::write(path, text).unwrap();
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