//! SIGTERM (what `systemctl stop` sends) and SIGINT stop every long-running command
//! cleanly: exit 0, the summary printed, the telemetry file complete to its last line.

use std::io::Read;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

pub(super) fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_collector-hil"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

pub(super) fn signal(child: &Child, sig: libc::c_int) {
    // SAFETY: kill(2) on our own child's pid.
    assert_eq!(unsafe { libc::kill(child.id() as libc::pid_t, sig) }, 0);
}

/// Wait for the child at most `limit`; kill it and fail if it does not exit.
pub(super) fn wait_bounded(
    mut child: Child,
    limit: Duration,
) -> (std::process::ExitStatus, String, String) {
    let start = Instant::now();
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            let (mut out, mut err) = (String::new(), String::new());
            child
                .stdout
                .take()
                .unwrap()
                .read_to_string(&mut out)
                .unwrap();
            child
                .stderr
                .take()
                .unwrap()
                .read_to_string(&mut err)
                .unwrap();
            return (status, out, err);
        }
        if start.elapsed() > limit {
            let _ = child.kill();
            panic!("the process did not exit within {limit:?} of the signal");
        }
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// Wait until `path` has at least `lines` complete lines (bounded).
pub(super) fn wait_for_lines(path: &Path, lines: usize, child: &mut Child) {
    let start = Instant::now();
    loop {
        let n = std::fs::read(path)
            .map(|b| b.iter().filter(|&&c| c == b'\n').count())
            .unwrap_or(0);
        if n >= lines {
            return;
        }
        if let Some(s) = child.try_wait().unwrap() {
            panic!("exited early with {s}");
        }
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "{} has no {lines} lines after 120 s",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(5));
    }
}

fn spawn_run(csv: &Path) -> Child {
    bin()
        .args(["run", "--interface", "inprocess", "--telemetry"])
        .arg(csv)
        .args(["--set", "hil.rate=\"500 Hz\""])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap()
}

/// The telemetry CSV is whole: a header, every line with all its fields, a final newline.
fn assert_complete_csv(csv: &Path) -> usize {
    let text = std::fs::read_to_string(csv).unwrap();
    assert!(
        text.ends_with('\n'),
        "last line cut: …{:?}",
        &text[text.len().saturating_sub(40)..]
    );
    let mut lines = text.lines();
    let header = lines.next().unwrap();
    let fields = header.split(',').count();
    let mut n = 0;
    for l in lines {
        assert_eq!(l.split(',').count(), fields, "short line {l:?}");
        for v in l.split(',') {
            assert!(
                v.parse::<f64>().is_ok() || v == "true" || v == "false" || v.is_empty(),
                "bad value {v:?} in {l:?}"
            );
        }
        n += 1;
    }
    n
}

fn assert_summary(out: &str, err: &str) {
    assert!(
        out.contains("ran ") && out.contains("timing:"),
        "no summary:\n{out}\n{err}"
    );
    assert!(out.contains("plant time"), "{out}");
}

#[test]
fn sigterm_stops_run_like_sigint_exit_0_summary_and_complete_telemetry() {
    for sig in [libc::SIGTERM, libc::SIGINT] {
        let dir = tempfile::tempdir().unwrap();
        let csv = dir.path().join("t.csv");
        let mut child = spawn_run(&csv);
        wait_for_lines(&csv, 50, &mut child);
        signal(&child, sig);
        let (status, out, err) = wait_bounded(child, Duration::from_secs(30));
        assert_eq!(
            status.code(),
            Some(0),
            "signal {sig}: {status}\n{out}\n{err}"
        );
        assert_summary(&out, &err);
        assert!(assert_complete_csv(&csv) >= 49);
    }
}

#[test]
fn sigterm_or_sigint_at_20_random_moments_always_exits_0_with_whole_files() {
    // A fixed-seed xorshift for the moments (reproducible): 0..400 ms after the first line.
    let mut s = 0x9E37_79B9_7F4A_7C15u64;
    let mut rnd = || {
        s ^= s << 13;
        s ^= s >> 7;
        s ^= s << 17;
        s
    };
    for trial in 0..20 {
        let dir = tempfile::tempdir().unwrap();
        let csv = dir.path().join("t.csv");
        let mut child = spawn_run(&csv);
        wait_for_lines(&csv, 1, &mut child);
        std::thread::sleep(Duration::from_millis(rnd() % 400));
        let sig = if rnd() % 2 == 0 {
            libc::SIGTERM
        } else {
            libc::SIGINT
        };
        signal(&child, sig);
        let (status, out, err) = wait_bounded(child, Duration::from_secs(30));
        assert_eq!(
            status.code(),
            Some(0),
            "trial {trial}, signal {sig}: {status}\n{out}\n{err}"
        );
        assert_summary(&out, &err);
        assert_complete_csv(&csv);
    }
}

#[test]
fn sigterm_stops_replay_profile_with_exit_0_and_its_count() {
    let dir = tempfile::tempdir().unwrap();
    let profile = dir.path().join("p.csv");
    std::fs::write(&profile, "time_s,speed_mph\n0,0\n600,100\n").unwrap();
    let mut child = bin()
        .args(["replay-profile"])
        .arg(&profile)
        .args(["--interface", "inprocess", "--rate", "200 Hz"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    std::thread::sleep(Duration::from_millis(300));
    assert!(
        child.try_wait().unwrap().is_none(),
        "replay-profile ended early"
    );
    signal(&child, libc::SIGTERM);
    let (status, out, err) = wait_bounded(child, Duration::from_secs(30));
    assert_eq!(status.code(), Some(0), "{status}\n{out}\n{err}");
    assert!(out.contains("SpeedCommand frames"), "{out}\n{err}");
}

#[test]
fn telemetry_write_failure_warns_at_once_and_the_run_goes_on() {
    let out = bin()
        .args([
            "run",
            "--interface",
            "inprocess",
            "--ticks",
            "2000",
            "--telemetry",
            "/dev/full",
        ])
        .args(["--set", "hil.rate=\"1 kHz\""])
        .output()
        .unwrap();
    let (o, e) = (
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr),
    );
    assert_eq!(out.status.code(), Some(0), "{o}\n{e}");
    assert!(e.contains("telemetry write failed"), "no warning:\n{e}");
    assert!(
        o.contains("ran 2000 ticks"),
        "the loop did not run on:\n{o}"
    );
    assert!(o.contains("telemetry: WRITE FAILED on /dev/full"), "{o}");
}

#[test]
fn an_unwritable_telemetry_path_fails_before_the_run_naming_it() {
    let out = bin()
        .args([
            "run",
            "--interface",
            "inprocess",
            "--ticks",
            "10",
            "--telemetry",
            "/proc/nope/t.csv",
        ])
        .output()
        .unwrap();
    let e = String::from_utf8_lossy(&out.stderr);
    assert_ne!(out.status.code(), Some(0));
    assert!(e.contains("/proc/nope/t.csv"), "{e}");
}
