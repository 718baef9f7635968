//! The same loop on a real `vcan0` in a real kernel, plus a can-utils round trip.
//! Ignored by default: `scripts/vcan-test` runs them where vcan0 exists (or in a VM).

use std::process::Command;
use std::sync::atomic::AtomicBool;
use std::time::{Duration, Instant};

use collector_hil::can::{Bus, Frame, SocketCanBus};
use collector_hil::controller::SkyhookController;
use collector_hil::hil::rt::plant::Plant;
use collector_hil::hil::rt::{LoopParams, SimClock, TickHook, Timing, period_ns, run_loop};

use super::preset;

const IFACE: &str = "vcan0";

/// A child process that is killed if the test fails before waiting for it.
struct KillOnDrop(std::process::Child);

impl Drop for KillOnDrop {
    fn drop(&mut self) {
        let _ = self.0.kill();
        let _ = self.0.wait();
    }
}

/// Controller end on its own socket; waits (bounded) for each tick's frames so the
/// test depends on behaviour, not on timing.
struct VcanBench {
    bus: SocketCanBus,
    controller: SkyhookController,
    ids: collector_hil::can::Ids,
    active: fn(u64) -> bool,
    /// Commands come from another process on the bus: wait for one after each tick.
    external: bool,
    max_disp: f64,
    stale_seen: Vec<(u64, bool)>,
}

impl TickHook for VcanBench {
    fn after_tick(&mut self, tick: u64, _: &Timing) {
        let deadline = Instant::now() + Duration::from_secs(2);
        let mut got_motion = false;
        while !got_motion && Instant::now() < deadline {
            match self.bus.try_recv().unwrap() {
                Some(f) => {
                    got_motion |= f.id == self.ids.plant_motion;
                    self.controller.on_frame(&self.ids, &f);
                    if f.id == self.ids.plant_status {
                        self.stale_seen
                            .push((tick, self.controller.observed().command_stale.unwrap()));
                    }
                }
                None => std::thread::sleep(Duration::from_micros(50)),
            }
        }
        assert!(
            got_motion,
            "no PlantMotion frame on {IFACE} within 2 s at tick {tick}"
        );
        if tick > 5000 {
            self.max_disp = self
                .max_disp
                .max(self.controller.observed().collector_disp.abs());
        }
        if self.external {
            // Lock-step with the outside controller: its answer is on the bus before the next tick.
            let deadline = Instant::now() + Duration::from_secs(20);
            loop {
                match self.bus.try_recv().unwrap() {
                    Some(f) if f.id == self.ids.damper_command => break,
                    Some(_) => {}
                    None if Instant::now() < deadline => {
                        std::thread::sleep(Duration::from_micros(50))
                    }
                    None => panic!("no DamperCommand from the outside controller at tick {tick}"),
                }
            }
        } else if (self.active)(tick) {
            let f = self.controller.command(&self.ids);
            self.bus.send(&f).unwrap();
        }
    }
}

fn run_on_vcan(active: fn(u64) -> bool, ticks: u64) -> (Plant, VcanBench) {
    run_on_vcan_with(active, false, false, ticks)
}

fn run_on_vcan_with(
    active: fn(u64) -> bool,
    external: bool,
    fd: bool,
    ticks: u64,
) -> (Plant, VcanBench) {
    let (plant, bench, _) = run_on_vcan_recorded(active, external, fd, ticks, None);
    (plant, bench)
}

/// As `run_on_vcan_with`, records pushed into `telemetry` when given.
fn run_on_vcan_recorded(
    active: fn(u64) -> bool,
    external: bool,
    fd: bool,
    ticks: u64,
    telemetry: Option<&mut collector_hil::hil::rt::record::RecordTx>,
) -> (Plant, VcanBench, Timing) {
    let cfg = preset("tacrv-1972.toml", &["run.speed=\"52.5 mph\""]);
    let h = &cfg.hil;
    let mut plant = Plant::new(cfg.model.clone(), h.integration, h.plant.clone());
    let open = || SocketCanBus::open_with(IFACE, fd).expect("vcan0 exists (scripts/vcan-test)");
    let mut plant_bus = open();
    let mut bench = VcanBench {
        bus: open(),
        controller: SkyhookController::new(2000.0, h.plant.actuator.max_force),
        ids: h.plant.ids,
        active,
        external,
        max_disp: 0.0,
        stale_seen: Vec::new(),
    };
    let mut clock = SimClock::new(|_| 10_000);
    let params = LoopParams {
        period_ns: period_ns(h.plant.rate_hz),
        overrun: h.overrun,
        max_ticks: Some(ticks),
    };
    let timing = run_loop(
        &mut plant,
        &mut plant_bus,
        &mut clock,
        params,
        &AtomicBool::new(false),
        telemetry,
        &mut bench,
        None,
    )
    .unwrap();
    (plant, bench, timing)
}

#[test]
#[ignore = "needs vcan0: run scripts/vcan-test"]
fn vcan_closed_loop_removes_the_resonance() {
    let (_, passive) = run_on_vcan(|_| false, 10_000);
    let (plant, active) = run_on_vcan(|_| true, 10_000);
    println!(
        "vcan0: passive {:.2} mm, skyhook {:.2} mm",
        passive.max_disp * 1e3,
        active.max_disp * 1e3
    );
    assert!(plant.counters().commands_received > 9000);
    assert!(passive.max_disp / active.max_disp > 5.0);
}

#[test]
#[ignore = "needs vcan0, python-can and cantools: run scripts/vcan-test"]
fn vcan_python_cantools_controller_from_the_readme_closes_the_loop() {
    let ticks = 10_000;
    let started = Instant::now();
    // Its first line says its socket is open (imports take seconds in an emulated VM).
    let mut controller = start_python_controller(ticks);
    let (plant, python_run) = run_on_vcan_with(|_| false, true, false, ticks);
    let status = controller.0.wait().unwrap();
    let (_, passive) = run_on_vcan(|_| false, ticks);
    println!(
        "vcan0: passive {:.2} mm, python skyhook {:.2} mm ({:.0} s)",
        passive.max_disp * 1e3,
        python_run.max_disp * 1e3,
        started.elapsed().as_secs_f64()
    );
    assert!(status.success(), "python controller: {status}");
    let c = plant.counters();
    assert!(c.commands_received >= ticks - 1, "{c:?}");
    assert_eq!(c.rejected_commands(), 0, "{c:?}");
    assert_eq!(c.watchdog_fallbacks, 0, "{c:?}");
    assert!(passive.max_disp / python_run.max_disp > 5.0);
}

/// Start the README's python-can + cantools controller on vcan0 for `ticks` commands.
fn start_python_controller(ticks: u64) -> KillOnDrop {
    let python = std::env::var("COLLECTOR_HIL_PYTHON").unwrap_or_else(|_| "python3".into());
    let root = env!("CARGO_MANIFEST_DIR");
    let mut controller = KillOnDrop(
        Command::new(&python)
            .arg(format!("{root}/scripts/python-controller.py"))
            .args(["--channel", IFACE, "--count", &ticks.to_string()])
            .arg("--dbc")
            .arg(format!("{root}/hil-config/collector-hil.dbc"))
            .stdout(std::process::Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("{python} scripts/python-controller.py: {e}")),
    );
    let mut line = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(controller.0.stdout.take().unwrap()),
        &mut line,
    )
    .unwrap();
    assert!(
        line.contains("listening"),
        "python controller did not start (python-can and cantools installed?): {line:?}"
    );
    controller
}

#[test]
#[ignore = "needs vcan0, python-can and cantools: run scripts/vcan-test"]
fn vcan_python_controller_run_recorded_replays_byte_identical() {
    use collector_hil::hil::recording::{self, ConfigSource, Recorder, RecordingHeader};
    let ticks = 3000;
    let dir = tempfile::tempdir().unwrap();
    let cfg = preset("tacrv-1972.toml", &["run.speed=\"52.5 mph\""]);
    let (mut tx, rx) = collector_hil::hil::ring::ring(1 << 16);
    let recorder = Recorder::create(
        dir.path(),
        RecordingHeader {
            command: "test".into(),
            interface: IFACE.into(),
            can_fd: false,
            rate_hz: cfg.hil.plant.rate_hz,
            period_ns: period_ns(cfg.hil.plant.rate_hz),
            clock_origin_ns: 0,
            start_unix_ns: 1_765_000_000_000_000_000,
            config: ConfigSource {
                source: cfg.source.clone(),
                text: std::fs::read_to_string(&cfg.source).unwrap(),
                overrides: vec!["run.speed=\"52.5 mph\"".into()],
                resolved: serde_json::to_value(&cfg).unwrap(),
                inputs: Vec::new(),
            },
            scenario: None,
            ring_capacity: tx.capacity(),
        },
    )
    .unwrap();
    let writer = recording::spawn(rx, recorder).unwrap();
    let mut controller = start_python_controller(ticks);
    let (plant, _, timing) = run_on_vcan_recorded(|_| false, true, false, ticks, Some(&mut tx));
    let dropped = tx.dropped();
    drop(tx);
    assert!(controller.0.wait().unwrap().success());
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
    assert!(m.records.complete, "{:?}", m.records);
    let c = plant.counters();
    assert!(c.commands_received >= ticks - 1, "{c:?}");
    assert_eq!(c.rejected_commands(), 0, "{c:?}");
    let rec = recording::load_recording(dir.path()).unwrap();
    let r = collector_hil::hil::replay::replay(&rec, &cfg.setup()).unwrap();
    println!(
        "vcan0 python controller: {} ticks, {} frames replayed, identical: {}",
        r.ticks,
        r.frames_compared,
        r.identical()
    );
    assert!(r.identical(), "{:?}", r.first_difference);
    assert_eq!(r.ticks, ticks);
    // The python controller's commands are in the recording and drove the replay.
    assert!(rec.ticks.iter().any(|t| t.applied_force_n.abs() > 1.0));
    // And the candump log of a real bus reads back with python-can and cantools.
    let python = std::env::var("COLLECTOR_HIL_PYTHON").unwrap_or_else(|_| "python3".into());
    let root = env!("CARGO_MANIFEST_DIR");
    let out = Command::new(&python)
        .arg(format!("{root}/scripts/check-recording.py"))
        .arg(dir.path())
        .args(["--no-mdf", "--dbc"])
        .arg(format!("{root}/hil-config/collector-hil.dbc"))
        .output()
        .unwrap();
    assert!(
        out.status.success(),
        "{}{}",
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
}

#[test]
#[ignore = "needs vcan0 with MTU 72: run scripts/vcan-test"]
fn vcan_can_fd_closed_loop_sends_fd_frames_with_bit_rate_switch() {
    use socketcan::{CanAnyFrame, EmbeddedFrame, Socket};
    let spy = socketcan::CanFdSocket::open(IFACE).unwrap();
    spy.set_nonblocking(true).unwrap();
    let (plant, active) = run_on_vcan_with(|_| true, false, true, 10_000);
    let (_, passive) = run_on_vcan_with(|_| false, false, true, 10_000);
    println!(
        "vcan0 CAN FD: passive {:.2} mm, skyhook {:.2} mm",
        passive.max_disp * 1e3,
        active.max_disp * 1e3
    );
    let c = plant.counters();
    assert!(c.commands_received > 9000, "{c:?}");
    assert_eq!(c.rejected_commands(), 0, "{c:?}");
    assert!(passive.max_disp / active.max_disp > 5.0);
    let mut fd_frames = 0;
    while let Ok(f) = spy.read_frame() {
        match f {
            CanAnyFrame::Fd(f) => {
                assert!(f.is_brs(), "bit-rate switch set");
                assert_eq!(f.data().len(), 8);
                fd_frames += 1;
            }
            other => panic!("a classical frame on the CAN FD loop: {other:?}"),
        }
    }
    // The spy is read after the runs: its receive buffer holds the first few hundred.
    assert!(fd_frames >= 100, "{fd_frames} FD frames seen");
}

#[test]
#[ignore = "needs vcan1 with the classical MTU: run scripts/vcan-test"]
fn can_fd_on_a_classical_interface_is_refused_naming_the_mtu() {
    let err = SocketCanBus::open_fd("vcan1").err().expect("refused");
    let text = err.to_string();
    assert!(
        text.contains("vcan1") && text.contains("MTU 16") && text.contains("mtu 72"),
        "{text}"
    );
}

#[test]
#[ignore = "needs vcan0: run scripts/vcan-test"]
fn vcan_watchdog_falls_back_and_recovers() {
    let (plant, bench) = run_on_vcan(|t| !(1000..1500).contains(&t), 2000);
    assert_eq!(plant.counters().watchdog_fallbacks, 1);
    assert!(
        bench
            .stale_seen
            .iter()
            .any(|(t, s)| (1100..1500).contains(t) && *s)
    );
    assert!(bench.stale_seen.iter().any(|(t, s)| *t > 1600 && !*s));
    assert!(!plant.command_stale());
}

#[test]
#[ignore = "needs vcan0 and can-utils: run scripts/vcan-test"]
fn vcan_candump_and_cansend_round_trip_through_the_dbc_layout() {
    let cfg = preset("tacrv-1972.toml", &[]);
    let ids = cfg.hil.plant.ids;
    let dump = Command::new("candump")
        .args(["-L", "-n", "3", IFACE])
        .stdout(std::process::Stdio::piped())
        .spawn()
        .expect("candump");
    std::thread::sleep(Duration::from_millis(300));
    let mut plant = Plant::new(
        cfg.model.clone(),
        cfg.hil.integration,
        cfg.hil.plant.clone(),
    );
    let mut bus = SocketCanBus::open(IFACE).unwrap();
    for f in plant.tick().iter() {
        bus.send(f).unwrap();
    }
    let out = dump.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    // `(time) vcan0 100#<hex>`: decode the PlantForces line with the codec.
    let line = text
        .lines()
        .find(|l| l.contains(&format!("{:03X}#", ids.plant_forces)))
        .unwrap_or_else(|| panic!("{text}"));
    let hex = line.rsplit('#').next().unwrap();
    let mut data = [0u8; 8];
    for (k, b) in data.iter_mut().enumerate() {
        *b = u8::from_str_radix(&hex[2 * k..2 * k + 2], 16).unwrap();
    }
    let upper = collector_hil::can::decode(collector_hil::can::signal::BRUSH_FORCE_UPPER, &data);
    assert!(
        (upper - plant.outputs().brush_pressure[0]).abs() <= 0.05,
        "candump {upper} vs plant {}",
        plant.outputs().brush_pressure[0]
    );
    // cansend a DamperCommand (mode 1, counter 0, coeff 0, force 25 N as f32 LE).
    let force = 25.0f32.to_le_bytes();
    let payload = format!(
        "0100 0000 {:02X}{:02X}{:02X}{:02X}",
        force[0], force[1], force[2], force[3]
    )
    .replace(' ', "");
    let status = Command::new("cansend")
        .args([IFACE, &format!("{:03X}#{payload}", ids.damper_command)])
        .status()
        .unwrap();
    assert!(status.success());
    let deadline = Instant::now() + Duration::from_secs(2);
    let mut got: Option<Frame> = None;
    while got.is_none() && Instant::now() < deadline {
        got = bus
            .try_recv()
            .unwrap()
            .filter(|f| f.id == ids.damper_command);
    }
    plant.on_frame(&got.expect("the cansend frame arrives"));
    assert_eq!(plant.counters().commands_received, 1);
    assert_eq!(plant.counters().rejected_commands(), 0);
}

/// Lock-step on a real vcan0: the scenario runner's plant waits for each tick's command.
fn lockstep_on_vcan(
    controller: collector_hil::scenario::run::Controller,
) -> (
    collector_hil::scenario::Scenario,
    collector_hil::scenario::run::RunOutcome,
) {
    use collector_hil::scenario::run::{TestOptions, run_scenario};
    let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .join("hil-config/scenarios/resonance-crossing.toml");
    let sc = collector_hil::scenario::Scenario::load(&path).unwrap_or_else(|e| panic!("{e}"));
    let opts = TestOptions {
        interface: Some(IFACE.into()),
        controller,
        lockstep: true,
        // Software emulation in the VM is slow: a generous wait per tick.
        lockstep_timeout: Duration::from_secs(5),
        record_dir: None,
        live: None,
        stop: None,
        reference_on_thread: false,
    };
    let run = run_scenario(&sc, &opts, None).unwrap();
    // The per-tick round trip (plant frames out, the command back), for BENCHMARKS.md:
    // printed, not asserted (the VM's speed is not the code's). The loop's compute time is
    // on the simulated clock here (zero), so the plant's share is read against the run
    // with the built-in controller, whose round trip bounds the plant's part.
    let per_tick_us = run.info.wall_seconds * 1e6 / run.info.ticks.max(1) as f64;
    println!(
        "vcan0 lock-step ({}): {} ticks, {:.1} s plant time in {:.1} s wall, real-time factor {:.2}, misses {}\n\
         per tick: {per_tick_us:.0} us wall (the round trip)\n{}",
        run.info.controller,
        run.info.ticks,
        run.info.sim_seconds,
        run.info.wall_seconds,
        run.info.realtime_factor,
        run.info.lockstep_misses,
        run.verdict.table()
    );
    (sc, run)
}

fn assert_lockstep_equals_replay(
    sc: &collector_hil::scenario::Scenario,
    run: &collector_hil::scenario::run::RunOutcome,
) {
    let replayed = collector_hil::scenario::run::replay_frames(sc, &run.rx_log, run.info.ticks);
    if let Some(k) = (0..replayed.len()).find(|&k| replayed[k] != run.samples[k]) {
        panic!(
            "tick {}: loop {:?} vs replay {:?}",
            k + 1,
            run.samples[k],
            replayed[k]
        );
    }
}

#[test]
#[ignore = "needs vcan0: run scripts/vcan-test"]
fn vcan_lockstep_with_the_reference_controller_passes_and_equals_its_replay() {
    let (sc, run) =
        lockstep_on_vcan(collector_hil::scenario::run::Controller::Reference { gain: 2000.0 });
    assert_eq!(run.info.ticks, sc.ticks());
    assert_eq!(run.info.lockstep_misses, 0);
    assert_eq!(run.info.lockstep_matched, sc.ticks() - 1);
    assert!(run.verdict.passed(), "{}", run.verdict.table());
    assert_lockstep_equals_replay(&sc, &run);
}

#[test]
#[ignore = "needs vcan0, python-can and cantools: run scripts/vcan-test"]
fn vcan_lockstep_with_the_python_can_controller_passes_and_equals_its_replay() {
    let python = std::env::var("COLLECTOR_HIL_PYTHON").unwrap_or_else(|_| "python3".into());
    let root = env!("CARGO_MANIFEST_DIR");
    let mut controller = KillOnDrop(
        Command::new(&python)
            .arg(format!("{root}/scripts/python-controller.py"))
            .args(["--channel", IFACE])
            .arg("--dbc")
            .arg(format!("{root}/hil-config/collector-hil.dbc"))
            .stdout(std::process::Stdio::piped())
            .spawn()
            .unwrap_or_else(|e| panic!("{python} scripts/python-controller.py: {e}")),
    );
    let mut line = String::new();
    std::io::BufRead::read_line(
        &mut std::io::BufReader::new(controller.0.stdout.take().unwrap()),
        &mut line,
    )
    .unwrap();
    assert!(
        line.contains("listening"),
        "python controller did not start: {line:?}"
    );
    let (sc, run) = lockstep_on_vcan(collector_hil::scenario::run::Controller::External);
    assert_eq!(run.info.ticks, sc.ticks());
    assert_eq!(
        run.info.lockstep_misses, 0,
        "the python controller missed ticks"
    );
    assert_eq!(run.info.lockstep_matched, sc.ticks() - 1);
    assert_eq!(run.info.counters.rejected_commands(), 0);
    assert!(run.verdict.passed(), "{}", run.verdict.table());
    assert_lockstep_equals_replay(&sc, &run);
}
