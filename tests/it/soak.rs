//! Issue 8: a soak of the daemon. `run` on the in-process bus at 1 kHz with a full
//! recording for `COLLECTOR_HIL_SOAK_S` seconds (120 in CI; `COLLECTOR_HIL_SOAK_S=3600`
//! by hand): resident memory stays flat after the warm-up, every tick's deadline lies on
//! the period grid of the first (no drift, whatever the load: late ticks are skipped and
//! counted, never shifted), and the recording (with its MDF 4, written in chunks) is
//! complete without a memory peak at the close.

use std::io::Read;
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Resident set size of `pid`, KiB.
fn rss_kib(pid: u32) -> Option<u64> {
    let s = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    s.lines()
        .find_map(|l| l.strip_prefix("VmRSS:"))
        .and_then(|v| v.split_whitespace().next())
        .and_then(|v| v.parse().ok())
}

fn counted(text: &str, after: &str) -> u64 {
    text.split_once(after)
        .and_then(|(_, rest)| rest.split_whitespace().next())
        .and_then(|n| n.trim_end_matches(',').parse().ok())
        .unwrap_or_else(|| panic!("no `{after}N` in:\n{text}"))
}

#[test]
fn soak_memory_stays_flat_deadlines_stay_on_the_grid_and_the_recording_is_complete() {
    let secs: u64 = std::env::var("COLLECTOR_HIL_SOAK_S")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(120);
    let ticks = secs * 1000;
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let sock = format!(
        "hil.control_socket=\"{}\"",
        dir.path().join("c.sock").display()
    );
    let mut child = Command::new(env!("CARGO_BIN_EXE_collector-hil"))
        .current_dir(env!("CARGO_MANIFEST_DIR"))
        .args([
            "run",
            "--interface",
            "inprocess",
            "--ticks",
            &ticks.to_string(),
        ])
        .args(["--set", &sock, "--record"])
        .arg(&rec)
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let (mut out, mut err) = (child.stdout.take().unwrap(), child.stderr.take().unwrap());
    let out = std::thread::spawn(move || {
        let mut s = String::new();
        out.read_to_string(&mut s).unwrap();
        s
    });
    let err = std::thread::spawn(move || {
        let mut s = String::new();
        err.read_to_string(&mut s).unwrap();
        s
    });
    // RSS once a second; the first fifth (at least 10 s) is the warm-up.
    let warmup = Duration::from_secs((secs / 5).max(10));
    let start = Instant::now();
    // The loop's deadlines are on the wall-clock grid, so it ends `secs` after it starts
    // (plus start-up); what comes after is the close (files, MDF 4), which takes a few
    // MB once (measured +3.0 MB for 30 s, +3.9 MB for 120 s, +4.5 MB for 1 h: it does
    // not grow with the run) and is bounded separately.
    let running_until = Duration::from_secs(secs.saturating_sub(2));
    let (mut at_warmup, mut peak, mut close_peak) = (None, 0u64, 0u64);
    let status = loop {
        if let Some(s) = child.try_wait().unwrap() {
            break s;
        }
        if let Some(kib) = rss_kib(child.id())
            && start.elapsed() >= warmup
        {
            at_warmup.get_or_insert(kib);
            if start.elapsed() < running_until {
                peak = peak.max(kib);
            } else {
                close_peak = close_peak.max(kib);
            }
        }
        // Bounded: a hung daemon fails the test instead of hanging it.
        if start.elapsed() > Duration::from_secs(3 * secs + 120) {
            let _ = child.kill();
            panic!("run did not finish {ticks} ticks in {:?}", start.elapsed());
        }
        std::thread::sleep(Duration::from_secs(1));
    };
    let (out, err) = (out.join().unwrap(), err.join().unwrap());
    assert!(status.success(), "{status}\n{out}\n{err}");
    let at_warmup = at_warmup.expect("no RSS sample after the warm-up");
    println!(
        "soak {secs} s: RSS {at_warmup} KiB after {warmup:?}, peak {peak} KiB while running, \
         {close_peak} KiB at the close; {}",
        out.lines().find(|l| l.starts_with("timing:")).unwrap_or("")
    );
    assert!(
        peak <= at_warmup + 4096,
        "RSS grew from {at_warmup} KiB to {peak} KiB while running"
    );
    assert!(
        close_peak <= at_warmup + 16 * 1024,
        "RSS at the close {close_peak} KiB, {at_warmup} KiB after the warm-up"
    );

    // Every deadline (wake − latency) is the first one plus a whole number of periods,
    // increasing; the periods between the first and the last are the ticks run plus the
    // ticks skipped by re-phasing, except those the last tick's own overrun skipped
    // (counted after it, at most its latency and compute in periods, plus one).
    let text = std::fs::read_to_string(rec.join("ticks.csv")).unwrap();
    let mut lines = text.lines();
    let header: Vec<&str> = lines.next().unwrap().split(',').collect();
    let col = |name: &str| header.iter().position(|h| *h == name).unwrap();
    let (wall, latency, compute) = (col("wall_ns"), col("latency_ns"), col("compute_ns"));
    let period = 1_000_000u64;
    let mut first = None;
    let (mut last, mut last_late) = (0u64, 0u64);
    let mut rows = 0u64;
    for line in lines {
        let f: Vec<&str> = line.split(',').collect();
        let num = |k: usize| f[k].parse::<u64>().unwrap();
        let deadline = num(wall) - num(latency);
        let d0 = *first.get_or_insert(deadline);
        assert_eq!(
            (deadline - d0) % period,
            0,
            "row {rows}: deadline off the grid"
        );
        assert!(
            rows == 0 || deadline > last,
            "row {rows}: deadline not increasing"
        );
        last = deadline;
        last_late = num(latency) + num(compute);
        rows += 1;
    }
    assert_eq!(rows, ticks, "ticks.csv rows");
    let timing = out.lines().find(|l| l.starts_with("timing:")).unwrap_or("");
    let skipped = counted(timing, "skipped ticks ");
    let on_grid = (last - first.unwrap()) / period + 1;
    let after_last = (ticks + skipped).checked_sub(on_grid).unwrap_or_else(|| {
        panic!("{on_grid} periods on the grid > {ticks} ticks + {skipped} skipped")
    });
    assert!(
        after_last <= last_late / period + 1,
        "{after_last} skipped ticks not between recorded ticks (last tick {last_late} ns late)"
    );
    let manifest: serde_json::Value =
        serde_json::from_slice(&std::fs::read(rec.join("manifest.json")).unwrap()).unwrap();
    assert_eq!(manifest["records"]["complete"], true, "{manifest}");
    assert_eq!(manifest["ticks"].as_u64(), Some(ticks), "{manifest}");
}
