//! Live changes reaching the loop: a damping change at the tick boundary, requests through the
//! rings, the dashboard in headless Chromium, and live `set`/speed changes recorded and
//! replayed identical.

use collector_hil::hil::live::{Live, Request, StatusInfo};
use collector_hil::hil::rt::link::{self, LiveParams, link};
use collector_hil::hil::rt::plant::{Plant, SpeedOverride};
use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::Command;

use super::live::*;

fn live_params(cfg: &collector_hil::config::Config) -> LiveParams {
    LiveParams {
        model: cfg.model.clone(),
        actuator: cfg.hil.plant.actuator,
        watchdog_periods: cfg.hil.plant.watchdog_periods,
        resync_commands: cfg.hil.plant.resync_commands,
    }
}

/// Largest |collector displacement| over ticks `from..to` of a plant run at a constant speed,
/// with the damping ratio switched to `switch` (if any) at tick `from`, through the loop's
/// own apply path.
fn amplitude_after(switch: Option<f64>, from: u64, to: u64) -> f64 {
    let cfg = super::preset("closed-loop-demo.toml", &[]);
    let h = &cfg.hil;
    let mut plant = Plant::new(cfg.model.clone(), h.integration, h.plant.clone());
    // 52.5 mph: the resonance the demo profile crosses.
    link::apply(
        &mut plant,
        link::Action::Speed(SpeedOverride::Constant(52.5 * 0.44704)),
    );
    let mut peak: f64 = 0.0;
    for t in 0..to {
        if t == from
            && let Some(z) = switch
        {
            let damped = super::preset(
                "closed-loop-demo.toml",
                &[&format!("collector.damping_ratio={z}")],
            );
            let out = link::apply(
                &mut plant,
                link::Action::Params(Box::new(live_params(&damped))),
            );
            assert!(matches!(out, link::Outcome::Swapped { tick, .. } if tick == from));
        }
        plant.tick();
        if t >= from {
            peak = peak.max(plant.outputs().collector_disp.abs());
        }
    }
    peak
}

#[test]
fn a_live_damping_change_takes_effect_at_the_tick_boundary() {
    // Same run up to tick 3000; from there one keeps the config, the other gets ξc = 0.3.
    let undamped = amplitude_after(None, 3000, 8000);
    let damped = amplitude_after(Some(0.3), 3000, 8000);
    assert!(damped < 0.8 * undamped, "damped {damped} vs {undamped}");
    // Switching to the same parameters changes nothing, bit for bit.
    let same = amplitude_after(Some(0.0), 3000, 8000);
    assert_eq!(same.to_bits(), undamped.to_bits());
}

#[test]
fn requests_reach_a_running_loop_through_the_rings() {
    use collector_hil::hil::rt::{LoopParams, SimClock, run_loop};
    use std::sync::Arc;
    use std::sync::atomic::{AtomicBool, Ordering};
    let cfg = super::preset("closed-loop-demo.toml", &[]);
    let h = &cfg.hil;
    let mut plant = Plant::new(cfg.model.clone(), h.integration, h.plant.clone());
    let (mut end, client, stats) = link(&h.plant.ids);
    let live = Arc::new(Live::new(
        client,
        stats,
        StatusInfo {
            rate_hz: 1000.0,
            ..Default::default()
        },
    ));
    let stop = Arc::new(AtomicBool::new(false));
    let (bus, _peer) = collector_hil::can::InProcessBus::pair(1 << 16);
    let driver = {
        let (live, stop) = (live.clone(), stop.clone());
        std::thread::spawn(move || {
            let r = live.handle(&Request::SetSpeed {
                speed: "36 km/h".into(),
            });
            let p = live.handle(&Request::Mark { label: "x".into() });
            stop.store(true, Ordering::Relaxed);
            (r, p)
        })
    };
    let mut bus = bus;
    // Simulated time: the loop spins as fast as it can until the driver is done.
    let params = LoopParams {
        period_ns: 1_000_000,
        overrun: h.overrun,
        max_ticks: Some(50_000_000),
    };
    run_loop(
        &mut plant,
        &mut bus,
        &mut SimClock::new(|_| 1000),
        params,
        &stop,
        None,
        &mut (),
        Some(&mut end),
    )
    .unwrap();
    let (r, p) = driver.join().unwrap();
    assert_eq!(r["ok"], true, "{r}");
    assert!(p["tick"].as_u64().unwrap() >= r["tick"].as_u64().unwrap());
    assert_eq!(plant.speed_override(), SpeedOverride::Constant(10.0));
    assert_eq!(live.stats().ticks.load(Ordering::Relaxed), plant.ticks());
    assert_eq!(
        live.stats().running.load(Ordering::Relaxed),
        0,
        "finish() marks the loop stopped"
    );
}

/// `node tests/browser/dashboard.mjs` present and runnable (CI installs chromium and playwright-core).
fn browser() -> Option<(PathBuf, PathBuf)> {
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let script = root.join("tests/browser/dashboard.mjs");
    let chromium =
        PathBuf::from(std::env::var_os("CHROMIUM").unwrap_or("/usr/bin/chromium".into()));
    let have = chromium.exists()
        && root
            .join("tests/browser/node_modules/playwright-core")
            .exists()
        && Command::new("node").arg("--version").output().is_ok();
    if !have {
        // CI must run it: there a missing browser is a failure, not a skip.
        assert!(
            std::env::var_os("CI").is_none(),
            "CI: chromium/node/playwright-core missing (see .ci/run)"
        );
        eprintln!(
            "skipping the browser test: needs /usr/bin/chromium, node and `npm ci --prefix tests/browser`"
        );
        return None;
    }
    Some((script, chromium))
}

#[test]
fn dashboard_in_headless_chromium() {
    let _cpu = super::cpu_heavy();
    let Some((script, chromium)) = browser() else {
        return;
    };
    let run = Running::start(&["--http", "127.0.0.1:0"]);
    let url = run.dashboard.clone().unwrap();
    let out_dir = Path::new(env!("CARGO_MANIFEST_DIR")).join("target/browser");
    std::fs::create_dir_all(&out_dir).unwrap();
    let shot = out_dir.join("dashboard.png");
    let _ = std::fs::remove_file(&shot);
    let out = Command::new("node")
        .arg(&script)
        .arg(&url)
        .arg(&shot)
        .env("CHROMIUM", &chromium)
        .output()
        .unwrap();
    let log = format!(
        "{}\n{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(out.status.success(), "browser test failed:\n{log}");
    let result: Value = serde_json::from_str(
        log.lines()
            .find(|l| l.starts_with("{\"result\""))
            .expect(&log),
    )
    .unwrap();
    let r = &result["result"];
    // What the page showed, checked here too (the script asserts as well).
    assert!(r["tick_after"].as_u64() > r["tick_before"].as_u64(), "{r}");
    assert!(
        r["samples_after"].as_u64() > r["samples_before"].as_u64(),
        "{r}"
    );
    assert_eq!(r["speed_after_kmh"].as_f64(), Some(123.0), "{r}");
    // The page's speed control went through the same path as the socket.
    assert_eq!(run.json(&Request::Status)["speed_source"], "constant");
    // So did its fault control: the socket knows the fault the page started and stopped.
    assert!(
        r["fault_text"]
            .as_str()
            .unwrap()
            .starts_with("actuator-passive at_tick="),
        "{r}"
    );
    assert!(
        r["fault_pill"].as_str().unwrap().contains("actuator"),
        "{r}"
    );
    assert_eq!(r["fault_pill_after"], "none", "{r}");
    let faults = run.json(&Request::Faults);
    let known = &faults["all"][0];
    assert_eq!(known["id"], r["fault_id"], "{faults}");
    assert!(
        known["end_tick"].as_u64() > known["start_tick"].as_u64(),
        "{faults}"
    );
    assert_eq!(faults["active"].as_array().unwrap().len(), 0, "{faults}");
    assert!(run.json(&Request::Stats)["fault_starts"].as_u64() >= Some(1));
    assert!(
        std::fs::metadata(&shot).unwrap().len() > 10_000,
        "screenshot too small"
    );
    assert!(run.stop().success());
}

/// `collector-hil replay DIR` with this events.csv in place of the recorded one: (exit
/// code, stdout + stderr).
fn replay_with_events(rec: &Path, events: &str) -> (Option<i32>, String) {
    std::fs::write(rec.join("events.csv"), events).unwrap();
    // The inputs are edited on purpose (a what-if on events.csv): past the hash check.
    let out = bin()
        .args(["replay", "--no-verify"])
        .arg(rec)
        .output()
        .unwrap();
    (
        out.status.code(),
        format!(
            "{}{}",
            String::from_utf8_lossy(&out.stdout),
            String::from_utf8_lossy(&out.stderr)
        ),
    )
}

/// Issue 10: a live `set` and a live speed change over the control socket are recorded in
/// events.csv and `replay` re-applies them at the tick boundary the loop did: the run
/// replays identical; without the `set` row it does not (first difference after it); a
/// bad row is an error naming events.csv, the tick and the value; and ticks whose row in
/// ticks.csv is lost get their speed from the recorded `speed` change.
#[test]
fn live_set_and_speed_changes_are_recorded_and_replay_identical() {
    use collector_hil::hil::recording::load_recording;
    use collector_hil::hil::replay;
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let mut run = Running::start(&["--ticks", "5000", "--record", rec.to_str().unwrap()]);
    run.wait_past(300);
    let (ok, out) = run.ctl(&["set", "rails.natural_frequency=130 rad/s"]);
    assert!(ok, "set: {out}");
    let t = run.json(&Request::Status)["tick"].as_u64().unwrap();
    run.wait_past(t + 300);
    let (ok, out) = run.ctl(&["set-speed", "80 km/h"]);
    assert!(ok, "set-speed: {out}");
    let status = run.child.wait().unwrap();
    assert!(status.success(), "{status}");

    let events = std::fs::read_to_string(rec.join("events.csv")).unwrap();
    let row = |kind: &str| -> (u64, String) {
        events
            .lines()
            .find_map(|l| {
                let mut f = l.splitn(3, ',');
                let tick = f.next()?.parse().ok()?;
                (f.next()? == kind).then(|| (tick, f.next().unwrap_or("").to_string()))
            })
            .unwrap_or_else(|| panic!("no {kind} row: {events}"))
    };
    let (set_at, set) = row("set");
    let (speed_at, speed) = row("speed");
    assert_eq!(set, "rails.natural_frequency=130 rad/s");
    assert_eq!(speed, format!("constant {:?} m/s", 80.0 / 3.6));
    assert!(set_at > 300 && speed_at > set_at + 300, "{events}");

    let (code, text) = replay_with_events(&rec, &events);
    assert_eq!(code, Some(0), "{text}");
    assert!(text.contains("identical: 5000 ticks"), "{text}");

    // Without the set row the same inputs drive the old plant: it differs, from the tick
    // after the change on.
    let without_set: String = events
        .lines()
        .filter(|l| !l.contains(",set,"))
        .map(|l| format!("{l}\n"))
        .collect();
    let (code, text) = replay_with_events(&rec, &without_set);
    assert_eq!(code, Some(1), "{text}");
    let first: u64 = text
        .split_once("differs: first at tick ")
        .and_then(|(_, r)| r.split(':').next())
        .and_then(|t| t.parse().ok())
        .unwrap_or_else(|| panic!("{text}"));
    assert!(
        first > set_at,
        "first difference at {first}, set at {set_at}"
    );

    // Bad rows: named by file, tick and value, exit 2, nothing replayed.
    for (bad, want) in [
        (
            "rails.natural_frequency=fast".to_string(),
            "rails.natural_frequency=fast",
        ),
        ("rails.modes=3".to_string(), "cannot change while running"),
        ("no-equals-sign".to_string(), "expected KEY=VALUE"),
    ] {
        let edited = events.replace(&set, &bad);
        let (code, text) = replay_with_events(&rec, &edited);
        assert_eq!(code, Some(2), "{bad}: {text}");
        assert!(
            text.contains("events.csv")
                && text.contains(&format!("tick {set_at}"))
                && text.contains(&bad)
                && text.contains(want),
            "{bad}: {text}"
        );
    }
    let edited = events.replace(&speed, "warp 9");
    let (code, text) = replay_with_events(&rec, &edited);
    assert_eq!(code, Some(2), "{text}");
    assert!(
        text.contains("events.csv") && text.contains(&format!("tick {speed_at}: speed `warp 9`")),
        "{text}"
    );
    std::fs::write(rec.join("events.csv"), &events).unwrap();

    // Ticks whose row is lost (a writer that fell behind): their speed is the live one.
    let mut r = load_recording(&rec).unwrap();
    // The recorded config, as `replay` loads it (relative paths from where it was recorded).
    let text = std::fs::read_to_string(rec.join(&r.manifest.config.file)).unwrap();
    let cfg = collector_hil::config::Config::parse_with_overrides(
        &text,
        &PathBuf::from(&r.manifest.config.source),
        &r.manifest.config.overrides,
    )
    .unwrap();
    let validate = cfg.live_validator();
    // A stretch after the speed change with no overrun in it: a tick without its row keeps
    // the overrun count of the row before, and the status frame carries it.
    let timing_at = |t: u64| {
        let x = r.ticks.iter().find(|x| x.tick == t).unwrap();
        (x.overruns, x.fault)
    };
    let from = (speed_at + 10..4_900)
        .find(|&t| timing_at(t - 1) == timing_at(t + 60))
        .expect("a quiet stretch");
    r.ticks.retain(|x| !(from..from + 50).contains(&x.tick));
    let setup = cfg.setup();
    let go = |r: &collector_hil::hil::recording::Recording| {
        replay::replay_with(r, &setup, Some(&validate)).unwrap()
    };
    let replayed = go(&r);
    assert!(replayed.identical(), "{:?}", replayed.first_difference);
    assert!(replayed.warnings.iter().any(|w| w.contains("50 ticks")));
    // Without the speed row those ticks run at the config's (profile) speed instead.
    r.events.retain(|e| e.kind != "speed");
    let d = go(&r)
        .first_difference
        .expect("differs without the speed row");
    assert_eq!(d.tick, from, "{d}");
    // The library entry point without a validator refuses a recorded `set`, naming it.
    let e = replay::replay(&r, &setup).expect_err("refused");
    assert!(e.to_string().contains("events.csv"), "{e}");
}
