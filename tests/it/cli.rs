//! The binary end to end: analyze, simulate, sweep, error exit codes.

use std::process::Command;

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_collector-hil"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

#[test]
fn analyze_json_has_the_report_numbers() {
    let out = bin().args(["analyze", "--json"]).output().unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    let lambda1 = v["eigenvalues_midspan"][0].as_f64().unwrap();
    assert!((lambda1 - 38.2).abs() < 0.1);
    assert_eq!(v["bands"].as_array().unwrap().len(), 3);
}

#[test]
fn simulate_writes_csv_with_units_in_the_header() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("run.csv");
    let profile = dir.path().join("p.csv");
    std::fs::write(&profile, "time_s,speed_mph\n0,0\n0.2,100\n").unwrap();
    let out = bin()
        .args(["simulate", "--profile"])
        .arg(&profile)
        .arg("-o")
        .arg(&csv)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(&csv).unwrap();
    let mut lines = text.lines();
    assert!(
        lines
            .next()
            .unwrap()
            .starts_with("time_s,position_m,speed_m_per_s")
    );
    assert_eq!(lines.count(), 2001, "t = 0 plus 2000 steps of 0.1 ms");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(stdout.contains("contact lost"), "{stdout}");
}

#[test]
fn sweep_writes_csv_and_plots() {
    let dir = tempfile::tempdir().unwrap();
    let out = bin()
        .args([
            "sweep",
            "--from",
            "50 mph",
            "--to",
            "55 mph",
            "--step",
            "1 mph",
            "--duration",
            "0.5 s",
            "--window",
            "0.2 s",
            "-o",
        ])
        .arg(dir.path())
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let csv = std::fs::read_to_string(dir.path().join("sweep.csv")).unwrap();
    assert!(csv.starts_with("speed_mph,collector_osc_in"));
    assert_eq!(csv.lines().count(), 7);
    let svg = std::fs::read_to_string(dir.path().join("sweep.svg")).unwrap();
    assert!(svg.contains("<polyline"));
}

#[test]
fn bad_config_exits_2_naming_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let bad = dir.path().join("bad.toml");
    let good = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/hil-config/tacrv-1972.toml"
    ))
    .unwrap();
    std::fs::write(&bad, good.replace("\"150 in\"", "\"150\"")).unwrap();
    let out = bin().args(["analyze", "-c"]).arg(&bad).output().unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("bad.toml") && err.contains("rails.span") && err.contains("missing unit"),
        "{err}"
    );
}

#[test]
fn bad_override_and_profile_are_named() {
    let out = bin()
        .args(["simulate", "--set", "collector.damping_ratio=3x"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let dir = tempfile::tempdir().unwrap();
    let profile = dir.path().join("p.csv");
    std::fs::write(&profile, "time_s,speed_mph\n0,0\n1,fast\n").unwrap();
    let out = bin()
        .args(["simulate", "--profile"])
        .arg(&profile)
        .arg("-o")
        .arg(dir.path().join("x.csv"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("p.csv:3") && err.contains("fast"), "{err}");
    assert!(
        !dir.path().join("x.csv").exists(),
        "no output file on error"
    );
}

#[test]
fn run_on_the_inprocess_bus_stops_and_prints_the_summary() {
    let out = bin()
        .args(["run", "--interface", "inprocess", "--ticks", "300"])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("ran 300 ticks") && text.contains("timing: latency p50"),
        "{text}"
    );
}

#[test]
fn run_without_the_interface_names_it_and_how_to_create_it() {
    let out = bin()
        .args(["run", "--interface", "nosuchcan7", "--ticks", "1"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("nosuchcan7") && err.contains("ip link add"),
        "{err}"
    );
}

#[test]
fn check_config_prints_bus_load_and_refuses_an_overloaded_bus() {
    let out = bin()
        .args(["check-config", "hil-config/tacrv-1972.toml"])
        .output()
        .unwrap();
    assert!(out.status.success());
    assert!(String::from_utf8_lossy(&out.stdout).contains("55.4 % (limit 70 %)"));
    let out = bin()
        .args([
            "check-config",
            "hil-config/tacrv-1972.toml",
            "--set",
            "hil.rate=\"5 kHz\"",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&out.stderr).contains("exceeds the 70 % limit"));
    // A config that runs on the in-process bus has no bus load limit.
    let out = bin()
        .args(["check-config", "hil-config/tacrv-1972.toml", "--set"])
        .args(["hil.rate=\"5 kHz\"", "--set", "hil.interface=\"inprocess\""])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
}

/// The README: 10 kHz is for the in-process bus (the bus-load limit is the wire's).
#[test]
fn run_at_10_khz_on_the_in_process_bus_is_not_refused_for_bus_load() {
    let out = bin()
        .args(["run", "--interface", "inprocess", "--ticks", "500"])
        .args(["--set", "hil.rate=\"10 kHz\""])
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(String::from_utf8_lossy(&out.stdout).contains("500 ticks"));
}

/// A `--set` of `weight` replaces the preset's `mass` (its alternative); both from
/// `--set` is still an error, and a bad weight gets its own message.
#[test]
fn a_set_of_one_alternative_replaces_the_other_from_the_file() {
    let check = |sets: &[&str]| {
        let mut c = bin();
        c.args(["check-config", "tacrv-1972"]);
        for s in sets {
            c.args(["--set", s]);
        }
        c.output().unwrap()
    };
    let out = check(&["collector.weight=\"120 lbf\""]);
    assert!(
        out.status.success(),
        "{}",
        String::from_utf8_lossy(&out.stderr)
    );
    let out = check(&["collector.weight=\"-120 lbf\""]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("greater than zero"),
        "{err}"
    );
    let out = check(&["collector.weight=\"120 lbf\"", "collector.mass=\"3 kg\""]);
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        !out.status.success() && err.contains("--set") && err.contains("not both"),
        "{err}"
    );
}

/// `run --record` never overwrites a recording: the second run is refused before it
/// starts, naming the folder, and the first manifest is untouched.
#[test]
fn run_record_refuses_a_folder_that_holds_a_recording() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let run = || {
        bin()
            .args([
                "run",
                "--interface",
                "inprocess",
                "--ticks",
                "50",
                "--record",
            ])
            .arg(&rec)
            .output()
            .unwrap()
    };
    assert!(run().status.success());
    let manifest = std::fs::read(rec.join("manifest.json")).unwrap();
    let out = run();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("holds a recording already") && err.contains(rec.to_str().unwrap()),
        "{err}"
    );
    assert_eq!(std::fs::read(rec.join("manifest.json")).unwrap(), manifest);
}

/// An OS error is printed once, and a missing interface suggests the in-process bus.
#[test]
fn errors_print_their_cause_once() {
    let out = bin()
        .args(["run", "--interface", "inprocess", "--ticks", "10"])
        .args(["--record", "/proc/nonexistent/rec"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.matches("No such file or directory").count(), 1, "{err}");
    let out = bin()
        .args(["run", "--ticks", "10", "--set", "hil.interface=\"nosuch0\""])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert_eq!(err.matches("No such device").count(), 1, "{err}");
    assert!(err.contains("--interface inprocess"), "{err}");
}

#[test]
fn dbc_command_prints_the_committed_contract() {
    let out = bin().arg("dbc").output().unwrap();
    let committed = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/hil-config/collector-hil.dbc"
    ))
    .unwrap();
    assert_eq!(String::from_utf8_lossy(&out.stdout), committed);
}

#[test]
fn dbc_command_writes_the_configured_ids() {
    let out = bin()
        .args(["dbc", "-c", "hil-config/closed-loop-demo.toml"])
        .args(["--set", "hil.ids.damper_command=0x321"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        text.contains("BO_ 801 DamperCommand: 8 Controller"),
        "{text}"
    );
    assert!(!text.contains("BO_ 512 "), "{text}");
}

#[test]
fn log_format_json_writes_one_object_per_line() {
    let dir = tempfile::tempdir().unwrap();
    let sock = format!(
        "hil.control_socket=\"{}\"",
        dir.path().join("c.sock").display()
    );
    let out = bin()
        .args(["--log-format", "json", "run", "--interface", "inprocess"])
        // The live endpoints announce themselves through the log too, not as plain lines.
        .args(["--ticks", "20", "--set", &sock])
        .args(["--http", "127.0.0.1:0", "--metrics", "127.0.0.1:0"])
        .output()
        .unwrap();
    assert!(out.status.success());
    let stderr = String::from_utf8_lossy(&out.stderr);
    let lines: Vec<serde_json::Value> = stderr
        .lines()
        .map(|l| serde_json::from_str(l).unwrap_or_else(|e| panic!("{e}: {l}")))
        .collect();
    assert!(
        lines
            .iter()
            .any(|v| v["level"] == "INFO" && v["fields"]["message"] == "plant ready"),
        "{stderr}"
    );
    for what in ["control socket: ", "dashboard: http://", "metrics: http://"] {
        assert!(
            lines.iter().any(|v| v["fields"]["message"]
                .as_str()
                .is_some_and(|m| m.starts_with(what))),
            "no {what:?} line in {stderr}"
        );
    }
}

#[test]
fn log_format_journald_needs_the_journal_socket() {
    let out = bin()
        .args(["--log-format", "journald", "check-config"])
        .arg("hil-config/tacrv-1972.toml")
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    if std::path::Path::new("/run/systemd/journal/socket").exists() {
        assert!(out.status.success(), "{stderr}");
    } else {
        assert_eq!(out.status.code(), Some(2));
        assert!(
            stderr.contains("journald") && stderr.contains("/run/systemd/journal/socket"),
            "{stderr}"
        );
    }
}

/// `analyze | head -1` and the like: a printing command whose stdout is closed ends
/// quietly (killed by SIGPIPE, as other Unix tools are), not with a panic and exit 101.
#[test]
fn printing_commands_end_quietly_when_stdout_is_closed() {
    use std::os::unix::process::ExitStatusExt;
    for args in [
        &["analyze", "-c", "aerotrain-preload"][..],
        &["analyze", "--json"],
        &["check-config", "tacrv-1972"],
        &["dbc"],
    ] {
        // The read end is gone before the child starts, so its first write fails whatever
        // the timing; reading a line first and then closing would race the rest of the
        // output into the pipe buffer, and the test would pass by luck without the fix.
        let (reader, writer) = std::io::pipe().unwrap();
        drop(reader);
        let out = bin().args(args).stdout(writer).output().unwrap();
        let stderr = String::from_utf8_lossy(&out.stderr);
        assert_ne!(out.status.code(), Some(101), "{args:?}: {stderr}");
        assert!(
            !stderr.contains("panicked") && !stderr.contains("Broken pipe"),
            "{args:?}: {stderr}"
        );
        assert!(
            out.status.success() || out.status.signal() == Some(libc::SIGPIPE),
            "{args:?}: {:?} {stderr}",
            out.status
        );
    }
}

/// The daemons keep SIGPIPE ignored: a control or dashboard client that hangs up must
/// cost the plant an EPIPE on that connection, not its life.
#[test]
fn run_keeps_sigpipe_ignored() {
    use std::io::BufRead;
    let dir = tempfile::tempdir().unwrap();
    let sock = format!(
        "hil.control_socket=\"{}\"",
        dir.path().join("c.sock").display()
    );
    let mut child = bin()
        .args(["run", "--interface", "inprocess", "--set", &sock])
        .stdout(std::process::Stdio::null())
        .stderr(std::process::Stdio::piped())
        .spawn()
        .unwrap();
    // Once the plant is ready, any change the command makes to the disposition is made.
    let mut stderr = std::io::BufReader::new(child.stderr.take().unwrap());
    let mut seen = String::new();
    while !seen.contains("plant ready") {
        let mut line = String::new();
        if stderr.read_line(&mut line).unwrap() == 0 {
            break;
        }
        seen += &line;
    }
    let status = std::fs::read_to_string(format!("/proc/{}/status", child.id())).unwrap();
    // SAFETY: kill(2) on our own child's pid.
    unsafe { libc::kill(child.id() as libc::pid_t, libc::SIGTERM) };
    child.wait().unwrap();
    assert!(seen.contains("plant ready"), "{seen}");
    let ignored = status
        .lines()
        .find_map(|l| l.strip_prefix("SigIgn:"))
        .map(|m| u64::from_str_radix(m.trim(), 16).unwrap())
        .unwrap();
    assert_ne!(ignored & (1 << (libc::SIGPIPE - 1)), 0, "{status}");
}

/// Reports and plots get the usual `0666 & !umask` like any file the user creates, not
/// the temporary's 0600: CI or a web server running as another user must read them.
#[test]
fn output_files_follow_the_umask() {
    use std::os::unix::fs::PermissionsExt;
    for (umask, mode) in [("022", 0o644), ("027", 0o640)] {
        let dir = tempfile::tempdir().unwrap();
        // umask is process-wide: set it in a shell for the child, not in this
        // multi-threaded test process.
        let out = Command::new("sh")
            .current_dir(env!("CARGO_MANIFEST_DIR"))
            .args(["-c", "umask \"$1\"; shift; exec \"$@\"", "sh", umask])
            .arg(env!("CARGO_BIN_EXE_collector-hil"))
            .args([
                "sweep", "--from", "50 mph", "--to", "52 mph", "--step", "1 mph",
            ])
            .args(["--duration", "0.5 s", "--window", "0.2 s", "-o"])
            .arg(dir.path())
            .output()
            .unwrap();
        assert!(
            out.status.success(),
            "{}",
            String::from_utf8_lossy(&out.stderr)
        );
        for name in ["sweep.csv", "sweep.svg"] {
            let m = std::fs::metadata(dir.path().join(name)).unwrap();
            assert_eq!(
                m.permissions().mode() & 0o777,
                mode,
                "{name} under umask {umask}"
            );
        }
    }
}
