//! The loop's cost and the command round trip over a real `vcan0` (issue 18): `run` at
//! 1 kHz with the reference controller as an outside process (`controller --echo-tick`),
//! its user + system time per second of wall time beside `cangen` sending the same
//! frame rate, and the round trip's distribution. A measurement, printed: nothing here
//! passes or fails on timing (the VM is emulated). Ignored by default; `VCAN_FILTER=
//! it::vcan_bench scripts/vcan-test` runs it. `COLLECTOR_HIL_BENCH_S` sets the seconds
//! (default 60).

use std::io::Read;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

const IFACE: &str = "vcan0";

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_collector-hil"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

/// A finished child: wall time, user + system CPU seconds (wait4's rusage), stdout.
struct Finished {
    wall: f64,
    cpu: f64,
    user: f64,
    sys: f64,
    code: Option<i32>,
    stdout: String,
}

/// Start `cmd`; once `stop` (if given) is set, SIGINT it; wait with wait4 for its rusage.
fn measured(
    cmd: &mut Command,
    stop: Option<std::sync::Arc<std::sync::atomic::AtomicBool>>,
) -> Finished {
    let start = Instant::now();
    let mut child = cmd
        .stdout(Stdio::piped())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let pid = child.id() as libc::pid_t;
    let mut out = child.stdout.take().unwrap();
    let reader = std::thread::spawn(move || {
        let mut s = String::new();
        out.read_to_string(&mut s).unwrap();
        s
    });
    if let Some(stop) = stop {
        while !stop.load(std::sync::atomic::Ordering::Relaxed) {
            std::thread::sleep(Duration::from_millis(50));
        }
        // SAFETY: kill(2) on our own child.
        unsafe { libc::kill(pid, libc::SIGINT) };
    }
    let mut status = 0;
    // SAFETY: rusage is plain data filled by wait4 for our own child.
    let mut ru: libc::rusage = unsafe { std::mem::zeroed() };
    let r = unsafe { libc::wait4(pid, &mut status, 0, &mut ru) };
    assert_eq!(r, pid, "wait4: {}", std::io::Error::last_os_error());
    let wall = start.elapsed().as_secs_f64();
    let secs = |t: libc::timeval| t.tv_sec as f64 + t.tv_usec as f64 * 1e-6;
    let (user, sys) = (secs(ru.ru_utime), secs(ru.ru_stime));
    // The child is reaped by wait4; std's handle must not wait again.
    std::mem::forget(child);
    Finished {
        wall,
        cpu: user + sys,
        user,
        sys,
        code: libc::WIFEXITED(status).then(|| libc::WEXITSTATUS(status)),
        stdout: reader.join().unwrap(),
    }
}

/// The number after `key` in `text` (e.g. "ran 60000 ticks" with key "ran ").
fn number_after(text: &str, key: &str) -> Option<f64> {
    let i = text.find(key)? + key.len();
    text[i..]
        .split(|c: char| !(c.is_ascii_digit() || c == '.'))
        .next()?
        .parse()
        .ok()
}

#[test]
#[ignore = "needs vcan0 and can-utils: scripts/vcan-test"]
fn vcan_run_cpu_beside_cangen_and_the_round_trip_with_an_outside_controller() {
    let seconds: u64 = std::env::var("COLLECTOR_HIL_BENCH_S")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(60);
    let ticks = seconds * 1000;
    let rate = ["--set", "hil.rate=\"1 kHz\""];
    // The outside controller, answering each tick with its tick echoed; stopped (SIGINT)
    // once the plant's run is over, however long the emulated VM made it.
    let done = std::sync::Arc::new(std::sync::atomic::AtomicBool::new(false));
    let ctl = {
        let done = done.clone();
        std::thread::spawn(move || {
            measured(
                bin()
                    .args(["controller", "--interface", IFACE, "--echo-tick"])
                    .args(rate),
                Some(done),
            )
        })
    };
    std::thread::sleep(Duration::from_millis(500));
    let run = measured(
        bin()
            .args(["run", "--interface", IFACE, "--round-trip"])
            .args(["--ticks", &ticks.to_string()])
            .args(rate),
        None,
    );
    done.store(true, std::sync::atomic::Ordering::Relaxed);
    let ctl = ctl.join().unwrap();
    assert_eq!(run.code, Some(0), "{}", run.stdout);
    assert_eq!(ctl.code, Some(0), "{}", ctl.stdout);
    // Three frames a tick and PlantStatus every tenth (README), less what the queue refused.
    let ran = number_after(&run.stdout, "ran ").expect("ran N ticks");
    let refused = number_after(&run.stdout, "tx dropped ").unwrap_or(0.0);
    let sent = ran * 3.0 + (ran / 10.0).floor() - refused;
    let fps = sent / run.wall;
    // cangen at the same frame rate (-g is the gap in ms), for at most 20 s of frames: in
    // the emulated VM it falls short of the rate, so CPU per frame is compared too.
    let gap_ms = 1000.0 / fps;
    let n = (fps * (run.wall.min(20.0))).round() as u64;
    let cangen = measured(
        Command::new("cangen").args([
            IFACE,
            "-g",
            &format!("{gap_ms:.3}"),
            "-I",
            "123",
            "-L",
            "8",
            "-n",
            &n.to_string(),
        ]),
        None,
    );
    assert_eq!(cangen.code, Some(0));
    let pct = |f: &Finished| 100.0 * f.cpu / f.wall;
    println!("vcan bench ({seconds} s, 1 kHz):");
    println!(
        "  run:        wall {:.1} s, user {:.2} s, sys {:.2} s: {:.2} % of one core, {:.0} frames/s sent",
        run.wall,
        run.user,
        run.sys,
        pct(&run),
        fps
    );
    println!(
        "  cangen:     wall {:.1} s, user {:.2} s, sys {:.2} s: {:.2} % of one core, {n} frames = {:.0} frames/s (-g {gap_ms:.3})",
        cangen.wall,
        cangen.user,
        cangen.sys,
        pct(&cangen),
        n as f64 / cangen.wall
    );
    println!(
        "  controller: wall {:.1} s, user {:.2} s, sys {:.2} s: {:.2} % of one core (after each answer it sleeps 3/4 of a period, then polls every 50 µs)",
        ctl.wall,
        ctl.user,
        ctl.sys,
        pct(&ctl)
    );
    println!(
        "  ratio run / cangen: {:.2} (CPU per wall second), {:.2} (CPU per frame sent)",
        pct(&run) / pct(&cangen),
        (run.cpu / sent) / (cangen.cpu / n as f64)
    );
    for l in run.stdout.lines().filter(|l| {
        l.starts_with("ran ")
            || l.starts_with("timing:")
            || l.starts_with("frames")
            || l.starts_with("counters:")
            || l.starts_with("round trip")
            || l.starts_with("  ")
    }) {
        println!("  | {l}");
    }
    for l in ctl.stdout.lines() {
        println!("  | {l}");
    }
    assert!(
        run.stdout.contains("round trip") && !run.stdout.contains(": 0 commands matched"),
        "{}",
        run.stdout
    );
}
