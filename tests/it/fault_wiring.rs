//! Faults from the three places, through one engine: a scenario's `[[fault]]` timeline
//! (shipped scenario run against the reference controller, its test folder replayed
//! byte-identical; bad tables named by file and key), `run --fault` and the control socket on a running plant (logged, recorded and
//! replayed byte for byte), and a scenario timeline plus a live fault recorded through
//! the ring and replayed byte-identical.

use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use collector_hil::can::{Bus, InProcessBus};
use collector_hil::controller::SkyhookController;
use collector_hil::hil::fault::TimedFault;
use collector_hil::hil::faultlog::text_of;
use collector_hil::hil::recording::{self, ConfigSource, EventRow, Recorder, RecordingHeader};
use collector_hil::hil::replay;
use collector_hil::hil::ring;
use collector_hil::hil::rt::link::{self, Action, LinkClient, Outcome};
use collector_hil::hil::rt::plant::Plant;
use collector_hil::hil::rt::{LoopParams, SimClock, TickHook, Timing, period_ns, run_loop};
use collector_hil::scenario::Scenario;
use collector_hil::scenario::run::{Controller, TestOptions, run_scenario};

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_collector-hil"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

fn scenario_path(name: &str) -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("hil-config/scenarios")
        .join(name)
}

const CUT: &str = "actuator-cut-at-resonance.toml";

#[test]
fn the_shipped_actuator_cut_scenario_cuts_the_actuator_and_the_reference_recovers() {
    let _cpu = super::cpu_heavy();
    let sc = Scenario::load(&scenario_path(CUT)).unwrap_or_else(|e| panic!("{e}"));
    assert_eq!(sc.faults.entries().len(), 2);
    let rate = sc.config.hil.plant.rate_hz;
    let (cut_from, cut_to) = sc.faults.ticks(0).unwrap();
    let cut_to = cut_to.unwrap();
    assert_eq!(
        (cut_from, cut_to),
        ((6.0 * rate) as u64, (6.5 * rate) as u64)
    );
    let folder = tempfile::tempdir().unwrap();
    let opts = TestOptions {
        interface: Some("inprocess".into()),
        controller: Controller::Reference { gain: 2000.0 },
        lockstep: true,
        // Far above any scheduling delay: a miss must not depend on host speed.
        lockstep_timeout: Duration::from_secs(10),
        record_dir: Some(folder.path().to_path_buf()),
        live: None,
        stop: None,
        reference_on_thread: false,
    };
    let out = run_scenario(&sc, &opts, None).unwrap();
    println!("{}", out.verdict.table());
    assert!(out.verdict.passed(), "{}", out.verdict.table());
    assert_eq!(out.info.lockstep_misses, 0);
    // The test folder is a recording with the timeline: replayed byte for byte.
    let rec = recording::load_recording(folder.path()).unwrap();
    assert_eq!(
        rec.manifest.faults,
        [
            "actuator-passive at_tick=6000 for_ticks=500",
            "noise signal=PlantMotion.CollectorVel sigma=5.0 seed=11 at_tick=9000 for_ticks=1000"
        ]
    );
    let r = replay::replay(&rec, &sc.config.setup()).unwrap();
    assert!(r.identical(), "{:?}", r.first_difference);
    assert_eq!(r.ticks, sc.ticks());
    // Sample `tick` follows step `tick - 1`: the cut holds steps cut_from..cut_to.
    let step = |s: &collector_hil::scenario::TickSample| s.tick - 1;
    let during: Vec<_> = out
        .samples
        .iter()
        .filter(|s| (cut_from..cut_to).contains(&step(s)))
        .collect();
    assert_eq!(during.len() as u64, cut_to - cut_from);
    // The controller kept commanding, the actuator applied nothing.
    assert!(during.iter().all(|s| s.applied_force_n == 0.0));
    assert!(
        during.iter().any(|s| s.commanded_force_n.abs() > 10.0),
        "the reference controller commanded nothing during the cut"
    );
    // Before and after the cut the actuator follows its commands again.
    let active = |from: u64, to: u64| {
        out.samples
            .iter()
            .filter(|s| (from..to).contains(&step(s)))
            .any(|s| s.applied_force_n.abs() > 10.0)
    };
    assert!(active(cut_from - 500, cut_from));
    assert!(active(cut_to + 50, cut_to + 550));
    // The cut is visible: the oscillation grows while it lasts, more than before it.
    let amp = |from: u64, to: u64| {
        let v: Vec<f64> = out
            .samples
            .iter()
            .filter(|s| (from..to).contains(&step(s)))
            .map(|s| s.collector_disp_m)
            .collect();
        let max = v.iter().cloned().fold(f64::MIN, f64::max);
        let min = v.iter().cloned().fold(f64::MAX, f64::min);
        (max - min) / 2.0
    };
    let before = amp(cut_from - 500, cut_from);
    let late_in_cut = amp(cut_to - 200, cut_to);
    println!(
        "amplitude before the cut {:.3} mm, last 200 ms of it {:.3} mm",
        before * 1e3,
        late_in_cut * 1e3
    );
    assert!(late_in_cut > 1.5 * before, "{before} -> {late_in_cut}");
}

#[test]
fn bad_fault_tables_in_a_scenario_name_the_file_and_the_key() {
    let dir = tempfile::tempdir().unwrap();
    let head = format!(
        "config = \"{}\"\nspeed = \"52.5 mph\"\nduration = \"2 s\"\n[[criterion]]\nquantity = \"overruns\"\nlimit = 0\n",
        Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("hil-config/closed-loop-demo.toml")
            .display()
    );
    for (body, key, problem) in [
        (
            "[[fault]]\nkind = \"delay\"\nticks = 100\n",
            "fault[0].ticks",
            "1..=64",
        ),
        (
            "[[fault]]\nkind = \"silence\"\n[[fault]]\nkind = \"warp\"\n",
            "fault[1].kind",
            "unknown fault kind",
        ),
        (
            "[[fault]]\nkind = \"silence\"\nat = \"1 kg\"\n",
            "fault[0].at",
            "",
        ),
        (
            "[[fault]]\nkind = \"rail-defect\"\nposition = \"1 km\"\nheight = \"1 mm\"\n",
            "fault[0].position",
            "span",
        ),
        (
            "[[fault]]\nkind = \"drop\"\nmessage = \"PlantForces\"\nevery = 2\nhue = 3\n",
            "fault[0].hue",
            "unknown key",
        ),
    ] {
        let path = dir.path().join("bad.toml");
        std::fs::write(&path, format!("{head}{body}")).unwrap();
        let e = Scenario::load(&path).expect_err(body);
        assert_eq!(e.file, path, "{e}");
        assert_eq!(e.key, key, "{e}");
        assert!(e.to_string().contains(problem), "{e}");
    }
}

/// The reference controller on the far end of the in-process bus, plus a live fault
/// started and stopped through the loop's link at given ticks (as the control socket
/// does), each applied request written as the recording's event row.
struct Bench {
    bus: InProcessBus,
    controller: SkyhookController,
    ids: collector_hil::can::Ids,
    link: LinkClient,
    start_at: u64,
    stop_at: u64,
    fault: &'static str,
    slot: Option<u8>,
    events: crossbeam_channel::Sender<EventRow>,
    seq: u64,
}

impl TickHook for Bench {
    fn after_tick(&mut self, tick: u64, _: &Timing) {
        while let Ok(Some(f)) = self.bus.try_recv() {
            self.controller.on_frame(&self.ids, &f);
        }
        self.bus.send(&self.controller.command(&self.ids)).unwrap();
        if tick == self.start_at {
            let t = TimedFault::parse(self.fault).unwrap();
            self.seq += 1;
            let a = Action::FaultStart {
                spec: t.spec,
                duration_ticks: None,
            };
            assert!(self.link.push(self.seq, a).is_ok());
        }
        if tick == self.stop_at {
            self.seq += 1;
            assert!(
                self.link
                    .push(self.seq, Action::FaultStop(self.slot))
                    .is_ok()
            );
        }
        while let Some((_, o)) = self.link.pop() {
            let row = match o {
                Outcome::FaultStarted { tick, slot } => {
                    let slot = slot.unwrap();
                    self.slot = Some(slot);
                    let spec = TimedFault::parse(self.fault).unwrap().spec;
                    EventRow {
                        tick,
                        kind: "fault-start".into(),
                        value: text_of(spec, tick, None),
                    }
                }
                Outcome::FaultStopped { tick, stopped } => {
                    assert!(stopped);
                    EventRow {
                        tick,
                        kind: "fault-stop".into(),
                        value: self.slot.unwrap().to_string(),
                    }
                }
                other => panic!("unexpected outcome {other:?}"),
            };
            self.events.send(row).unwrap();
        }
    }
}

#[test]
fn a_scenario_fault_timeline_and_a_live_fault_record_and_replay_byte_identical() {
    let _cpu = super::cpu_heavy();
    let sc = Scenario::load(&scenario_path(CUT)).unwrap_or_else(|e| panic!("{e}"));
    let cfg = &sc.config;
    let h = &cfg.hil;
    let ticks = 12_000;
    let dir = tempfile::tempdir().unwrap();
    let mut plant = Plant::new(cfg.model.clone(), h.integration, h.plant.clone());
    plant.set_faults(sc.faults.clone()).unwrap();
    let (mut plant_bus, bench_bus) = InProcessBus::pair(1 << 16);
    let (mut loop_end, client, _stats) = link::link(&h.plant.ids);
    let (events_tx, events_rx) = crossbeam_channel::unbounded();
    let mut bench = Bench {
        bus: bench_bus,
        controller: SkyhookController::new(2000.0, h.plant.actuator.max_force),
        ids: h.plant.ids,
        link: client,
        start_at: 7_500,
        stop_at: 7_800,
        fault: "noise signal=PlantMotion.CollectorDisp sigma=0.5 seed=4",
        slot: None,
        events: events_tx,
        seq: 0,
    };
    let (mut tx, rx) = ring::ring(64 * ticks as usize / 10 + 1024);
    let mut recorder = Recorder::create(
        dir.path(),
        RecordingHeader {
            command: "test".into(),
            interface: "inprocess".into(),
            can_fd: false,
            rate_hz: h.plant.rate_hz,
            period_ns: period_ns(h.plant.rate_hz),
            clock_origin_ns: 0,
            start_unix_ns: 1_765_000_000_000_000_000,
            config: ConfigSource {
                source: cfg.source.clone(),
                text: std::fs::read_to_string(&cfg.source).unwrap(),
                overrides: sc.overrides.clone(),
                resolved: serde_json::to_value(cfg).unwrap(),
                inputs: Vec::new(),
            },
            scenario: None,
            ring_capacity: tx.capacity(),
        },
    )
    .unwrap();
    let timeline: Vec<String> = (0..sc.faults.entries().len())
        .map(|i| {
            let (s, e) = sc.faults.ticks(i).unwrap();
            text_of(sc.faults.entries()[i].spec, s, e)
        })
        .collect();
    recorder.set_faults(timeline.clone()).unwrap();
    recorder
        .add_event_source(Box::new(move || events_rx.try_recv().ok()))
        .unwrap();
    let writer = recording::spawn(rx, recorder).unwrap();
    let timing = run_loop(
        &mut plant,
        &mut plant_bus,
        &mut SimClock::new(|_| 20_000),
        LoopParams {
            period_ns: period_ns(h.plant.rate_hz),
            overrun: h.overrun,
            max_ticks: Some(ticks),
        },
        &AtomicBool::new(false),
        Some(&mut tx),
        &mut bench,
        Some(&mut loop_end),
    )
    .unwrap();
    let dropped = tx.dropped();
    drop(tx);
    let (n, recorder) = writer.join().unwrap();
    n.unwrap();
    let m = recorder
        .close(
            "ticks",
            Some(&timing),
            plant.counters(),
            dropped,
            plant.ticks(),
        )
        .unwrap();
    assert_eq!(m.records.dropped.total(), 0);
    assert_eq!(m.faults, timeline);
    // Three faults started: the cut, the noise, the live one.
    assert_eq!(plant.fault_counters().started, 3);

    let rec = recording::load_recording(dir.path()).unwrap();
    assert_eq!(rec.manifest.faults, timeline);
    let kinds: Vec<(&str, u64)> = rec
        .events
        .iter()
        .map(|e| (e.kind.as_str(), e.tick))
        .collect();
    // Pushed after tick 7500, taken at the next boundary (plant tick 7500).
    assert_eq!(kinds, [("fault-start", 7_500), ("fault-stop", 7_800)]);
    // The faults are in the per-tick table as the active-slot mask.
    let mask = |t: u64| rec.ticks[t as usize - 1].faults;
    assert_eq!(mask(6_001), 1);
    assert_eq!(mask(9_001), 2);
    assert_ne!(mask(7_501) & (1 << 24), 0);
    assert_eq!(mask(7_801), 0);
    let r = replay::replay(&rec, &cfg.setup()).unwrap();
    assert!(r.identical(), "{:?}", r.first_difference);
    assert_eq!(r.ticks, ticks);
    assert!(r.frames_compared > 3 * ticks);

    // Without the faults the same inputs do not reproduce the frames: the replay uses them.
    let mut bare = rec.clone();
    bare.manifest.faults.clear();
    bare.events.clear();
    let r = replay::replay(&bare, &cfg.setup()).unwrap();
    let d = r.first_difference.expect("differs without the faults");
    assert_eq!(d.tick, 6_001, "{d}");
}

/// `run` on the in-process bus with `--fault`, `--record` and the control socket.
#[test]
fn run_fault_flags_and_ctl_faults_are_logged_recorded_and_replay_identical() {
    let dir = tempfile::tempdir().unwrap();
    let socket = dir.path().join("run/control.sock");
    let rec = dir.path().join("rec");
    let mut child = bin()
        .args([
            "run",
            "-c",
            "hil-config/closed-loop-demo.toml",
            "--interface",
            "inprocess",
            "--ticks",
            "4000",
            "--log-format",
            "text",
            "--fault",
            "actuator-passive at_tick=300 for_ticks=200",
            "--fault",
            "noise signal=PlantMotion.CollectorVel sigma=5 seed=3 at_tick=600 for_ticks=400",
        ])
        .arg("--record")
        .arg(&rec)
        .arg("--set")
        .arg(format!("hil.control_socket=\"{}\"", socket.display()))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    let err = child.stderr.take().unwrap();
    let log = std::thread::spawn(move || {
        let mut all = String::new();
        for line in BufReader::new(err).lines() {
            all.push_str(&line.unwrap());
            all.push('\n');
        }
        all
    });
    let ctl = |args: &[&str]| {
        let out = bin()
            .arg("ctl")
            .arg("--socket")
            .arg(&socket)
            .arg("--json")
            .args(args)
            .output()
            .unwrap();
        let v: serde_json::Value =
            serde_json::from_slice(&out.stdout).unwrap_or(serde_json::Value::Null);
        (out.status.success(), v)
    };
    let start = Instant::now();
    while !socket.exists() || !ctl(&["status"]).0 {
        assert!(
            start.elapsed() < Duration::from_secs(30),
            "no control socket"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    let (ok, v) = ctl(&["faults"]);
    assert!(ok, "{v}");
    let all = v["all"].as_array().unwrap();
    assert_eq!(all.len(), 2, "{v}");
    assert_eq!(all[0]["spec"], "actuator-passive at_tick=300 for_ticks=200");
    let (ok, v) = ctl(&["fault", "start", "silence for_ticks=150"]);
    assert!(ok, "{v}");
    let silence_at = v["tick"].as_u64().unwrap();
    let (ok, v) = ctl(&["fault", "start", "drop message=PlantStatus"]);
    assert!(ok, "{v}");
    let (drop_id, drop_at) = (v["id"].as_u64().unwrap(), v["tick"].as_u64().unwrap());
    // After the timeline's faults have run: stop the drop by id, then everything.
    let start = Instant::now();
    while ctl(&["status"]).1["tick"].as_u64().unwrap_or(0) <= 1_100 {
        assert!(start.elapsed() < Duration::from_secs(30), "plant stuck");
        std::thread::sleep(Duration::from_millis(20));
    }
    let (ok, v) = ctl(&["fault", "stop", &drop_id.to_string()]);
    assert!(ok, "{v}");
    let stop_at = v["tick"].as_u64().unwrap();
    assert_eq!(
        v["stopped"][0],
        format!(
            "drop message=PlantStatus every=1 at_tick={drop_at} for_ticks={}",
            stop_at - drop_at
        )
    );
    let (ok, v) = ctl(&["fault", "stop", "all"]);
    assert!(ok, "{v}");
    let all_at = v["tick"].as_u64().unwrap();
    let out = child.wait_with_output().unwrap();
    let log = log.join().unwrap();
    assert!(out.status.success(), "{log}");
    let summary = String::from_utf8_lossy(&out.stdout);
    assert!(summary.contains("faults: 4 started"), "{summary}");
    // Logged by the telemetry thread, one line per start and end.
    for text in [
        "actuator-passive at_tick=300 for_ticks=200",
        "noise signal=PlantMotion.CollectorVel sigma=5.0 seed=3 at_tick=600 for_ticks=400",
    ] {
        let lines: Vec<&str> = log.lines().filter(|l| l.contains(text)).collect();
        assert!(
            lines.iter().any(|l| l.contains("fault started"))
                && lines.iter().any(|l| l.contains("fault ended")),
            "{text}:\n{log}"
        );
    }
    assert!(
        log.lines()
            .any(|l| l.contains("fault started") && l.contains("silence at_tick=")),
        "{log}"
    );
    // Recorded: the timeline in the manifest, the live requests with their ticks.
    let r = recording::load_recording(&rec).unwrap();
    assert_eq!(r.manifest.faults.len(), 2);
    let ev: Vec<(String, u64, String)> = r
        .events
        .iter()
        .map(|e| (e.kind.clone(), e.tick, e.value.clone()))
        .collect();
    assert_eq!(
        ev,
        [
            (
                "fault-start".to_string(),
                silence_at,
                format!("silence at_tick={silence_at} for_ticks=150")
            ),
            (
                "fault-start".to_string(),
                drop_at,
                format!("drop message=PlantStatus every=1 at_tick={drop_at}")
            ),
            ("fault-stop".to_string(), stop_at, drop_id.to_string()),
            ("fault-stop".to_string(), all_at, "all".to_string()),
        ],
        "{drop_id}"
    );
    // Replayed byte for byte, faults and all.
    let out = bin().arg("replay").arg(&rec).output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success() && text.contains("identical"), "{text}");
}

#[test]
fn a_bad_fault_flag_is_refused_before_the_run_with_key_and_value() {
    let out = bin()
        .args([
            "run",
            "-c",
            "hil-config/closed-loop-demo.toml",
            "--interface",
            "inprocess",
            "--ticks",
            "10",
            "--fault",
            "delay ticks=100",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("`ticks` = 100") && err.contains("1..=64"),
        "{err}"
    );
    let out = bin()
        .args([
            "run",
            "-c",
            "hil-config/closed-loop-demo.toml",
            "--interface",
            "inprocess",
            "--ticks",
            "10",
            "--fault",
            "rail-defect span=0 position=1km height=1mm",
        ])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_ne!(out.status.code(), Some(0), "{err}");
    assert!(err.contains("--fault 'rail-defect"), "{err}");
}
