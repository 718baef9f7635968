//! Hostile HTTP clients against a running plant's dashboard and metrics: each request
//! that once killed or froze the daemon, a DNS-rebinding POST, and more readers and
//! connections than the caps. The plant must live, answer others, ignore the hostile
//! POST, and stop promptly on SIGTERM. Bounds here are generous liveness bounds.

use std::io::{Read, Write};
use std::net::TcpStream;
use std::time::{Duration, Instant};

use collector_hil::hil::live::Request;
use serde_json::Value;

use super::live::{Running, http_get};

/// Liveness bound for one answer (not a timing claim).
const ANSWER: Duration = Duration::from_secs(5);

fn host_of(url: &str) -> String {
    let rest = url.strip_prefix("http://").unwrap();
    rest.split_once('/').map_or(rest, |(h, _)| h).to_string()
}

/// Send `req` on a fresh connection and return it with whatever came back within
/// [`ANSWER`] (up to the end of the head, or EOF).
fn send(host: &str, req: &[u8]) -> (TcpStream, String) {
    let mut s = TcpStream::connect(host).unwrap();
    s.set_read_timeout(Some(ANSWER)).unwrap();
    let _ = s.write_all(req);
    let got = read_head(&mut s);
    (s, got)
}

fn read_head(s: &mut TcpStream) -> String {
    let mut got = Vec::new();
    let mut buf = [0u8; 4096];
    let start = Instant::now();
    while !got.windows(4).any(|w| w == b"\r\n\r\n") && start.elapsed() < ANSWER {
        match s.read(&mut buf) {
            Ok(0) | Err(_) => break,
            Ok(n) => got.extend_from_slice(&buf[..n]),
        }
    }
    // A little of the body too, for the refusal's words.
    s.set_read_timeout(Some(Duration::from_millis(300)))
        .unwrap();
    if let Ok(n) = s.read(&mut buf) {
        got.extend_from_slice(&buf[..n]);
    }
    s.set_read_timeout(Some(ANSWER)).unwrap();
    String::from_utf8_lossy(&got).into_owned()
}

fn status_line(resp: &str) -> &str {
    resp.lines().next().unwrap_or("")
}

/// The plant is alive and its dashboard answers a plain request within the bound.
fn still_serving(run: &mut Running, host: &str, after: &str) {
    assert!(
        run.child.try_wait().unwrap().is_none(),
        "the plant died after {after}"
    );
    let start = Instant::now();
    let (_, resp) = send(
        host,
        format!("GET /api/status HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n").as_bytes(),
    );
    assert!(
        resp.starts_with("HTTP/1.1 200") && start.elapsed() < ANSWER,
        "after {after}, /api/status answered `{}` in {:?}",
        status_line(&resp),
        start.elapsed()
    );
    assert!(
        run.child.try_wait().unwrap().is_none(),
        "the plant died after {after}"
    );
}

/// SIGTERM; the exit status, within a generous bound.
fn terminate(run: &mut Running) -> std::process::ExitStatus {
    // SAFETY: plain kill(2) on our own child's pid.
    unsafe { libc::kill(run.child.id() as i32, libc::SIGTERM) };
    let start = Instant::now();
    loop {
        if let Some(s) = run.child.try_wait().unwrap() {
            return s;
        }
        assert!(
            start.elapsed() < Duration::from_secs(10),
            "SIGTERM: still running after 10 s"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

fn post(host: &str, named: &str, body: &str) -> String {
    send(
        host,
        format!(
            "POST /api/control HTTP/1.1\r\nHost: {named}\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
            body.len()
        )
        .as_bytes(),
    )
    .1
}

#[test]
fn huge_or_stalled_bodies_neither_kill_nor_freeze_the_plant() {
    let mut run = Running::start(&["--http", "127.0.0.1:0", "--metrics", "127.0.0.1:0"]);
    let web = host_of(run.dashboard.as_ref().unwrap());
    let metrics = host_of(run.metrics.as_ref().unwrap());
    for len in ["1000000000000", "18446744073709551615"] {
        for (host, head) in [
            (&metrics, "GET /metrics"),
            (&web, "POST /api/control"),
            (&web, "GET /api/status"),
        ] {
            let req = format!(
                "{head} HTTP/1.1\r\nHost: {host}\r\nContent-Type: application/json\r\nContent-Length: {len}\r\n\r\n{{\"cmd\":"
            );
            let (_s, resp) = send(host, req.as_bytes());
            let what = format!("`{head}` with Content-Length {len}");
            if head.starts_with("POST") {
                // 413 from the route; hyper itself refuses a length past u64::MAX - 2.
                assert!(
                    resp.starts_with("HTTP/1.1 4"),
                    "{what}: {}",
                    status_line(&resp)
                );
            }
            still_serving(&mut run, &web, &what);
        }
    }
    // Metrics still scrape, the counters move: the loop is running.
    let m = http_get(run.metrics.as_ref().unwrap());
    assert!(m.contains("collector_hil_ticks_total"), "{m}");

    // A client that promises a body and stalls: others are served meanwhile, and SIGTERM
    // does not wait for it.
    let (mut stalled, _) = {
        let mut s = TcpStream::connect(&web).unwrap();
        write!(
            s,
            "POST /api/control HTTP/1.1\r\nHost: {web}\r\nContent-Type: application/json\r\nContent-Length: 100\r\n\r\n{{\"cmd\":"
        )
        .unwrap();
        (s, ())
    };
    let mut second = TcpStream::connect(&web).unwrap();
    write!(
        second,
        "POST /api/control HTTP/1.1\r\nHost: {web}\r\nContent-Type: application/json\r\nContent-Length: 100\r\n\r\n"
    )
    .unwrap();
    for _ in 0..3 {
        still_serving(&mut run, &web, "a stalled body");
    }
    let status = terminate(&mut run);
    assert!(
        status.success(),
        "SIGTERM with a stalled client: {status:?}"
    );
    let _ = stalled.write_all(b"late");
}

#[test]
fn a_request_naming_another_host_changes_nothing() {
    let mut run = Running::start(&["--http", "127.0.0.1:0"]);
    let web = host_of(run.dashboard.as_ref().unwrap());
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rebound");
    let before = run.json(&Request::Status);
    for body in [
        r#"{"cmd":"set-speed","speed":"300 km/h"}"#.to_string(),
        r#"{"cmd":"fault-start","spec":"actuator-passive"}"#.to_string(),
        format!(r#"{{"cmd":"record-start","dir":"{}"}}"#, rec.display()),
        r#"{"cmd":"set","key":"collector.damping_ratio","value":"0.9"}"#.to_string(),
    ] {
        let resp = post(&web, "evil.example", &body);
        assert!(
            resp.starts_with("HTTP/1.1 421") && resp.contains("evil.example"),
            "a rebound POST {body}: {resp}"
        );
        let resp = post(&web, "evil.example:80", &body);
        assert!(resp.starts_with("HTTP/1.1 421"), "{resp}");
    }
    // Reading is refused too (a rebinding page could read the plant's state).
    let (_, resp) = send(
        &web,
        b"GET /api/status HTTP/1.1\r\nHost: evil.example\r\nConnection: close\r\n\r\n",
    );
    assert!(resp.starts_with("HTTP/1.1 421"), "{resp}");
    let after = run.json(&Request::Status);
    assert_eq!(after["speed_source"], before["speed_source"], "{after}");
    assert_eq!(after["faults"], Value::Array(vec![]), "{after}");
    assert_eq!(after["overrides"], before["overrides"], "{after}");
    assert!(after["recording"].is_null(), "{after}");
    assert!(
        !rec.exists(),
        "a rebound record-start wrote {}",
        rec.display()
    );
    // The bound address and localhost are accepted.
    let port = web.rsplit_once(':').unwrap().1;
    for named in [web.clone(), format!("localhost:{port}")] {
        let resp = post(&web, &named, r#"{"cmd":"status"}"#);
        assert!(resp.starts_with("HTTP/1.1 200"), "Host {named}: {resp}");
    }
    still_serving(&mut run, &web, "rebound requests");
    assert!(terminate(&mut run).success());
}

#[test]
fn an_allowed_host_name_is_accepted() {
    let mut run = Running::start(&["--http", "127.0.0.1:0", "--http-allow-host", "plant.lab"]);
    let web = host_of(run.dashboard.as_ref().unwrap());
    let port = web.rsplit_once(':').unwrap().1;
    let resp = post(&web, &format!("plant.lab:{port}"), r#"{"cmd":"status"}"#);
    assert!(resp.starts_with("HTTP/1.1 200"), "{resp}");
    let resp = post(&web, "plant.lab:1", r#"{"cmd":"status"}"#);
    assert!(resp.starts_with("HTTP/1.1 421"), "{resp}");
    assert!(terminate(&mut run).success());
}

fn open_events(host: &str) -> (TcpStream, String) {
    send(
        host,
        format!("GET /events HTTP/1.1\r\nHost: {host}\r\n\r\n").as_bytes(),
    )
}

#[test]
fn events_readers_and_connections_beyond_the_caps_are_refused() {
    let mut run = Running::start(&["--http", "127.0.0.1:0"]);
    let web = host_of(run.dashboard.as_ref().unwrap());
    let cap = collector_hil::hil::live::http::MAX_EVENT_READERS;
    let mut readers = Vec::new();
    for i in 0..cap {
        let (s, resp) = open_events(&web);
        assert!(
            resp.starts_with("HTTP/1.1 200") && resp.contains("text/event-stream"),
            "reader {i}: {resp}"
        );
        readers.push(s);
    }
    let (_, resp) = open_events(&web);
    assert!(
        resp.starts_with("HTTP/1.1 503") && resp.contains("too many /events readers"),
        "reader {}: {resp}",
        cap + 1
    );
    still_serving(&mut run, &web, "readers at the cap");
    // A reader that leaves frees its slot.
    drop(readers.pop());
    let start = Instant::now();
    loop {
        let (s, resp) = open_events(&web);
        if resp.starts_with("HTTP/1.1 200") {
            readers.push(s);
            break;
        }
        assert!(start.elapsed() < ANSWER * 2, "slot not freed: {resp}");
        std::thread::sleep(Duration::from_millis(100));
    }
    // Readers that stop reading do not hold up SIGTERM.
    assert!(terminate(&mut run).success());
    drop(readers);

    // The connection cap: two long-lived streams fill it, the third connection is refused.
    let mut run = Running::start(&["--http", "127.0.0.1:0", "--http-max-connections", "2"]);
    let web = host_of(run.dashboard.as_ref().unwrap());
    let held: Vec<_> = (0..2).map(|_| open_events(&web).0).collect();
    let (_, resp) = send(
        &web,
        format!("GET /api/status HTTP/1.1\r\nHost: {web}\r\nConnection: close\r\n\r\n").as_bytes(),
    );
    assert!(
        resp.starts_with("HTTP/1.1 503") && resp.contains("too many connections"),
        "{resp}"
    );
    drop(held);
    let start = Instant::now();
    loop {
        let (_, resp) = send(
            &web,
            format!("GET /api/status HTTP/1.1\r\nHost: {web}\r\nConnection: close\r\n\r\n")
                .as_bytes(),
        );
        if resp.starts_with("HTTP/1.1 200") {
            break;
        }
        assert!(
            start.elapsed() < ANSWER * 2,
            "connections not freed: {resp}"
        );
        std::thread::sleep(Duration::from_millis(100));
    }
    assert!(terminate(&mut run).success());
}

#[test]
fn a_host_without_a_port_names_port_80_and_case_does_not_matter() {
    use collector_hil::hil::live::http::Hosts;
    let on = |addr: &str, extra: &[&str]| {
        let extra: Vec<String> = extra.iter().map(|e| e.to_string()).collect();
        Hosts::new(addr.parse().unwrap(), &extra).unwrap()
    };
    // Port 80: what a browser sends for `http://127.0.0.1/` (the default port omitted).
    let web = on("127.0.0.1:80", &["plant.lab"]);
    for host in [
        "127.0.0.1",
        "127.0.0.1:80",
        "localhost",
        "LocalHost",
        "[::1]",
        "plant.lab",
        "PLANT.LAB:80",
    ] {
        assert!(web.allows(host), "port 80, Host `{host}` refused");
    }
    for host in [
        "127.0.0.1:8080",
        "evil.example",
        "evil.example:80",
        "plant.lab:1",
    ] {
        assert!(!web.allows(host), "port 80, Host `{host}` accepted");
    }
    let web = on("[::1]:80", &[]);
    assert!(web.allows("[::1]") && web.allows("[::1]:80"));
    // Any other port must be named: a Host without one means port 80, not this server.
    let web = on("127.0.0.1:8080", &["plant.lab"]);
    for host in ["127.0.0.1:8080", "LOCALHOST:8080", "Plant.Lab:8080"] {
        assert!(web.allows(host), "port 8080, Host `{host}` refused");
    }
    for host in ["127.0.0.1", "localhost", "plant.lab", "[::1]"] {
        assert!(!web.allows(host), "port 8080, Host `{host}` accepted");
    }
}

#[test]
fn a_request_with_two_host_headers_gets_400() {
    let mut run = Running::start(&["--http", "127.0.0.1:0", "--metrics", "127.0.0.1:0"]);
    let web = host_of(run.dashboard.as_ref().unwrap());
    let metrics = host_of(run.metrics.as_ref().unwrap());
    for (host, path) in [(&web, "/api/status"), (&web, "/"), (&metrics, "/metrics")] {
        // The same name twice, and this server then another (the first alone was checked).
        for second in [host.as_str(), "evil.example"] {
            let (_, resp) = send(
                host,
                format!(
                    "GET {path} HTTP/1.1\r\nHost: {host}\r\nHost: {second}\r\nConnection: close\r\n\r\n"
                )
                .as_bytes(),
            );
            assert!(
                resp.starts_with("HTTP/1.1 400") && resp.contains("exactly one Host header"),
                "{path} with Hosts {host} and {second}: {resp}"
            );
        }
    }
    // A control POST with a second Host changes nothing.
    let before = run.json(&Request::Status);
    let body = r#"{"cmd":"set-speed","speed":"300 km/h"}"#;
    let (_, resp) = send(
        &web,
        format!(
            "POST /api/control HTTP/1.1\r\nHost: {web}\r\nHost: evil.example\r\nContent-Type: application/json\r\nContent-Length: {}\r\nConnection: close\r\n\r\n{body}",
            body.len()
        )
        .as_bytes(),
    );
    assert!(resp.starts_with("HTTP/1.1 400"), "{resp}");
    let after = run.json(&Request::Status);
    assert_eq!(after["speed_source"], before["speed_source"], "{after}");
    still_serving(&mut run, &web, "two Host headers");
    assert!(terminate(&mut run).success());
}

#[test]
fn the_page_cannot_be_framed_and_no_answer_is_sniffed() {
    let mut run = Running::start(&["--http", "127.0.0.1:0", "--metrics", "127.0.0.1:0"]);
    let web = host_of(run.dashboard.as_ref().unwrap());
    let metrics = host_of(run.metrics.as_ref().unwrap());
    let get = |host: &str, path: &str| {
        let (_, resp) = send(
            host,
            format!("GET {path} HTTP/1.1\r\nHost: {host}\r\nConnection: close\r\n\r\n").as_bytes(),
        );
        // Header names are case-insensitive; hyper sends them in lower case.
        let head = resp.split("\r\n\r\n").next().unwrap().to_ascii_lowercase();
        assert!(head.starts_with("http/1.1 200"), "{path}: {resp}");
        head
    };
    let page = get(&web, "/");
    for h in [
        "x-frame-options: deny",
        "content-security-policy: frame-ancestors 'none'",
        "x-content-type-options: nosniff",
    ] {
        assert!(page.contains(h), "`/` lacks `{h}`: {page}");
    }
    // The page's script and style are inline: a policy naming script or style sources
    // (or a default) would stop them.
    let csp = page
        .lines()
        .find_map(|l| l.strip_prefix("content-security-policy: "))
        .unwrap();
    for d in ["default-src", "script-src", "style-src"] {
        assert!(
            !csp.contains(d),
            "the CSP `{csp}` would block the inline page"
        );
    }
    for path in ["/api/status", "/uPlot.min.js", "/no-such-page"] {
        let (_, resp) = send(
            &web,
            format!("GET {path} HTTP/1.1\r\nHost: {web}\r\nConnection: close\r\n\r\n").as_bytes(),
        );
        assert!(
            resp.to_ascii_lowercase()
                .contains("x-content-type-options: nosniff"),
            "{path}: {resp}"
        );
    }
    let (_, resp) = open_events(&web);
    assert!(
        resp.to_ascii_lowercase()
            .contains("x-content-type-options: nosniff"),
        "/events: {resp}"
    );
    assert!(get(&metrics, "/metrics").contains("x-content-type-options: nosniff"));
    assert!(terminate(&mut run).success());
}
