//! Issue 8 defects 5–9, 12, 13 and the issue 7 argument checks: every absurd input is
//! refused at once with an error naming the key or flag — no hang, no panic, no exit 0.
//!
//! Each command runs under a timeout, so a hang fails the test instead of blocking it.

use std::path::Path;
use std::process::{Command, Output, Stdio};
use std::time::{Duration, Instant};

use collector_hil::config::Config;

const GOOD: &str = include_str!("../../hil-config/tacrv-1972.toml");

/// Run the binary with `args`; kill it and fail after `limit`.
fn run_within(args: &[&str], limit: Duration) -> Output {
    let mut child = Command::new(env!("CARGO_BIN_EXE_collector-hil"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args(args)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let started = Instant::now();
    loop {
        if child.try_wait().unwrap().is_some() {
            return child.wait_with_output().unwrap();
        }
        if started.elapsed() > limit {
            let _ = child.kill();
            let out = child.wait_with_output().unwrap();
            panic!(
                "{args:?} still running after {limit:?} (hang): {}",
                String::from_utf8_lossy(&out.stderr)
            );
        }
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Expect exit 2 and every one of `parts` in stderr.
fn refused(args: &[&str], parts: &[&str]) {
    // Generous: the refusals take milliseconds; the old code hung or ran for hours.
    let out = run_within(args, Duration::from_secs(60));
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{args:?}: {err}");
    for p in parts {
        assert!(err.contains(p), "{args:?}: `{err}` does not mention `{p}`");
    }
}

#[test]
fn huge_speeds_are_refused_everywhere() {
    // Defect 5: each of these hung in the stepper (`h -= tau` with tau ≈ 0).
    refused(
        &["simulate", "--speed", "1e30 mph"],
        &["--speed", "plausible range"],
    );
    refused(&["sweep", "--to", "1e30 mph"], &["--to", "plausible range"]);
    refused(
        &[
            "check-config",
            "hil-config/tacrv-1972.toml",
            "--set",
            "run.speed=\"1e30 mph\"",
        ],
        &["--set", "run.speed", "plausible range"],
    );
    let dir = tempfile::tempdir().unwrap();
    for (row, what) in [("0,1e25", "speed"), ("0,1e306", "speed")] {
        let p = dir.path().join("p.csv");
        std::fs::write(&p, format!("time_s,speed_mph\n{row}\n")).unwrap();
        refused(
            &["simulate", "--profile", p.to_str().unwrap()],
            &["p.csv:2", what],
        );
    }
}

#[test]
fn huge_rail_frequency_does_not_hang_check_config() {
    // Defect 6: nalgebra's Schur iteration never converged on 1e300 rad/s.
    refused(
        &[
            "check-config",
            "hil-config/tacrv-1972.toml",
            "--set",
            "rails.natural_frequency=\"1e300 rad/s\"",
        ],
        &["--set", "rails.natural_frequency", "plausible range"],
    );
}

#[test]
fn sweep_steps_are_bounded() {
    // Defect 7: 1e-12 mph aborted allocating 2.36 PB; 1e-300 mph gave 0 speeds and exit 0.
    refused(&["sweep", "--step", "1e-12 mph"], &["--step", "speeds"]);
    refused(&["sweep", "--step", "1e-300 mph"], &["--step", "speeds"]);
    refused(
        &["sweep", "--step", "0 mph"],
        &["--step", "greater than zero"],
    );
    refused(&["sweep", "--step=-1mph"], &["--step", "greater than zero"]);
}

#[test]
fn replay_rates_are_bounded() {
    // Defect 8: 0 Hz and -1 Hz panicked (status 101); 1e15 Hz never finished.
    let profile = "hil-config/demo-profile.csv";
    refused(
        &["replay-profile", profile, "--rate", "0 Hz"],
        &["--rate", "greater than zero"],
    );
    refused(
        &["replay-profile", profile, "--rate=-1Hz"],
        &["--rate", "greater than zero"],
    );
    refused(
        &["replay-profile", profile, "--rate", "1e15 Hz"],
        &["--rate"],
    );
    refused(
        &["replay-profile", profile, "--rate", "20 kHz"],
        &["--rate", "10 kHz"],
    );
    // A rate is not an angular frequency.
    refused(
        &["replay-profile", profile, "--rate", "600 rad/s"],
        &["--rate", "rate"],
    );
}

#[test]
fn negative_and_zero_arguments_are_refused() {
    // Defect 9 and issue 7: the config refused these, the command line did not.
    refused(&["simulate", "--speed=-10mph"], &["--speed", "negative"]);
    refused(
        &["simulate", "--duration=-1s"],
        &["--duration", "greater than zero"],
    );
    refused(
        &["simulate", "--duration", "0 s"],
        &["--duration", "greater than zero"],
    );
    refused(
        &["sweep", "--window", "0 s"],
        &["--window", "greater than zero"],
    );
    refused(
        &["sweep", "--duration", "1 s", "--window", "2 s"],
        &["--window"],
    );
    refused(
        &["demo", "--duration=-5s"],
        &["--duration", "greater than zero"],
    );
    refused(
        &["controller", "--damping=-1 N*s/m"],
        &["--damping", "negative"],
    );
    refused(&["analyze", "--max-speed", "0 mph"], &["--max-speed"]);
    refused(
        &["study", "--parameter", "rail-freq"],
        &["--parameter", "rail-frequency"],
    );
}

#[test]
fn unit_exponent_overflow_is_refused_in_the_config() {
    // Defect 12: the i8 power wrapped and this read as 1000 Hz.
    refused(
        &[
            "check-config",
            "hil-config/tacrv-1972.toml",
            "--set",
            "hil.rate=\"6283 s^127*s^127*s*rad\"",
        ],
        &["hil.rate", "power"],
    );
}

#[test]
fn set_errors_name_set_not_the_file() {
    // Defect 13 (part): the error named the config file.
    let o = vec!["collector.damping_ratio=-1".to_string()];
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("hil-config/tacrv-1972.toml");
    let e = Config::load_with_overrides(&path, &o).unwrap_err();
    assert_eq!(e.file, Path::new("--set"), "{e}");
    assert!(
        e.to_string()
            .starts_with("--set: `collector.damping_ratio`"),
        "{e}"
    );
    // A misspelt key from --set names --set and the key, not the file.
    let o2 = vec!["collector.dampng_ratio=0.1".to_string()];
    let e = Config::load_with_overrides(&path, &o2).unwrap_err();
    assert_eq!(e.file, Path::new("--set"), "{e}");
    assert!(
        e.key == "collector.dampng_ratio=0.1" && e.problem.contains("unknown field `dampng_ratio`"),
        "{e}"
    );
    // A misspelt key in the file names the file and its line.
    let typo = GOOD.replacen("span = ", "spam = ", 1);
    assert_ne!(typo, GOOD);
    let e = Config::parse_with_overrides(&typo, Path::new("bench.toml"), &o2).unwrap_err();
    assert_eq!(e.file, Path::new("bench.toml"), "{e}");
    assert!(
        e.problem.contains("line ") && e.problem.contains("spam"),
        "{e}"
    );
    // A problem in the file itself still names the file.
    let text = GOOD.replacen("span = \"150 in\"", "span = \"-1 ft\"", 1);
    assert_ne!(text, GOOD);
    let e = Config::parse_with_overrides(&text, Path::new("bench.toml"), &o[..0]).unwrap_err();
    assert_eq!(e.file, Path::new("bench.toml"));
}

#[test]
fn absurd_model_values_are_refused() {
    // Defect 9: these were accepted and gave non-finite results with exit 0.
    for set in [
        "collector.initial=\"1e300 m\"",
        "collector.preload=\"1e300 N\"",
        "collector.brush_mass=\"1e300 kg\"",
        "rails.span=\"1e-300 m\"",
        "integrator.step=\"1e-300 s\"",
    ] {
        let key = set.split('=').next().unwrap();
        refused(
            &["check-config", "hil-config/tacrv-1972.toml", "--set", set],
            &["--set", key],
        );
    }
}

#[test]
fn bad_interface_names_list_the_valid_ones() {
    refused(
        &["run", "--interface", "in-process"],
        &["in-process", "inprocess", "SocketCAN"],
    );
}

#[test]
fn controller_on_the_in_process_bus_explains_instead_of_waiting() {
    refused(
        &["controller", "--interface", "inprocess"],
        &["no peer", "demo"],
    );
}

#[test]
fn output_paths_are_checked_before_running() {
    refused(&["demo", "-o", "/proc/nope"], &["/proc/nope"]);
    refused(&["sweep", "-o", "/proc/nope"], &["/proc/nope"]);
    refused(&["simulate", "-o", "/proc/nope/x.csv"], &["/proc/nope"]);
    refused(
        &[
            "run",
            "--interface",
            "inprocess",
            "--ticks",
            "1",
            "--telemetry",
            "/proc/nope/t.csv",
        ],
        &["/proc/nope"],
    );
}
