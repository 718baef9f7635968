//! Issue 11 on a real bus (`vcan0` in a real kernel; ignored by default, `scripts/vcan-test`
//! runs it): `run` on the window model with heave from `VehicleMotion` frames sent by the
//! bench, the kernel filter letting that id through and keeping a neighbour out, and the
//! recording replaying identical. Function, never timing.

use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

use collector_hil::can::{Bus, SocketCanBus, VEHICLE_MOTION, encode_message};

const IFACE: &str = "vcan0";

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_collector-hil"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn count_before(text: &str, what: &str) -> u64 {
    let at = text
        .find(what)
        .unwrap_or_else(|| panic!("no `{what}` in:\n{text}"));
    text[..at]
        .split_whitespace()
        .last()
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("no count before `{what}` in:\n{text}"))
}

#[test]
#[ignore = "needs vcan0: run scripts/vcan-test"]
fn vcan_window_model_takes_heave_from_vehicle_motion_frames_and_replays_identical() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let mut run = bin();
    run.args(["run", "--interface", IFACE, "--ticks", "400"]);
    for s in [
        "hil.rate=\"100 Hz\"",
        "rail_model.kind=\"window\"",
        "rail_model.support=\"continuous\"",
        "rail_model.spans_behind=2",
        "rail_model.spans_ahead=2",
        "rail_model.suspension_stiffness=\"40 lbf/in\"",
        "rail_model.heave_from_bus=true",
    ] {
        run.args(["--set", s]);
    }
    let mut child = run
        .arg("--record")
        .arg(&rec)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The bench's vehicle model: 10 mm of heave, and a neighbouring id the plant does not read.
    let mut bus = SocketCanBus::open(IFACE).unwrap();
    let start = Instant::now();
    let mut k = 0u32;
    while child.try_wait().unwrap().is_none() {
        assert!(
            start.elapsed() < Duration::from_secs(300),
            "run did not finish"
        );
        let heave = encode_message(
            &VEHICLE_MOTION,
            VEHICLE_MOTION.default_id,
            &[10.0, 0.0, k as f64],
        )
        .0;
        let _ = bus.send(&heave);
        let mut other = heave;
        other.id = VEHICLE_MOTION.default_id + 1;
        let _ = bus.send(&other);
        k = k.wrapping_add(1);
        std::thread::sleep(Duration::from_millis(5));
    }
    let out = child.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}\n{}",
        String::from_utf8_lossy(&out.stderr)
    );
    eprintln!("{text}");
    assert!(
        text.contains("rail model: window, continuous rail"),
        "{text}"
    );
    assert!(text.contains("heave from VehicleMotion frames"), "{text}");
    // Taken through the kernel filter; the neighbour id never reached the plant.
    assert!(count_before(&text, "VehicleMotion +") > 50, "{text}");
    assert_eq!(count_before(&text, "rejected VehicleMotion"), 0, "{text}");
    assert_eq!(count_before(&text, "unknown id"), 0, "{text}");
    // The comparison goes to a folder of the test's own (the VM sees the tree read-only).
    let replay = bin()
        .arg("replay")
        .arg(&rec)
        .arg("-o")
        .arg(rec.with_extension("replayed"))
        .output()
        .unwrap();
    let r = String::from_utf8_lossy(&replay.stdout);
    assert!(
        r.contains("identical: 400 ticks"),
        "{r}\n{}",
        String::from_utf8_lossy(&replay.stderr)
    );
}
