//! The issue 8 matrix rows that need a real bus, on `vcan0` in a real kernel (ignored by
//! default; `scripts/vcan-test` runs them, in a VM where this kernel has no CAN):
//! SIGTERM of `controller` and `replay-profile`, link down/up and delete/re-create under a
//! running plant and controller, a foreign flood and a command-id flood (kernel filter,
//! counted drops, flat memory), and a stalled controller (SIGSTOP: watchdog fallback,
//! SIGCONT: recovery). Function, never timing: rates are low and every wait is bounded.

use std::io::Read;
use std::path::Path;
use std::process::{Child, Command, Stdio};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

use collector_hil::can::{Bus, Frame, PLANT_STATUS, SocketCanBus, decode, signal};

const IFACE: &str = "vcan0";
const RATE: &str = "hil.rate=\"100 Hz\"";

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_collector-hil"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

/// A child killed if the test fails before it is waited for.
struct Proc(Option<Child>);

impl Proc {
    fn spawn(cmd: &mut Command) -> Proc {
        Proc(Some(
            cmd.stdout(Stdio::piped())
                .stderr(Stdio::piped())
                .spawn()
                .unwrap(),
        ))
    }
    fn pid(&self) -> libc::pid_t {
        self.0.as_ref().unwrap().id() as libc::pid_t
    }
    fn signal(&self, sig: libc::c_int) {
        // SAFETY: kill(2) on our own child.
        assert_eq!(unsafe { libc::kill(self.pid(), sig) }, 0);
    }
    fn alive(&mut self) -> bool {
        self.0.as_mut().unwrap().try_wait().unwrap().is_none()
    }
    /// SIGTERM, then wait (bounded): (exit code, stdout, stderr).
    fn stop(mut self) -> (Option<i32>, String, String) {
        self.signal(libc::SIGTERM);
        let mut c = self.0.take().unwrap();
        let start = Instant::now();
        let status = loop {
            if let Some(s) = c.try_wait().unwrap() {
                break s;
            }
            if start.elapsed() > Duration::from_secs(60) {
                let _ = c.kill();
                panic!("no exit within 60 s of SIGTERM");
            }
            std::thread::sleep(Duration::from_millis(20));
        };
        let (mut out, mut err) = (String::new(), String::new());
        c.stdout.take().unwrap().read_to_string(&mut out).unwrap();
        c.stderr.take().unwrap().read_to_string(&mut err).unwrap();
        (status.code(), out, err)
    }
}

impl Drop for Proc {
    fn drop(&mut self) {
        if let Some(mut c) = self.0.take() {
            let _ = c.kill();
            let _ = c.wait();
        }
    }
}

fn sh(cmd: &str) {
    let s = Command::new("sh").arg("-c").arg(cmd).status().unwrap();
    assert!(s.success(), "`{cmd}` failed");
}

fn lines(path: &Path) -> usize {
    std::fs::read(path)
        .map(|b| b.iter().filter(|&&c| c == b'\n').count())
        .unwrap_or(0)
}

/// Wait (bounded) until `path` has `n` lines.
fn wait_lines(path: &Path, n: usize, p: &mut Proc) {
    let start = Instant::now();
    while lines(path) < n {
        assert!(p.alive(), "exited early");
        assert!(
            start.elapsed() < Duration::from_secs(120),
            "only {} lines",
            lines(path)
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// Wait (bounded) for a frame with `id` on a fresh socket; returns its data.
fn wait_frame(id: u16, within: Duration) -> Option<[u8; 8]> {
    let start = Instant::now();
    let mut bus = loop {
        match SocketCanBus::open(IFACE) {
            Ok(b) => break b,
            Err(_) if start.elapsed() < within => std::thread::sleep(Duration::from_millis(50)),
            Err(e) => panic!("{IFACE}: {e}"),
        }
    };
    while start.elapsed() < within {
        match bus.try_recv() {
            Ok(Some(f)) if f.id == id => return Some(f.data),
            Ok(_) => std::thread::sleep(Duration::from_millis(1)),
            Err(_) => std::thread::sleep(Duration::from_millis(50)),
        }
    }
    None
}

fn plant(csv: &Path, extra: &[&str]) -> Proc {
    let mut c = bin();
    c.args(["run", "--interface", IFACE, "--telemetry"])
        .arg(csv)
        .args(["--set", RATE, "--set", "hil.watchdog=\"200 ms\""]);
    for e in extra {
        c.args(["--set", e]);
    }
    Proc::spawn(&mut c)
}

fn controller() -> Proc {
    Proc::spawn(bin().args(["controller", "--interface", IFACE, "--set", RATE]))
}

/// `n` from "... {n} {what}" in `text`.
fn count_before(text: &str, what: &str) -> u64 {
    let i = text
        .find(what)
        .unwrap_or_else(|| panic!("`{what}` not in:\n{text}"));
    text[..i]
        .split_whitespace()
        .last()
        .and_then(|w| w.trim_start_matches('(').parse().ok())
        .unwrap_or_else(|| panic!("no count before `{what}` in:\n{text}"))
}

fn vm_rss_kib(pid: libc::pid_t) -> u64 {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).unwrap();
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next()?.parse().ok())
        .unwrap()
}

#[test]
#[ignore = "needs vcan0: run scripts/vcan-test"]
fn vcan_sigterm_stops_controller_and_replay_profile_with_exit_0_and_summary() {
    let mut ctl = controller();
    // The controller is running when its commands are on the bus.
    assert!(
        wait_frame(0x200, Duration::from_secs(60)).is_some(),
        "no DamperCommand"
    );
    assert!(ctl.alive());
    let (code, out, err) = ctl.stop();
    assert_eq!(code, Some(0), "{out}\n{err}");
    assert!(out.contains("controller stopped after plant tick"), "{out}");
    assert!(out.contains("frames sent"), "{out}");

    let dir = tempfile::tempdir().unwrap();
    let profile = dir.path().join("p.csv");
    std::fs::write(&profile, "time_s,speed_mph\n0,0\n600,100\n").unwrap();
    let mut rp = Proc::spawn(bin().arg("replay-profile").arg(&profile).args([
        "--interface",
        IFACE,
        "--rate",
        "100 Hz",
    ]));
    assert!(
        wait_frame(0x201, Duration::from_secs(60)).is_some(),
        "no SpeedCommand"
    );
    assert!(rp.alive());
    let (code, out, err) = rp.stop();
    assert_eq!(code, Some(0), "{out}\n{err}");
    assert!(count_before(&out, "SpeedCommand frames") > 0, "{out}");
}

#[test]
#[ignore = "needs vcan0 and root (ip link): run scripts/vcan-test"]
fn vcan_link_down_up_and_delete_recreate_resume_without_restart() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("t.csv");
    let mut run = plant(&csv, &[]);
    let ctl = controller();
    wait_lines(&csv, 100, &mut run);
    assert!(
        wait_frame(0x101, Duration::from_secs(60)).is_some(),
        "no PlantMotion"
    );

    sh(&format!("ip link set {IFACE} down"));
    std::thread::sleep(Duration::from_secs(1));
    sh(&format!("ip link set {IFACE} up"));
    assert!(
        wait_frame(0x101, Duration::from_secs(60)).is_some(),
        "no PlantMotion within 60 s of link up"
    );

    sh(&format!("ip link delete {IFACE}"));
    std::thread::sleep(Duration::from_secs(1));
    sh(&format!(
        "ip link add dev {IFACE} type vcan && ip link set {IFACE} mtu 72 && ip link set {IFACE} up"
    ));
    assert!(
        wait_frame(0x101, Duration::from_secs(60)).is_some(),
        "no PlantMotion within 60 s of re-creating {IFACE}"
    );
    // The controller resumed too: its commands are back on the bus.
    assert!(
        wait_frame(0x200, Duration::from_secs(60)).is_some(),
        "no DamperCommand after re-creating {IFACE}"
    );
    assert!(run.alive(), "the plant exited");
    let (code, out, err) = run.stop();
    assert_eq!(code, Some(0), "{out}\n{err}");
    assert!(count_before(&out, "outage(s)") >= 2, "{out}");
    assert!(count_before(&out, "reconnect(s)") >= 2, "{out}");
    assert!(
        err.contains("bus error"),
        "no log line for the bus error:\n{err}"
    );
    let (code, cout, cerr) = ctl.stop();
    assert_eq!(code, Some(0), "{cout}\n{cerr}");
    assert!(count_before(&cout, "reconnect(s)") >= 1, "{cout}");
    // Telemetry ran on through the outages and ends whole.
    let text = std::fs::read_to_string(&csv).unwrap();
    assert!(text.ends_with('\n'));
}

/// Seconds of the command-id flood: `COLLECTOR_HIL_FLOOD_S` (3 in CI; 60 by hand for the
/// matrix's minute, `COLLECTOR_HIL_FLOOD_S=60 VCAN_FILTER=vcan_floods scripts/vcan-test`).
fn flood_seconds() -> u64 {
    std::env::var("COLLECTOR_HIL_FLOOD_S")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3)
}

#[test]
#[ignore = "needs vcan0 and can-utils: run scripts/vcan-test"]
fn vcan_floods_are_filtered_or_counted_memory_stays_flat_and_the_run_goes_on() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("t.csv");
    let mut run = plant(&csv, &[]);
    let ctl = controller();
    wait_lines(&csv, 200, &mut run);
    let rss_before = vm_rss_kib(run.pid());
    // A quiet window first: the share of periods executed without a flood, to compare.
    let secs = flood_seconds();
    let (q0, tq) = (lines(&csv), Instant::now());
    std::thread::sleep(Duration::from_secs(secs.min(10)));
    let quiet_share = (lines(&csv) - q0) as f64 / (tq.elapsed().as_secs_f64() * 100.0);
    // Foreign ids as fast as the kernel takes them, a bounded count.
    sh(&format!("cangen {IFACE} -g 0 -I 7FF -L 8 -n 50000"));
    // Then the command id at ten times the plant's rate, 1000 frames/s with random
    // payloads, beside the controller's own commands, for the flood's duration. Paced on
    // the elapsed milliseconds (a late wake-up sends the backlog), so the rate holds where
    // a sleep per frame (cangen -g 1: 387/s in the VM) cannot.
    let stop = Arc::new(AtomicBool::new(false));
    let flooder = {
        let stop = stop.clone();
        std::thread::spawn(move || {
            let mut bus = SocketCanBus::open(IFACE).unwrap();
            let start = Instant::now();
            let (mut sent, mut refused, mut x) = (0u64, 0u64, 0x9E37_79B9_7F4A_7C15u64);
            while !stop.load(Ordering::Relaxed) {
                let due = start.elapsed().as_millis() as u64;
                while sent < due {
                    x ^= x << 13;
                    x ^= x >> 7;
                    x ^= x << 17;
                    match bus.send(&Frame::new(0x200, x.to_le_bytes())) {
                        Ok(true) => sent += 1,
                        // Queue full: counted, tried again on the next wake-up.
                        Ok(false) => {
                            refused += 1;
                            break;
                        }
                        Err(e) => panic!("flood on {IFACE}: {e}"),
                    }
                }
                std::thread::sleep(Duration::from_micros(500));
            }
            (sent, refused, start.elapsed().as_secs_f64())
        })
    };
    let (lines0, t0) = (lines(&csv), Instant::now());
    let mut rss = vec![vm_rss_kib(run.pid())];
    while t0.elapsed() < Duration::from_secs(secs) {
        std::thread::sleep(Duration::from_secs(1));
        assert!(run.alive(), "the plant exited during the flood");
        rss.push(vm_rss_kib(run.pid()));
    }
    let lines1 = lines(&csv);
    let wall = t0.elapsed().as_secs_f64();
    stop.store(true, Ordering::Relaxed);
    let (sent, refused, flood_wall) = flooder.join().expect("the flood thread failed");
    // The loop ran through the flood and goes on after it.
    assert!(lines1 > lines0, "no tick executed during the flood");
    wait_lines(&csv, lines1 + 100, &mut run);
    let rss_after = vm_rss_kib(run.pid());
    rss.push(rss_after);
    let (code, out, err) = run.stop();
    assert_eq!(code, Some(0), "{out}\n{err}");
    let (ccode, cout, cerr) = ctl.stop();
    assert_eq!(ccode, Some(0), "{cout}\n{cerr}");
    // The kernel filter: not one foreign frame reached the plant.
    assert_eq!(count_before(&out, "unknown id"), 0, "{out}");
    // The command-id flood was received and rejected by reason (counter/range/...), and
    // what the queue could not hold was counted by the kernel.
    let rejected = count_before(&out, "rejected DamperCommand");
    assert!(rejected > 100, "{out}");
    let commands = count_before(&out, "valid DamperCommand") + rejected;
    let drops = count_before(&out, "dropped by the kernel");
    let controller = count_before(&cout, "frames sent");
    // Every flood frame reached the plant or its kernel drop count (none vanish
    // uncounted); beyond the flood the plant took in at most the controller's commands
    // (the two share one id; the controller started before and ran on after the plant).
    assert!(commands + drops >= sent, "{sent} sent:\n{out}");
    assert!(commands + drops <= sent + controller, "{out}\n{cout}");
    let periods = wall * 100.0;
    eprintln!("flood: {out}");
    eprintln!(
        "flood of {flood_wall:.1} s: {sent} command-id frames sent ({:.0}/s, {:.2}× the plant's \
         100 Hz), {refused} refused by a full queue; {} ticks executed of {periods:.0} periods \
         ({:.3}; {quiet_share:.3} in the quiet window before); {drops} kernel drops; RSS \
         {rss_before} KiB before, {}..{} KiB during, {rss_after} KiB after",
        sent as f64 / flood_wall,
        sent as f64 / flood_wall / 100.0,
        lines1 - lines0,
        (lines1 - lines0) as f64 / periods,
        rss.iter().min().unwrap(),
        rss.iter().max().unwrap(),
    );
    let peak = *rss.iter().max().unwrap();
    assert!(
        peak < rss_before + 8 * 1024,
        "RSS grew from {rss_before} KiB to {peak} KiB"
    );
}

#[test]
#[ignore = "needs vcan0: run scripts/vcan-test"]
fn vcan_stalled_controller_falls_back_then_recovers_on_sigcont() {
    let dir = tempfile::tempdir().unwrap();
    let csv = dir.path().join("t.csv");
    let mut run = plant(&csv, &[]);
    let ctl = controller();
    wait_lines(&csv, 100, &mut run);
    let stale = |want: bool| {
        let start = Instant::now();
        while start.elapsed() < Duration::from_secs(60) {
            if let Some(d) = wait_frame(PLANT_STATUS.default_id, Duration::from_secs(5))
                && (decode(signal::STATUS_COMMAND_STALE, &d) > 0.5) == want
            {
                return true;
            }
        }
        false
    };
    assert!(stale(false), "the controller never took over");
    ctl.signal(libc::SIGSTOP);
    assert!(
        stale(true),
        "no watchdog fallback with the controller stopped"
    );
    ctl.signal(libc::SIGCONT);
    assert!(stale(false), "no recovery after SIGCONT");
    let (code, out, err) = run.stop();
    assert_eq!(code, Some(0), "{out}\n{err}");
    assert!(out.contains("watchdog_fallbacks "), "{out}");
    drop(ctl);
}

/// Rows of a recording's CSV as (header, rows).
fn table(path: &Path) -> (Vec<String>, Vec<Vec<String>>) {
    let text = std::fs::read_to_string(path).unwrap();
    let mut lines = text.lines();
    let header = lines
        .next()
        .unwrap()
        .split(',')
        .map(str::to_string)
        .collect();
    let rows = lines
        .map(|l| l.split(',').map(str::to_string).collect())
        .collect();
    (header, rows)
}

/// The transmit path saturated by a token-bucket qdisc: `send` never blocks the loop,
/// what the queue refuses is counted (`tx dropped`) and marked unsent in the recording,
/// and sending resumes by itself when the qdisc goes.
#[test]
#[ignore = "needs vcan0, root and tc (sch_tbf): run scripts/vcan-test"]
fn vcan_saturated_tx_queue_drops_are_counted_and_sending_resumes() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, rec) = (dir.path().join("t.csv"), dir.path().join("rec"));
    let mut run = Proc::spawn(
        bin()
            .args(["run", "--interface", IFACE, "--telemetry"])
            .arg(&csv)
            .arg("--record")
            .arg(&rec)
            .args(["--set", RATE]),
    );
    wait_lines(&csv, 100, &mut run);
    // ~60 classical frames (16-byte skbs) a second pass; the plant sends ~300.
    sh(&format!(
        "tc qdisc add dev {IFACE} root tbf rate 8kbit burst 256 latency 20ms"
    ));
    let added = lines(&csv) as u64;
    wait_lines(&csv, added as usize + 300, &mut run);
    sh(&format!("tc qdisc del dev {IFACE} root"));
    let removed = lines(&csv) as u64;
    wait_lines(&csv, removed as usize + 300, &mut run);
    let (code, out, err) = run.stop();
    assert_eq!(code, Some(0), "{out}\n{err}");
    let timing = out.lines().find(|l| l.starts_with("timing:")).unwrap_or("");
    let dropped = count_before(timing, ", rx frames");
    eprintln!("tbf: {timing}");
    let (h, rows) = table(&rec.join("frames.csv"));
    let col = |n: &str| h.iter().position(|c| c == n).unwrap();
    let (tick, dir_, sent) = (col("tick"), col("dir"), col("sent"));
    let tx: Vec<(u64, bool)> = rows
        .iter()
        .filter(|r| r[dir_] == "tx")
        .map(|r| {
            (
                r[tick].parse().unwrap(),
                r[sent] == "true" || r[sent] == "1",
            )
        })
        .collect();
    let unsent = tx.iter().filter(|(_, s)| !s).count() as u64;
    assert!(
        unsent > 100,
        "only {unsent} frames refused under tbf: {timing}"
    );
    assert_eq!(dropped, unsent, "summary vs recording");
    // Sending resumed: after the last refused frame, only sent ones, and many of them (the
    // telemetry file lags the loop, so the removal's tick is not known exactly).
    let last_refused = tx.iter().rposition(|(_, s)| !s).unwrap();
    let after = tx.len() - 1 - last_refused;
    assert!(
        after > 200,
        "only {after} frames sent after the last refused one (tick {}): sending did not resume",
        tx[last_refused].0
    );
    assert!(
        tx[last_refused].0 <= removed + 300,
        "frames refused up to tick {}, the qdisc went at about tick {removed}",
        tx[last_refused].0
    );
}

/// A controller at a tenth of the plant's rate (100 Hz against 1 kHz, `hil.rate`'s lower
/// bound is 100 Hz; commands 10 ms apart inside a 200 ms watchdog): the plant takes every
/// command and stays commanded between them, holding the last force; nothing is rejected.
#[test]
#[ignore = "needs vcan0: run scripts/vcan-test"]
fn vcan_controller_at_a_tenth_of_the_rate_keeps_the_plant_commanded() {
    let dir = tempfile::tempdir().unwrap();
    let (csv, rec) = (dir.path().join("t.csv"), dir.path().join("rec"));
    let mut run = Proc::spawn(
        bin()
            .args(["run", "--interface", IFACE, "--telemetry"])
            .arg(&csv)
            .arg("--record")
            .arg(&rec)
            .args([
                "--set",
                "hil.rate=\"1 kHz\"",
                "--set",
                "hil.watchdog=\"200 ms\"",
            ]),
    );
    let ctl = controller();
    wait_lines(&csv, 1000, &mut run);
    let (code, out, err) = run.stop();
    assert_eq!(code, Some(0), "{out}\n{err}");
    let (ccode, cout, cerr) = ctl.stop();
    assert_eq!(ccode, Some(0), "{cout}\n{cerr}");
    eprintln!("slow controller: {out}\n{cout}");
    let valid = count_before(&out, "valid DamperCommand");
    let ticks = count_before(&out, "ticks in");
    let timing = out.lines().find(|l| l.starts_with("timing:")).unwrap_or("");
    let skipped = count_before(timing, ", telemetry dropped");
    // One command per controller tick: a fraction of the plant's periods (about a tenth on
    // a machine that keeps both rates; an emulated VM skips plant ticks, so only bounds).
    let periods = ticks + skipped;
    assert!(
        valid > 20 && valid * 2 < periods,
        "{valid} commands in {periods} plant periods ({skipped} skipped)"
    );
    // Nothing is rejected unless the kernel dropped frames first (a plant starved by an
    // emulated, loaded VM overflows its receive queue; each lost command shows as a
    // counter gap): the rejections are bounded by the drops, never more.
    let rejected = count_before(&out, "rejected DamperCommand");
    let kernel_drops = count_before(&out, "dropped by the kernel");
    assert!(
        rejected <= kernel_drops,
        "{rejected} rejected with {kernel_drops} kernel drops: {out}"
    );
    let (h, rows) = table(&rec.join("ticks.csv"));
    let stale = h.iter().position(|c| c == "command_stale").unwrap();
    // From the first command on (the controller starts after the plant).
    let first = rows
        .iter()
        .position(|r| r[stale] == "false" || r[stale] == "0")
        .expect("never commanded");
    let after = &rows[first..];
    let stale_ticks = after
        .iter()
        .filter(|r| r[stale] == "true" || r[stale] == "1")
        .count();
    assert!(
        stale_ticks * 10 < after.len(),
        "{stale_ticks} of {} ticks stale with commands every 100 ms",
        after.len()
    );
}
