//! SIGINT, SIGTERM and SIGHUP during `test`: the scenario in progress ends its tick, its
//! evidence is closed complete, it is judged ABORTED (junit.xml, summary.json, report.html
//! written), later scenarios are not started, and `test` exits 4. And a signal that
//! arrives before the handlers are in place (blocked at exec here, so it is
//! deterministically early) still ends `run` cleanly.

use std::os::unix::process::CommandExt;
use std::process::Stdio;
use std::time::Duration;

use super::evidence::Tmpfs;
use super::signals::{bin, signal, wait_bounded, wait_for_lines};

#[test]
fn a_signal_during_test_judges_the_scenario_aborted_closes_its_evidence_and_runs_no_more() {
    for (sig, name) in [
        (libc::SIGTERM, "SIGTERM"),
        (libc::SIGINT, "SIGINT"),
        (libc::SIGHUP, "SIGHUP"),
    ] {
        let out = tempfile::tempdir().unwrap();
        // Real time (no --lockstep): the 20 s scenario is still running when the signal comes.
        let mut child = bin()
            .args([
                "test",
                "hil-config/scenarios/resonance-crossing.toml",
                "hil-config/scenarios/resonance-dwell.toml",
                "--interface",
                "inprocess",
                "--controller",
                "reference",
                "-o",
            ])
            .arg(out.path())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let first = out.path().join("resonance-crossing");
        wait_for_lines(&first.join("ticks.csv"), 200, &mut child);
        signal(&child, sig);
        let (status, stdout, stderr) = wait_bounded(child, Duration::from_secs(60));
        let ctx = format!("{name}: {status}\n{stdout}\n{stderr}");
        assert_eq!(status.code(), Some(4), "{ctx}");
        assert!(stdout.contains("resonance-crossing — ABORTED"), "{ctx}");
        assert!(
            stdout.contains("resonance-dwell — ABORTED (not started"),
            "{ctx}"
        );
        assert!(
            !out.path().join("resonance-dwell").exists(),
            "{name}: the second scenario was started"
        );
        // The evidence of the cut-short scenario is whole: manifest closed with its reason.
        let m: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(first.join("manifest.json")).unwrap())
                .unwrap();
        assert_eq!(m["exit_reason"], "signal", "{name}: {m}");
        let ticks = m["ticks"].as_u64().unwrap();
        assert!(ticks > 0 && ticks < 20_000, "{name}: {ticks} ticks");
        let csv = std::fs::read_to_string(first.join("ticks.csv")).unwrap();
        assert!(csv.ends_with('\n'), "{name}: torn last row");
        for f in ["junit.xml", "summary.json", "report.html"] {
            let text = std::fs::read_to_string(first.join(f))
                .unwrap_or_else(|e| panic!("{name}: {f}: {e}"));
            assert!(
                text.to_lowercase().contains("abort"),
                "{name}: {f} says nothing of the abort"
            );
        }
    }
}

#[test]
fn a_signal_before_the_handlers_would_be_installed_still_ends_run_cleanly() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("t.csv");
    let mut cmd = bin();
    cmd.args([
        "run",
        "--interface",
        "inprocess",
        "--ticks",
        "20000",
        "--telemetry",
    ])
    .arg(&csv)
    .args(["--set", "hil.rate=\"1 kHz\""])
    .stdout(Stdio::piped())
    .stderr(Stdio::piped());
    // SAFETY: only async-signal-safe calls between fork and exec.
    unsafe {
        cmd.pre_exec(|| {
            let mut set: libc::sigset_t = std::mem::zeroed();
            libc::sigemptyset(&mut set);
            libc::sigaddset(&mut set, libc::SIGTERM);
            libc::sigprocmask(libc::SIG_BLOCK, &set, std::ptr::null_mut());
            Ok(())
        });
    }
    let child = cmd.spawn().unwrap();
    // Pending from the first instruction: the handler must take it, whenever it is installed.
    signal(&child, libc::SIGTERM);
    let (status, out, err) = wait_bounded(child, Duration::from_secs(120));
    assert_eq!(status.code(), Some(0), "{status}\n{out}\n{err}");
    assert!(
        out.contains("ran ") && out.contains("timing:"),
        "no summary:\n{out}\n{err}"
    );
    let ran: u64 = out
        .split("ran ")
        .nth(1)
        .and_then(|s| s.split_whitespace().next())
        .and_then(|s| s.parse().ok())
        .unwrap_or_else(|| panic!("{out}"));
    assert!(
        ran < 20_000,
        "the signal was not taken: ran all {ran} ticks"
    );
    assert!(csv.exists(), "no telemetry file");
}

#[test]
fn a_full_disk_during_test_still_prints_the_verdict_inconclusive_with_its_reason() {
    let tmp = tempfile::tempdir().unwrap();
    let Some(fs) = Tmpfs::mount(&tmp.path().join("small")) else {
        eprintln!("skipped: cannot mount a tmpfs (needs root)");
        return;
    };
    let out = bin()
        .args([
            "test",
            "hil-config/scenarios/resonance-crossing.toml",
            "--interface",
            "inprocess",
            "--controller",
            "reference",
            "--lockstep",
            "--lockstep-timeout",
            "10 s",
            "-o",
        ])
        .arg(&fs.0)
        .output()
        .unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    let ctx = format!("{}\n{stdout}\n{stderr}", out.status);
    // Not an error exit with nothing said: the verdict, INCONCLUSIVE, exit 3.
    assert_eq!(out.status.code(), Some(3), "{ctx}");
    assert!(
        stdout.contains("resonance-crossing — INCONCLUSIVE"),
        "{ctx}"
    );
    assert!(
        ctx.contains("the evidence is incomplete"),
        "the reason is not named:\n{ctx}"
    );
    assert!(
        stderr.contains("No space left") && stderr.contains("tick"),
        "no warning at the first failed write:\n{stderr}"
    );
    // The recording ends at a whole row and says it is incomplete.
    let dir = fs.0.join("resonance-crossing");
    let csv = std::fs::read(dir.join("ticks.csv")).unwrap();
    assert_eq!(csv.last(), Some(&b'\n'), "torn last row");
    let m: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(m["complete"], false, "{m}");
    assert_eq!(m["exit_reason"], "ticks", "{m}");
}
