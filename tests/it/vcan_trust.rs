//! A link down/up on vcan0 during `test --controller reference` (in a real kernel; ignored
//! on the host, `scripts/vcan-test` runs it): the scenario goes on with the plant passive
//! while the bus is down, the verdict notes the outage, `test` does not end with an error,
//! and the recording of that run replays identical. Function, never timing: a low rate
//! and bounded waits.

use std::path::Path;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const IFACE: &str = "vcan0";

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_collector-hil"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn sh(cmd: &str) {
    let s = Command::new("sh").args(["-c", cmd]).status().unwrap();
    assert!(s.success(), "{cmd}: {s}");
}

fn lines(path: &Path) -> usize {
    std::fs::read(path)
        .map(|b| b.iter().filter(|&&c| c == b'\n').count())
        .unwrap_or(0)
}

#[test]
#[ignore = "needs vcan0 and root (ip link): run scripts/vcan-test"]
fn vcan_link_bounce_during_test_is_a_recorded_event_and_replays_identical() {
    let dir = tempfile::tempdir().unwrap();
    let scenario = dir.path().join("bounce.toml");
    let config = Path::new(env!("CARGO_MANIFEST_DIR")).join("hil-config/closed-loop-demo.toml");
    std::fs::write(
        &scenario,
        format!(
            "config = {:?}\nspeed = \"52.5 mph\"\nduration = \"40 s\"\nset = [\"hil.rate=\\\"100 Hz\\\"\"]\n\n\
             [[criterion]]\nquantity = \"collector_displacement_max\"\nlimit = \"500 mm\"\n",
            config.display().to_string()
        ),
    )
    .unwrap();
    let out = dir.path().join("out");
    let mut child = bin()
        .arg("test")
        .arg(&scenario)
        .args(["--interface", IFACE, "--controller", "reference", "-o"])
        .arg(&out)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let ticks_csv = out.join("bounce").join("ticks.csv");
    let start = Instant::now();
    while lines(&ticks_csv) < 300 {
        assert!(child.try_wait().unwrap().is_none(), "test ended early");
        assert!(
            start.elapsed() < Duration::from_secs(180),
            "no ticks after 180 s"
        );
        std::thread::sleep(Duration::from_millis(50));
    }
    sh(&format!("ip link set {IFACE} down"));
    std::thread::sleep(Duration::from_secs(1));
    sh(&format!("ip link set {IFACE} up"));
    let start = Instant::now();
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if start.elapsed() > Duration::from_secs(600) {
            let _ = child.kill();
            panic!("test did not end within 600 s");
        }
        std::thread::sleep(Duration::from_millis(100));
    };
    let o = child.wait_with_output().unwrap();
    let (stdout, stderr) = (
        String::from_utf8_lossy(&o.stdout),
        String::from_utf8_lossy(&o.stderr),
    );
    // A verdict, not an error (2): PASS, FAIL or INCONCLUSIVE on a slow VM.
    assert_ne!(status.code(), Some(2), "{status}\n{stdout}\n{stderr}");
    assert!(
        stdout.contains("the bus went down"),
        "the verdict does not note the outage:\n{stdout}"
    );
    let summary = std::fs::read_to_string(out.join("bounce").join("summary.json")).unwrap();
    assert!(summary.contains("the bus went down"), "{summary}");
    let r = bin()
        .arg("replay")
        .arg(out.join("bounce"))
        .arg("-o")
        .arg(dir.path().join("replayed"))
        .output()
        .unwrap();
    let (rout, rerr) = (
        String::from_utf8_lossy(&r.stdout),
        String::from_utf8_lossy(&r.stderr),
    );
    assert_eq!(r.status.code(), Some(0), "replay:\n{rout}\n{rerr}");
    assert!(rout.contains("identical"), "{rout}\n{rerr}");
}
