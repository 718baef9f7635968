//! Recording and replay: a closed loop recorded through the ring replays byte for
//! byte; a changed parameter differs and says where first; the candump log and
//! the MDF 4 file read back with python-can, cantools and asammdf; a run stopped
//! by SIGTERM leaves a complete recording that replays.

use std::path::Path;
use std::process::Command;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use collector_hil::can::{Bus, InProcessBus};
use collector_hil::config::Config;
use collector_hil::controller::SkyhookController;
use collector_hil::hil::recording::{self, ConfigSource};
use collector_hil::hil::replay;
use collector_hil::hil::rt::record::Direction;
use collector_hil::hil::rt::{SimClock, TickHook, Timing};
use collector_hil::hil::session::{RecordRequest, Session};

use super::preset;

/// The reference controller on the other end of the in-process bus, one command per tick.
struct Skyhook {
    bus: InProcessBus,
    controller: SkyhookController,
    ids: collector_hil::can::Ids,
    /// Ticks after which it sends nothing (a controller that falls silent).
    silent: std::ops::Range<u64>,
}

impl TickHook for Skyhook {
    fn after_tick(&mut self, tick: u64, _: &Timing) {
        while let Ok(Some(f)) = self.bus.try_recv() {
            self.controller.on_frame(&self.ids, &f);
        }
        if !self.silent.contains(&tick) {
            self.bus.send(&self.controller.command(&self.ids)).unwrap();
        }
    }
}

fn config_source(cfg: &Config, overrides: &[&str]) -> ConfigSource {
    let text = std::fs::read_to_string(&cfg.source).unwrap();
    let overrides: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    ConfigSource {
        source: cfg.source.clone(),
        inputs: collector_hil::config::inputs::read_inputs(&text, &cfg.source, &overrides),
        text,
        overrides,
        resolved: serde_json::to_value(cfg).unwrap(),
    }
}

/// Record `ticks` of the closed loop (skyhook over the in-process bus, simulated clock) into `dir`.
pub(super) fn record_closed_loop(name: &str, overrides: &[&str], ticks: u64, dir: &Path) -> Config {
    let (cfg, _, counters) = record_closed_loop_with(name, overrides, ticks, dir, |_| 20_000, 0..0);
    assert!(counters.commands_received >= ticks - 1);
    cfg
}

/// [`record_closed_loop`] with the simulated compute time of each tick (by tick index) and
/// ticks after which the controller is silent; also the loop's timing and the counters.
fn record_closed_loop_with(
    name: &str,
    overrides: &[&str],
    ticks: u64,
    dir: &Path,
    compute: fn(u64) -> u64,
    silent: std::ops::Range<u64>,
) -> (Config, Timing, collector_hil::hil::rt::plant::Counters) {
    let (cfg, timing, c, m) = record_raw(name, overrides, ticks, dir, compute, silent);
    assert_eq!(m.records.dropped.total(), 0, "{:?}", m.records);
    assert!(m.records.complete);
    assert_eq!(m.records.ticks_written, ticks);
    (cfg, timing, c)
}

/// [`record_closed_loop`] without its checks: the closed manifest as it came back.
pub(super) fn record_closed_loop_manifest(
    name: &str,
    overrides: &[&str],
    ticks: u64,
    dir: &Path,
) -> (Config, recording::Manifest) {
    let (cfg, _, _, m) = record_raw(name, overrides, ticks, dir, |_| 20_000, 0..0);
    (cfg, m)
}

fn record_raw(
    name: &str,
    overrides: &[&str],
    ticks: u64,
    dir: &Path,
    compute: fn(u64) -> u64,
    silent: std::ops::Range<u64>,
) -> (
    Config,
    Timing,
    collector_hil::hil::rt::plant::Counters,
    recording::Manifest,
) {
    let cfg = preset(name, overrides);
    let h = &cfg.hil;
    let setup = cfg.setup();
    let (mut plant_bus, bench_bus) = InProcessBus::pair(1 << 16);
    let mut bench = Skyhook {
        bus: bench_bus,
        controller: SkyhookController::new(2000.0, h.plant.actuator.max_force),
        ids: h.plant.ids,
        silent,
    };
    // Big enough that nothing is dropped while the writer catches up (a simulated clock
    // runs the loop far faster than real time).
    let out = Session::new(&setup, Default::default(), Arc::new(AtomicBool::new(false)))
        .unwrap()
        .ring_capacity(64 * ticks as usize / 10 + 1024)
        .record(RecordRequest {
            dir: dir.to_path_buf(),
            command: "test".into(),
            config: config_source(&cfg, overrides),
            scenario: None,
            replace: true,
            simulated_clock: true,
        })
        .unwrap()
        .run(
            &mut plant_bus,
            &mut SimClock::new(compute),
            Some(ticks),
            &mut bench,
        )
        .unwrap();
    assert!(out.sink_error.is_none(), "{:?}", out.sink_error);
    let m = out.recording.expect("recorded").manifest.unwrap();
    assert_eq!(m.exit_reason, "ticks");
    let c = *out.plant.counters();
    (cfg, out.timing.unwrap(), c, m)
}

/// A stall of the loop (overrun, skipped deadlines) while the controller is silent trips
/// the watchdog sooner than the executed ticks alone would (it counts wall time): the
/// replay hands the plant the skipped deadlines too, from the recorded wake-ups and
/// latencies, and reproduces the fallback byte for byte; with the deadlines evened out
/// (nothing skipped) it does not.
#[test]
fn a_recorded_stall_with_skipped_ticks_replays_byte_identical() {
    let dir = tempfile::tempdir().unwrap();
    // Silent after ticks 2995..3001; the tick with index 2998 takes 8 ms (8 deadlines at 1 kHz).
    let stall = |k: u64| if k == 2998 { 8_000_000 } else { 20_000 };
    let (cfg, timing, counters) = record_closed_loop_with(
        "closed-loop-demo.toml",
        &[],
        4000,
        dir.path(),
        stall,
        2995..3001,
    );
    assert!(timing.skipped_ticks >= 7, "{}", timing.summary());
    assert!(counters.watchdog_fallbacks >= 1, "{counters:?}");
    let rec = recording::load_recording(dir.path()).unwrap();
    let r = replay::replay(&rec, &cfg.setup()).unwrap();
    assert!(r.identical(), "{:?}", r.first_difference);
    assert_eq!(r.counters.watchdog_fallbacks, counters.watchdog_fallbacks);
    assert!(
        r.warnings.iter().any(|w| w.contains("skipped")),
        "{:?}",
        r.warnings
    );
    // The same recording with every deadline on time: the watchdog holds, the frames differ.
    let mut even = rec.clone();
    let period = rec.manifest.period_ns;
    for row in &mut even.ticks {
        row.wall_ns = row.tick * period;
        row.latency_ns = 0;
    }
    let r = replay::replay(&even, &cfg.setup()).unwrap();
    let d = r
        .first_difference
        .expect("differs without the skipped deadlines");
    assert!((2995..3030).contains(&d.tick), "{d}");
}

#[test]
fn a_recorded_closed_loop_replays_byte_identical() {
    let dir = tempfile::tempdir().unwrap();
    // The demo config: a speed profile, actuator lag, the reference controller.
    let cfg = record_closed_loop("closed-loop-demo.toml", &[], 3000, dir.path());
    let rec = recording::load_recording(dir.path()).unwrap();
    assert_eq!(rec.ticks.len(), 3000);
    // Every tick: three plant frames and PlantContact (the demo's contact is one-sided), a
    // status every 10 ticks, and (from tick 2) a command.
    let tx = rec.frames.iter().filter(|f| f.dir == Direction::Tx).count();
    let rx = rec.frames.iter().filter(|f| f.dir == Direction::Rx).count();
    assert_eq!(tx, 3000 * 4 + 300);
    assert!(rx >= 2998, "{rx} commands recorded");
    let r = replay::replay(&rec, &cfg.setup()).unwrap();
    assert!(r.identical(), "{:?}", r.first_difference);
    assert_eq!(r.frames_compared, tx as u64);
    assert_eq!(r.ticks, 3000);
    // The controller acted: the damper force is not zero throughout.
    assert!(rec.ticks.iter().any(|t| t.applied_force_n.abs() > 1.0));
}

#[test]
fn a_replay_with_a_changed_parameter_differs_and_says_where_first() {
    let dir = tempfile::tempdir().unwrap();
    let cfg = record_closed_loop("closed-loop-demo.toml", &[], 500, dir.path());
    let rec = recording::load_recording(dir.path()).unwrap();
    let stiffer = Config::load_with_overrides(
        &cfg.source,
        &["rails.natural_frequency=\"120 rad/s\"".to_string()],
    )
    .unwrap();
    let r = replay::replay(&rec, &stiffer.setup()).unwrap();
    let d = r
        .first_difference
        .clone()
        .expect("a stiffer rail changes the outputs");
    // The rails move first: the first frame that can differ is tick 1's, and the signal is named.
    assert_eq!(d.tick, 1, "{d}");
    assert!(d.signal.is_some(), "{d}");
    assert!(r.ticks_differing > 400, "{}", r.ticks_differing);
    let text = d.to_string();
    assert!(text.starts_with("tick 1: Plant"), "{text}");
    // The side-by-side summary names both runs and the first difference.
    let out = dir.path().join("whatif");
    let files = replay::write_comparison(
        &out,
        "what if",
        ["recorded", "stiffer rail"],
        [&replay::recorded_trace(&rec), &r.trace],
        &r,
    )
    .unwrap();
    assert!(files.contains(&"collector_disp.svg".to_string()));
    let md = std::fs::read_to_string(out.join("replay.md")).unwrap();
    assert!(md.contains("**differs**") && md.contains(&text), "{md}");
    assert!(
        md.contains("| statistic | recorded | stiffer rail |"),
        "{md}"
    );
}

#[test]
fn plant_contact_decoded_with_the_dbc_says_what_ticks_csv_says_of_each_brush() {
    // The demo plant without its controller, at the 52.5 mph resonance for 3 s: one-sided
    // contact, so the brushes leave the rails (the first lift-off is at about 1.3 s).
    let dir = tempfile::tempdir().unwrap();
    let (_, _, c) = record_closed_loop_with(
        "closed-loop-demo.toml",
        &["run.speed=\"52.5 mph\""],
        3000,
        dir.path(),
        |_| 20_000,
        0..3000,
    );
    assert!(c.contact_lost_ticks > 0, "{c:?}");
    let v = check_recording(dir.path(), &["--no-mdf"]);
    assert_eq!(v["contact_ticks_checked"], 3000, "{v}");
    // Brush-ticks off the rail: both brushes' ticks, as the plant counted either's.
    let off = v["brush_ticks_off"].as_u64().unwrap();
    assert!(
        off >= c.contact_lost_ticks && off > 100,
        "{v} against {c:?}"
    );
}

fn python() -> String {
    std::env::var("COLLECTOR_HIL_PYTHON").unwrap_or_else(|_| "python3".into())
}

/// `scripts/check-recording.py` on the recording in `dir` with the shipped DBC: its JSON.
fn check_recording(dir: &Path, extra: &[&str]) -> serde_json::Value {
    let root = env!("CARGO_MANIFEST_DIR");
    let out = Command::new(python())
        .arg(format!("{root}/scripts/check-recording.py"))
        .arg(dir)
        .arg("--dbc")
        .arg(format!("{root}/hil-config/collector-hil.dbc"))
        .args(extra)
        .output()
        .expect("python3 (pip install python-can cantools asammdf; .ci/run installs them)");
    let stdout = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "scripts/check-recording.py: {}\n{stdout}",
        String::from_utf8_lossy(&out.stderr)
    );
    serde_json::from_str(stdout.trim()).unwrap()
}

#[test]
fn the_candump_log_and_the_mdf_read_back_with_python_can_cantools_and_asammdf() {
    let dir = tempfile::tempdir().unwrap();
    record_closed_loop("closed-loop-demo.toml", &[], 1000, dir.path());
    let v = check_recording(dir.path(), &[]);
    // 1000 ticks × 4 frames (PlantContact: the demo's contact is one-sided) + 100 status
    // frames, all decoded with the DBC; ~999 commands beside them.
    assert_eq!(v["plant_frames_decoded"], 4100, "{v}");
    assert_eq!(v["by_message"]["PlantStatus"], 100, "{v}");
    assert_eq!(v["by_message"]["PlantContact"], 1000, "{v}");
    assert!(v["bus_log_frames"].as_u64().unwrap() >= 4099, "{v}");
    assert_eq!(v["mdf_samples"], 1000, "{v}");
    assert_eq!(
        v["mdf_channels"].as_u64().unwrap() as usize,
        recording::TICK_COLUMNS.len(),
        "{v}"
    );
}

/// `run --record DIR` of the closed-loop demo config on the in-process bus, returned once
/// more than 300 tick rows are on disk (the writer flushes every 200 ms).
fn recording_run(rec_dir: &Path, output: fn() -> std::process::Stdio) -> std::process::Child {
    let root = env!("CARGO_MANIFEST_DIR");
    let child = Command::new(env!("CARGO_BIN_EXE_collector-hil"))
        .args(["run", "--interface", "inprocess", "--record"])
        .arg(rec_dir)
        .arg("-c")
        .arg(format!("{root}/hil-config/closed-loop-demo.toml"))
        .stdout(output())
        .stderr(output())
        .spawn()
        .unwrap();
    let deadline = Instant::now() + Duration::from_secs(60);
    while std::fs::read_to_string(rec_dir.join("ticks.csv"))
        .map(|t| t.lines().count())
        .unwrap_or(0)
        <= 300
    {
        assert!(Instant::now() < deadline, "no ticks recorded within 60 s");
        std::thread::sleep(Duration::from_millis(50));
    }
    child
}

#[test]
fn a_run_stopped_by_sigterm_leaves_a_complete_recording_that_replays() {
    let dir = tempfile::tempdir().unwrap();
    let rec_dir = dir.path().join("rec");
    let mut child = recording_run(&rec_dir, std::process::Stdio::piped);
    // SAFETY: plain kill(2) on our own child.
    assert_eq!(unsafe { libc::kill(child.id() as i32, libc::SIGTERM) }, 0);
    let status = child.wait().unwrap();
    let mut stdout = String::new();
    std::io::Read::read_to_string(child.stdout.as_mut().unwrap(), &mut stdout).unwrap();
    assert!(status.success(), "run after SIGTERM: {status}\n{stdout}");
    assert!(stdout.contains("recording:"), "{stdout}");
    for f in ["bus.log", "frames.csv", "ticks.csv", "manifest.json"] {
        let text = std::fs::read_to_string(rec_dir.join(f)).unwrap();
        assert!(text.ends_with('\n'), "{f} ends in a torn line");
    }
    let rec = recording::load_recording(&rec_dir).unwrap();
    let m = &rec.manifest;
    assert_eq!(m.exit_reason, "signal");
    assert!(m.records.complete, "{:?}", m.records);
    assert_eq!(m.records.ticks_written, rec.ticks.len() as u64);
    assert_eq!(m.ticks, rec.ticks.last().unwrap().tick);
    assert!(m.stopped_utc.is_some());
    assert!(rec_dir.join("ticks.mf4").exists());
    let cfg = Config::load(Path::new(&m.config.source)).unwrap();
    let r = replay::replay(&rec, &cfg.setup()).unwrap();
    assert!(r.identical(), "{:?}", r.first_difference);
    assert_eq!(r.frames_compared, m.records.frames_written);
    // And through the command line.
    let out = Command::new(env!("CARGO_BIN_EXE_collector-hil"))
        .arg("replay")
        .arg(&rec_dir)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(text.contains("identical:"), "{text}");
}

#[test]
fn a_run_killed_with_sigkill_leaves_files_readable_up_to_the_last_flush() {
    let dir = tempfile::tempdir().unwrap();
    let rec_dir = dir.path().join("rec");
    let mut child = recording_run(&rec_dir, std::process::Stdio::null);
    child.kill().unwrap(); // SIGKILL: no handler runs
    child.wait().unwrap();
    for f in ["bus.log", "frames.csv", "ticks.csv", "manifest.json"] {
        let text = std::fs::read_to_string(rec_dir.join(f)).unwrap();
        assert!(text.ends_with('\n'), "{f} ends in a torn line");
    }
    // Never closed: no hashes, so it does not verify; read unverified by choice.
    let refused = recording::load_recording(&rec_dir).unwrap_err().to_string();
    assert!(refused.contains("never closed"), "{refused}");
    let rec = recording::load_unverified(&rec_dir).unwrap();
    assert_eq!(rec.manifest.exit_reason, "running");
    assert!(!rec.is_complete());
    assert!(rec.ticks.len() > 300, "{} rows", rec.ticks.len());
    let cfg = Config::load(Path::new(&rec.manifest.config.source)).unwrap();
    let r = replay::replay(&rec, &cfg.setup()).unwrap();
    // Every tick on disk has its frames on disk (frames are flushed first): identical.
    assert!(r.identical(), "{:?}", r.first_difference);
    assert_eq!(r.ticks, rec.ticks.last().unwrap().tick);
    assert!(
        r.warnings
            .iter()
            .any(|w| w.contains("did not stop cleanly")),
        "{:?}",
        r.warnings
    );
    // The command line refuses it unless told, and then says it is unverified.
    let bin = env!("CARGO_BIN_EXE_collector-hil");
    let out = Command::new(bin)
        .current_dir(dir.path())
        .arg("replay")
        .arg(&rec_dir)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("never closed") && err.contains("--no-verify"),
        "{err}"
    );
    let out = Command::new(bin)
        .current_dir(dir.path())
        .args(["replay", "--no-verify"])
        .arg(&rec_dir)
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("UNVERIFIED") && text.contains("identical:"),
        "{text}"
    );
}

/// Outside the repository the config is a preset built into the binary: `run --record`
/// keeps its text all the same, and the recording replays identical.
#[test]
fn a_recording_of_a_built_in_preset_made_in_any_folder_replays_identical() {
    let dir = tempfile::tempdir().unwrap();
    let rec = dir.path().join("rec");
    let bin = env!("CARGO_BIN_EXE_collector-hil");
    let out = Command::new(bin)
        .current_dir(dir.path())
        .args([
            "run",
            "-c",
            "tacrv-1972",
            "--interface",
            "inprocess",
            "--ticks",
            "500",
        ])
        .arg("--set")
        .arg(format!(
            "hil.control_socket=\"{}\"",
            dir.path().join("c.sock").display()
        ))
        .arg("--record")
        .arg(&rec)
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    let text = std::fs::read_to_string(rec.join("config.toml")).unwrap();
    assert!(text.contains("[rails]"), "{text}");
    let replay = Command::new(bin)
        .current_dir(dir.path())
        .arg("replay")
        .arg(&rec)
        .output()
        .unwrap();
    let r = String::from_utf8_lossy(&replay.stdout);
    assert!(
        r.contains("identical: 500 ticks"),
        "{r}{}",
        String::from_utf8_lossy(&replay.stderr)
    );
    // A what-if against another preset, named as `-c` names it (outside the repository),
    // and the comparison says what was changed.
    let what_if = Command::new(bin)
        .current_dir(dir.path())
        .args(["replay", "--config", "aerotrain-preload", "-o", "w"])
        .arg(&rec)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&what_if.stderr);
    // A what-if is expected to differ: that is its answer, not a failure.
    assert!(what_if.status.success(), "{err}");
    assert!(String::from_utf8_lossy(&what_if.stdout).contains("differs: first at tick 1"));
    let md = std::fs::read_to_string(dir.path().join("w/replay.md")).unwrap();
    assert!(
        md.contains("aerotrain-preload")
            && md.contains("| statistic | recorded | what-if: config "),
        "{md}"
    );
}
