//! Live operation end to end: `run` on the in-process bus with its control socket, `ctl`,
//! the metrics endpoint (the dashboard in a browser and the live
//! changes through the loop are in `live_loop.rs`).

use std::io::{BufRead, BufReader, Read, Write};
use std::net::TcpStream;
use std::os::unix::fs::PermissionsExt;
use std::path::PathBuf;
use std::process::{Child, Command, Stdio};
use std::time::{Duration, Instant};

use collector_hil::hil::live::Request;
use collector_hil::hil::live::control;
use serde_json::Value;

pub(super) fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_collector-hil"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

/// A `collector-hil run` child with its live endpoints; killed on drop.
pub(super) struct Running {
    pub(super) child: Child,
    pub(super) socket: PathBuf,
    pub(super) dashboard: Option<String>,
    pub(super) metrics: Option<String>,
    _dir: tempfile::TempDir,
}

impl Running {
    pub(super) fn start(extra: &[&str]) -> Running {
        let dir = tempfile::tempdir().unwrap();
        let socket = dir.path().join("run/control.sock");
        let mut child = bin()
            .args([
                "run",
                "-c",
                "hil-config/closed-loop-demo.toml",
                "--interface",
                "inprocess",
            ])
            .arg("--set")
            .arg(format!("hil.control_socket=\"{}\"", socket.display()))
            .args(extra)
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .unwrap();
        let want_http = extra.contains(&"--http");
        let want_metrics = extra.contains(&"--metrics");
        let mut err = BufReader::new(child.stderr.take().unwrap());
        let (mut dashboard, mut metrics, mut sock) = (None, None, false);
        let mut seen = String::new();
        while !(sock && (dashboard.is_some() || !want_http) && (metrics.is_some() || !want_metrics))
        {
            let mut line = String::new();
            if err.read_line(&mut line).unwrap() == 0 {
                panic!("run exited before serving: {seen}");
            }
            seen.push_str(&line);
            // Log lines: `<time> INFO <target>: dashboard: http://…/ url=…`.
            let after = |key: &str| {
                line.split_once(key)
                    .and_then(|(_, rest)| rest.split_whitespace().next())
                    .map(str::to_string)
            };
            if let Some(u) = after("dashboard: ") {
                dashboard = Some(u);
            }
            if let Some(u) = after("metrics: ") {
                metrics = Some(u);
            }
            sock |= line.contains("control socket: ");
        }
        // Keep draining stderr so the child never blocks on a full pipe.
        std::thread::spawn(move || std::io::copy(&mut err, &mut std::io::sink()));
        let run = Running {
            child,
            socket,
            dashboard,
            metrics,
            _dir: dir,
        };
        // The servers come up just before the loop: wait for its first ticks.
        run.wait_past(0);
        run
    }

    /// `ctl ARGS`: success, and stdout then stderr (a refusal's reason is on stderr).
    pub(super) fn ctl(&self, args: &[&str]) -> (bool, String) {
        let (ok, out, err) = self.ctl_streams(args);
        (ok, out + &err)
    }

    fn ctl_streams(&self, args: &[&str]) -> (bool, String, String) {
        let out = bin()
            .arg("ctl")
            .arg("--socket")
            .arg(&self.socket)
            .args(args)
            .output()
            .unwrap();
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
            String::from_utf8_lossy(&out.stderr).into_owned(),
        )
    }

    pub(super) fn json(&self, req: &Request) -> Value {
        control::send(&self.socket, req, Duration::from_secs(5)).unwrap()
    }

    /// Wait until the plant is past `tick` (bounded: the test fails rather than hangs).
    pub(super) fn wait_past(&self, tick: u64) {
        let start = Instant::now();
        while self.json(&Request::Status)["tick"].as_u64().unwrap() <= tick + 2 {
            assert!(
                start.elapsed() < Duration::from_secs(30),
                "plant stuck at tick {tick}"
            );
            std::thread::sleep(Duration::from_millis(20));
        }
    }

    /// Ctrl-C, as a person stops it; the exit status.
    pub(super) fn stop(mut self) -> std::process::ExitStatus {
        // SAFETY: plain kill(2) on our own child's pid.
        unsafe { libc::kill(self.child.id() as i32, libc::SIGINT) };
        self.child.wait().unwrap()
    }
}

impl Drop for Running {
    fn drop(&mut self) {
        // A failed test must not leave the plant running.
        if let Ok(None) = self.child.try_wait() {
            let _ = self.child.kill();
            let _ = self.child.wait();
        }
    }
}

pub(super) fn http_get(url: &str) -> String {
    let rest = url.strip_prefix("http://").unwrap();
    let (host, path) = rest.split_once('/').unwrap();
    let mut s = TcpStream::connect(host).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(10))).unwrap();
    write!(
        s,
        "GET /{path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n"
    )
    .unwrap();
    let mut text = String::new();
    s.read_to_string(&mut text).unwrap();
    let (head, body) = text.split_once("\r\n\r\n").unwrap();
    assert!(head.starts_with("HTTP/1.1 200"), "{head}");
    body.to_string()
}

/// Prometheus text → (name with labels, value); comments checked for HELP/TYPE pairs.
pub(super) fn parse_metrics(text: &str) -> Vec<(String, f64)> {
    let mut out = Vec::new();
    let mut typed = 0;
    for line in text.lines() {
        if let Some(t) = line.strip_prefix("# TYPE ") {
            let kind = t.split_whitespace().nth(1).unwrap();
            assert!(["counter", "gauge", "histogram"].contains(&kind), "{line}");
            typed += 1;
            continue;
        }
        if line.starts_with('#') || line.is_empty() {
            continue;
        }
        let (name, value) = line
            .rsplit_once(' ')
            .unwrap_or_else(|| panic!("bad line {line}"));
        let v: f64 = if value == "+Inf" {
            f64::INFINITY
        } else {
            value
                .parse()
                .unwrap_or_else(|_| panic!("bad value in {line}"))
        };
        out.push((name.to_string(), v));
    }
    assert!(typed >= 20, "only {typed} metric families");
    assert!(text.trim_end().ends_with("# EOF"));
    out
}

pub(super) fn metric(m: &[(String, f64)], name: &str) -> f64 {
    m.iter()
        .find(|(n, _)| n == name)
        .unwrap_or_else(|| panic!("no {name}"))
        .1
}

#[test]
fn control_socket_and_metrics_on_a_running_plant() {
    let run = Running::start(&["--metrics", "127.0.0.1:0"]);
    let mode = std::fs::metadata(&run.socket).unwrap().permissions().mode();
    assert_eq!(mode & 0o777, 0o600, "socket mode {mode:o}");
    let parent = std::fs::metadata(run.socket.parent().unwrap())
        .unwrap()
        .permissions()
        .mode();
    assert_eq!(parent & 0o777, 0o700);

    // Human and JSON status.
    let (ok, text) = run.ctl(&["status"]);
    assert!(
        ok && text.contains("speed source: config") && text.contains("running: true"),
        "{text}"
    );
    let (ok, text) = run.ctl(&["--json", "status"]);
    let v: Value = serde_json::from_str(&text).unwrap();
    assert!(ok && v["ok"] == true && v["rate_hz"] == 1000.0, "{text}");

    // Set the speed: applied at a tick boundary, then the plant runs at it.
    let (ok, text) = run.ctl(&["--json", "set-speed", "100 km/h"]);
    assert!(ok, "{text}");
    let applied = serde_json::from_str::<Value>(&text).unwrap()["tick"]
        .as_u64()
        .unwrap();
    run.wait_past(applied);
    let s = run.json(&Request::Status);
    assert_eq!(s["speed_source"], "constant");
    assert!(
        (s["speed_km_per_h"].as_f64().unwrap() - 100.0).abs() < 1e-9,
        "{s}"
    );
    let (ok, _) = run.ctl(&["speed-source", "config"]);
    assert!(ok);

    // Parameters: validated like the config, refused with the key named.
    let (ok, text) = run.ctl(&["set", "collector.damping_ratio=0.2"]);
    assert!(ok, "{text}");
    let (ok, text) = run.ctl(&["set", "collector.preload=120 lbf"]);
    assert!(ok, "{text}");
    let s = run.json(&Request::Status);
    let o: Vec<&str> = s["overrides"]
        .as_array()
        .unwrap()
        .iter()
        .map(|x| x.as_str().unwrap())
        .collect();
    assert_eq!(
        o,
        ["collector.damping_ratio=0.2", "collector.preload=120 lbf"]
    );
    let bad = run.json(&Request::Set {
        key: "collector.damping_ratio".into(),
        value: "50".into(),
    });
    assert_eq!(bad["ok"], false);
    assert!(
        bad["error"]
            .as_str()
            .unwrap()
            .contains("collector.damping_ratio"),
        "{bad}"
    );
    let bad = run.json(&Request::Set {
        key: "hil.rate".into(),
        value: "\"2 kHz\"".into(),
    });
    assert!(
        bad["error"]
            .as_str()
            .unwrap()
            .contains("cannot change while running"),
        "{bad}"
    );
    let bad = run.json(&Request::SetSpeed {
        speed: "100".into(),
    });
    assert_eq!(bad["ok"], false, "a speed without a unit is refused");
    let (ok, text) = run.ctl(&["set-speed", "900 km/h"]);
    assert!(!ok && text.contains("655.35"), "{text}");
    // The reason goes to stderr with the exit status (scripts log stderr), not stdout.
    let (ok, out, err) = run.ctl_streams(&["fault", "start", "warp"]);
    assert!(
        !ok && out.is_empty()
            && err.contains("refused the request: ")
            && err.contains("unknown fault kind"),
        "stdout {out:?}, stderr {err:?}"
    );
    // Mark: answered with the tick it was taken at.
    let m = run.json(&Request::Mark {
        label: "bump".into(),
    });
    assert!(m["tick"].as_u64().unwrap() > applied, "{m}");
    // Nothing to stop: a clear refusal, not a silent success (starting is its own test).
    let r = run.json(&Request::RecordStop);
    assert_eq!(r["ok"], false, "{r}");
    // A malformed line gets an error line back, and the connection stays usable.
    let mut s = std::os::unix::net::UnixStream::connect(&run.socket).unwrap();
    s.set_read_timeout(Some(Duration::from_secs(5))).unwrap();
    writeln!(s, "{{\"cmd\":\"warp\"}}\n{{\"cmd\":\"status\"}}").unwrap();
    let mut lines = BufReader::new(&s).lines();
    let e: Value = serde_json::from_str(&lines.next().unwrap().unwrap()).unwrap();
    assert!(e["error"].as_str().unwrap().contains("bad request"), "{e}");
    let st: Value = serde_json::from_str(&lines.next().unwrap().unwrap()).unwrap();
    assert_eq!(st["ok"], true);

    // Metrics: parse the text, counters advance between scrapes, histograms are consistent.
    let url = run.metrics.clone().unwrap();
    let a = parse_metrics(&http_get(&url));
    std::thread::sleep(Duration::from_millis(300));
    let b = parse_metrics(&http_get(&url));
    assert!(metric(&b, "collector_hil_ticks_total") > metric(&a, "collector_hil_ticks_total"));
    let sent = metric(
        &b,
        "collector_hil_frames_sent_total{message=\"PlantForces\"}",
    );
    assert!(sent > 0.0 && sent <= metric(&b, "collector_hil_ticks_total"));
    assert_eq!(
        metric(
            &b,
            "collector_hil_commands_rejected_total{reason=\"counter\"}"
        ),
        0.0
    );
    assert_eq!(metric(&b, "collector_hil_running"), 1.0);
    let buckets: Vec<f64> = b
        .iter()
        .filter(|(n, _)| n.starts_with("collector_hil_loop_latency_seconds_bucket"))
        .map(|x| x.1)
        .collect();
    assert_eq!(buckets.len(), 17);
    assert!(
        buckets.windows(2).all(|w| w[0] <= w[1]),
        "cumulative buckets {buckets:?}"
    );
    assert_eq!(
        *buckets.last().unwrap(),
        metric(&b, "collector_hil_loop_latency_seconds_count")
    );
    assert!(metric(&b, "collector_hil_loop_compute_seconds_count") > 0.0);

    // Faults over the socket: started at a tick boundary, listed, in status and metrics,
    // refused with the reason, stopped.
    let (ok, text) = run.ctl(&[
        "--json",
        "fault",
        "start",
        "drop message=PlantRails every=2",
    ]);
    assert!(ok, "{text}");
    let v: Value = serde_json::from_str(&text).unwrap();
    let (id, at) = (v["id"].as_u64().unwrap(), v["tick"].as_u64().unwrap());
    assert_eq!(
        v["fault"],
        format!("drop message=PlantRails every=2 at_tick={at}")
    );
    run.wait_past(at);
    let (ok, text) = run.ctl(&["faults"]);
    assert!(
        ok && text.contains(&format!("[{id}] drop message=PlantRails every=2")),
        "{text}"
    );
    let s = run.json(&Request::Status);
    assert_eq!(s["fault_bits"]["frames"], true, "{s}");
    assert_eq!(s["fault_bits"]["actuator"], false, "{s}");
    let m = parse_metrics(&http_get(&url));
    assert_eq!(metric(&m, "collector_hil_active_faults"), 1.0);
    assert_eq!(
        metric(&m, "collector_hil_fault_active{category=\"frames\"}"),
        1.0
    );
    assert!(metric(&m, "collector_hil_fault_frames_dropped_total") > 0.0);
    let (ok, text) = run.ctl(&["fault", "start", "silence at=2s"]);
    assert!(!ok && text.contains("next tick"), "{text}");
    let (ok, text) = run.ctl(&["fault", "start", "warp"]);
    assert!(!ok && text.contains("unknown fault kind"), "{text}");
    let (ok, text) = run.ctl(&["fault", "stop", "17"]);
    assert!(!ok && text.contains("no such fault"), "{text}");
    let (ok, text) = run.ctl(&["--json", "fault", "stop", &id.to_string()]);
    assert!(ok, "{text}");
    let stopped = serde_json::from_str::<Value>(&text).unwrap()["tick"]
        .as_u64()
        .unwrap();
    run.wait_past(stopped);
    let s = run.json(&Request::Status);
    assert_eq!(s["faults"].as_array().unwrap().len(), 0, "{s}");
    assert_eq!(s["fault_bits"]["frames"], false, "{s}");
    let (ok, _) = run.ctl(&["fault", "stop", "all"]);
    assert!(ok);

    let socket = run.socket.clone();
    let status = run.stop();
    assert!(status.success(), "{status}");
    assert!(!socket.exists(), "socket file left behind");
}

/// Issue 10: `ctl record-start DIR`, a mark, `ctl record-stop` on a running plant: a complete
/// recording of that stretch (frames, ticks from mid-run, manifest closed by the stop, the
/// start and the mark in events.csv); a second start is refused while one runs.
#[test]
fn ctl_starts_and_stops_a_recording_with_a_mark() {
    let run = Running::start(&[]);
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("live-rec");
    let (ok, out) = run.ctl(&["record-start", rec.to_str().unwrap()]);
    assert!(ok, "record-start: {out}");
    let other = dir.path().join("other");
    let (ok, again) = run.ctl(&["record-start", other.to_str().unwrap()]);
    assert!(
        !ok && !other.exists(),
        "a second recording started: {again}"
    );
    let t = run.json(&Request::Status)["tick"].as_u64().unwrap();
    run.wait_past(t + 200);
    let (ok, out) = run.ctl(&["mark", "bump"]);
    assert!(ok, "mark: {out}");
    run.wait_past(t + 400);
    let (ok, out) = run.ctl(&["record-stop"]);
    assert!(ok, "record-stop: {out}");
    let (ok, out) = run.ctl(&["record-stop"]);
    assert!(!ok, "a second stop: {out}");
    assert!(run.stop().success());

    let m: Value =
        serde_json::from_slice(&std::fs::read(rec.join("manifest.json")).unwrap()).unwrap();
    assert!(
        m["exit_reason"]
            .as_str()
            .is_some_and(|r| r.starts_with("record-stop at tick")),
        "{m}"
    );
    assert!(m["ticks"].as_u64().unwrap() > t + 400, "{m}");
    assert!(
        m["records"]["frames_written"].as_u64().unwrap() > 600,
        "{m}"
    );
    let ticks = std::fs::read_to_string(rec.join("ticks.csv")).unwrap();
    let first: u64 = ticks
        .lines()
        .nth(1)
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        first > 1,
        "the recording starts mid-run, not at tick {first}"
    );
    assert!(ticks.lines().count() > 400);
    // The recording holds every tick up to the stop (the consumer polls the ring up to
    // 20 ms late; the stop waits for it).
    let stop: u64 = m["exit_reason"].as_str().unwrap()["record-stop at tick ".len()..]
        .parse()
        .unwrap();
    let last: u64 = ticks
        .lines()
        .last()
        .unwrap()
        .split(',')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert!(
        last >= stop,
        "the recording ends at tick {last}, the stop was at {stop}"
    );
    let events = std::fs::read_to_string(rec.join("events.csv")).unwrap();
    assert!(
        events.lines().any(|l| l.ends_with(",mark,bump")),
        "{events}"
    );
    assert!(rec.join("ticks.mf4").exists());
}

#[test]
fn non_loopback_dashboard_is_refused_without_the_config_key() {
    let dir = tempfile::tempdir().unwrap();
    let out = bin()
        .args([
            "run",
            "-c",
            "hil-config/closed-loop-demo.toml",
            "--interface",
            "inprocess",
            "--ticks",
            "10",
        ])
        .arg("--set")
        .arg(format!(
            "hil.control_socket=\"{}\"",
            dir.path().join("c.sock").display()
        ))
        .args(["--http", "0.0.0.0:0"])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(
        err.contains("not loopback") && err.contains("hil.http_allow_remote"),
        "{err}"
    );
}

#[test]
fn ctl_without_a_plant_says_where_it_looked() {
    let out = bin()
        .args([
            "ctl",
            "--socket",
            "/nonexistent/collector-hil.sock",
            "status",
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2));
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("/nonexistent/collector-hil.sock"), "{err}");
    assert_eq!(
        err.matches("No such file or directory").count(),
        1,
        "the cause once: {err}"
    );
}
