//! No futex from the loop thread: `run` with telemetry on, under `strace -f`, and the
//! futex calls of the thread that sleeps on the clock counted between its first and last
//! `clock_nanosleep` (the ticks). The telemetry leaves through a wait-free ring that a
//! polling consumer drains, so nothing wakes anyone from the tick.

use std::process::Command;

#[test]
fn the_loop_thread_makes_no_futex_call_between_ticks() {
    no_futex_from_the_loop(&[]);
}

#[test]
fn the_loop_thread_makes_no_futex_call_with_the_built_in_controller_answering() {
    // Every tick takes a command and matches its round trip (issue 18).
    no_futex_from_the_loop(&["--controller", "reference", "--round-trip"]);
}

#[test]
fn the_loop_thread_makes_no_futex_call_through_lift_offs_and_re_contacts() {
    // One-sided contact (the bench preset) at the 52.5 mph resonance, passive: the brushes
    // first leave the rails at about 1.3 s, so the located contact changes run in the tick.
    no_futex_from_the_loop(&["-c", "closed-loop-demo", "--set", "run.speed=\"52.5 mph\""]);
}

fn no_futex_from_the_loop(extra: &[&str]) {
    let strace = Command::new("strace").arg("-V").output();
    assert!(
        strace.is_ok_and(|o| o.status.success()),
        "strace not found: apt-get install strace (.ci/run does)"
    );
    let dir = tempfile::tempdir().unwrap();
    let prefix = dir.path().join("trace");
    let csv = dir.path().join("t.csv");
    let out = Command::new("strace")
        .args(["-f", "-ff", "-e", "trace=futex,clock_nanosleep", "-o"])
        .arg(&prefix)
        .arg(env!("CARGO_BIN_EXE_collector-hil"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "run",
            "--interface",
            "inprocess",
            "--ticks",
            "2000",
            "--telemetry",
        ])
        .arg(&csv)
        .args(["--set", "hil.rate=\"1 kHz\""])
        .args(extra)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    // The loop thread: the one sleeping to absolute deadlines (TIMER_ABSTIME, one per
    // tick); other threads sleep relative (std::thread::sleep).
    let mut best: Option<(usize, usize, String)> = None;
    for e in std::fs::read_dir(dir.path()).unwrap() {
        let p = e.unwrap().path();
        if !p
            .file_name()
            .unwrap()
            .to_string_lossy()
            .starts_with("trace.")
        {
            continue;
        }
        let text = std::fs::read_to_string(&p).unwrap();
        let lines: Vec<&str> = text.lines().collect();
        let sleeps: Vec<usize> = (0..lines.len())
            .filter(|&i| {
                lines[i].starts_with("clock_nanosleep") && lines[i].contains("TIMER_ABSTIME")
            })
            .collect();
        let (Some(&first), Some(&last)) = (sleeps.first(), sleeps.last()) else {
            continue;
        };
        let futex = lines[first..=last]
            .iter()
            .filter(|l| l.starts_with("futex"))
            .count();
        if best.as_ref().is_none_or(|b| sleeps.len() > b.0) {
            let sample = lines[first..=last]
                .iter()
                .filter(|l| l.starts_with("futex"))
                .take(3)
                .cloned()
                .collect::<Vec<_>>()
                .join("\n");
            best = Some((sleeps.len(), futex, sample));
        }
    }
    let (sleeps, futex, sample) = best.expect("no thread slept on the clock");
    assert!(
        sleeps >= 1900,
        "the loop thread slept {sleeps} times for 2000 ticks"
    );
    assert_eq!(
        futex, 0,
        "{futex} futex calls from the loop thread during {sleeps} ticks, e.g.\n{sample}"
    );
}
