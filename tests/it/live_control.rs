//! The control socket touches only what it owns (a file in its place is refused and left
//! alone, a stale socket is replaced), refuses connections beyond its cap, and the status
//! names the active recording.

use std::io::{BufRead, BufReader};
use std::os::unix::net::{UnixListener, UnixStream};
use std::path::Path;
use std::process::Stdio;
use std::time::{Duration, Instant};

use collector_hil::hil::live::Request;
use collector_hil::hil::live::control::MAX_CONNECTIONS;

use super::live::{Running, bin, http_get};

/// `run` with its control socket at `socket`, for a few ticks; exit status and stderr.
fn run_with_socket(socket: &Path) -> (Option<i32>, String) {
    let out = bin()
        .args([
            "run",
            "-c",
            "hil-config/closed-loop-demo.toml",
            "--interface",
            "inprocess",
            "--ticks",
            "200",
        ])
        .arg("--set")
        .arg(format!("hil.control_socket=\"{}\"", socket.display()))
        .stdout(Stdio::null())
        .stderr(Stdio::piped())
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn a_control_socket_path_naming_a_file_leaves_it_alone() {
    let dir = tempfile::tempdir().unwrap();
    let file = dir.path().join("closed-loop-demo.toml");
    std::fs::write(&file, "precious = true\n").unwrap();
    let (code, err) = run_with_socket(&file);
    assert_eq!(code, Some(2), "{err}");
    assert!(
        err.contains(&file.display().to_string()) && err.contains("a regular file"),
        "{err}"
    );
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "precious = true\n");

    let sub = dir.path().join("a-folder");
    std::fs::create_dir(&sub).unwrap();
    let (code, err) = run_with_socket(&sub);
    assert!(code == Some(2) && err.contains("a directory"), "{err}");
    assert!(sub.is_dir());

    let fifo = dir.path().join("fifo");
    let c = std::ffi::CString::new(fifo.to_str().unwrap()).unwrap();
    // SAFETY: mkfifo(3) on a NUL-terminated path we own.
    assert_eq!(unsafe { libc::mkfifo(c.as_ptr(), 0o600) }, 0);
    let (code, err) = run_with_socket(&fifo);
    assert!(code == Some(2) && err.contains("a FIFO"), "{err}");
    assert!(fifo.exists());

    let link = dir.path().join("link.sock");
    std::os::unix::fs::symlink(&file, &link).unwrap();
    let (code, err) = run_with_socket(&link);
    assert!(code == Some(2) && err.contains("a symbolic link"), "{err}");
    assert_eq!(std::fs::read_to_string(&file).unwrap(), "precious = true\n");

    // A socket nobody listens on is stale: replaced, and the run goes ahead.
    let stale = dir.path().join("stale.sock");
    drop(UnixListener::bind(&stale).unwrap());
    assert!(stale.exists());
    let (code, err) = run_with_socket(&stale);
    assert_eq!(code, Some(0), "{err}");
}

#[test]
fn control_connections_beyond_the_cap_are_refused() {
    let run = Running::start(&[]);
    let held: Vec<UnixStream> = (0..MAX_CONNECTIONS)
        .map(|_| UnixStream::connect(&run.socket).unwrap())
        .collect();
    // The accept thread takes connections in order: the next one is over the cap.
    let extra = UnixStream::connect(&run.socket).unwrap();
    extra
        .set_read_timeout(Some(Duration::from_secs(5)))
        .unwrap();
    let mut line = String::new();
    BufReader::new(&extra).read_line(&mut line).unwrap();
    assert!(
        line.contains("too many control connections") && line.contains("\"ok\":false"),
        "{line}"
    );
    drop(held);
    // Their slots come back once their threads see the close.
    let start = Instant::now();
    loop {
        let ok = collector_hil::hil::live::control::send(
            &run.socket,
            &Request::Status,
            Duration::from_secs(5),
        )
        .is_ok_and(|v| v["ok"] == true);
        if ok {
            break;
        }
        assert!(start.elapsed() < Duration::from_secs(10), "slots not freed");
        std::thread::sleep(Duration::from_millis(50));
    }
}

#[test]
fn status_and_dashboard_name_the_recording_of_run_record() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let run = Running::start(&["--record", rec.to_str().unwrap(), "--http", "127.0.0.1:0"]);
    let status = run.json(&Request::Status);
    assert_eq!(
        status["recording"].as_str(),
        Some(rec.to_str().unwrap()),
        "{status}"
    );
    let url = format!("{}api/status", run.dashboard.as_ref().unwrap());
    let web: serde_json::Value = serde_json::from_str(&http_get(&url)).unwrap();
    assert_eq!(web["recording"], status["recording"], "{web}");
    let (ok, out) = {
        let out = bin()
            .args(["ctl", "--socket"])
            .arg(&run.socket)
            .arg("status")
            .output()
            .unwrap();
        (
            out.status.success(),
            String::from_utf8_lossy(&out.stdout).into_owned(),
        )
    };
    assert!(
        ok && out.contains(&format!("recording: {}", rec.display())),
        "{out}"
    );
    // The page shows it.
    let page = http_get(run.dashboard.as_ref().unwrap());
    assert!(page.contains("id=\"recpill\""), "no recording indicator");
}
