//! The command round trip as the plant observes it (issue 18): `PlantForces` out to the
//! `DamperCommand` whose `Counter` echoes its tick taken. On a simulated clock the
//! figures are exact; the CLI tests check the built-in echoing controller of `run`, its
//! refusals and its stop on a signal (no timing is judged).

use std::io::{BufRead, BufReader};
use std::process::{Command, Stdio};
use std::sync::atomic::AtomicBool;

use collector_hil::can::{Bus, InProcessBus, MODE_FORCE, damper_command, decode, signal};
use collector_hil::hil::rt::plant::Plant;
use collector_hil::hil::rt::{LoopParams, SimClock, TickHook, Timing, period_ns, run_loop};

use super::preset;

/// A controller stepped after each plant tick: it answers the `PlantForces` it read with
/// `Counter` = its tick minus `lag_back` (0: the tick itself).
struct Echo {
    bus: InProcessBus,
    forces_id: u16,
    command_id: u16,
    lag_back: u8,
}

impl TickHook for Echo {
    fn after_tick(&mut self, _: u64, _: &Timing) {
        while let Ok(Some(f)) = self.bus.try_recv() {
            if f.id == self.forces_id {
                let tick = decode(signal::TICK, &f.data) as u64 as u8;
                let c = tick.wrapping_sub(self.lag_back);
                let cmd = damper_command(self.command_id, MODE_FORCE, c, 10.0, 0.0);
                self.bus.send(&cmd).unwrap();
            }
        }
    }
}

fn looped(ticks: u64, lag_back: u8, compute_ns: u64) -> (Plant, Timing) {
    let cfg = preset("closed-loop-demo.toml", &["hil.rate=\"1 kHz\""]);
    let h = &cfg.hil;
    let mut plant = Plant::new(cfg.model.clone(), h.integration, h.plant.clone());
    let (mut plant_bus, bench_bus) = InProcessBus::pair(1 << 16);
    let mut echo = Echo {
        bus: bench_bus,
        forces_id: h.plant.ids.plant_forces,
        command_id: h.plant.ids.damper_command,
        lag_back,
    };
    let mut clock = SimClock::new(move |_| compute_ns);
    let params = LoopParams {
        period_ns: period_ns(h.plant.rate_hz),
        overrun: h.overrun,
        max_ticks: Some(ticks),
    };
    let stop = AtomicBool::new(false);
    let timing = run_loop(
        &mut plant,
        &mut plant_bus,
        &mut clock,
        params,
        &stop,
        None,
        &mut echo,
        None,
    )
    .unwrap();
    (plant, timing)
}

#[test]
fn an_echoed_tick_is_matched_one_tick_later_at_the_period_minus_the_compute_time() {
    let (plant, t) = looped(1000, 0, 100_000);
    let r = &t.round_trip;
    // Every tick but the last is answered, in the read of the next tick.
    assert_eq!(r.matched(), 999);
    assert_eq!(r.unmatched, 0);
    assert_eq!(plant.counters().commands_received, 999);
    assert_eq!((r.ticks.min(), r.ticks.max()), (1, 1));
    // Sent when the tick's frames were out (wake + 100 µs), taken at the next wake.
    assert!(
        r.nanos.equivalent(r.nanos.min(), 900_000),
        "{}",
        r.nanos.min()
    );
    assert!(
        r.nanos.equivalent(r.nanos.max(), 900_000),
        "{}",
        r.nanos.max()
    );
    let text = r.report(50, 1000);
    assert!(text.contains("999 commands matched, 0 unmatched"), "{text}");
    assert!(text.contains("+1: 999 (100.00 %)"), "{text}");
}

#[test]
fn the_counter_names_the_tick_so_an_older_echo_shows_as_ticks_late() {
    // The controller names the tick three before the one it read: matched to that tick.
    let (_, t) = looped(500, 3, 200_000);
    let r = &t.round_trip;
    assert!(r.matched() >= 496, "{}", r.matched());
    assert_eq!((r.ticks.min(), r.ticks.max()), (4, 4));
    assert!(
        r.nanos.equivalent(r.nanos.min(), 3_800_000),
        "{}",
        r.nanos.min()
    );
}

fn bin() -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_collector-hil"));
    c.current_dir(env!("CARGO_MANIFEST_DIR"));
    c
}

#[test]
fn run_with_the_built_in_controller_prints_the_round_trip() {
    let out = bin()
        .args(["run", "--interface", "inprocess", "--ticks", "1500"])
        .args(["--controller", "reference", "--round-trip"])
        .output()
        .unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(
        out.status.success(),
        "{text}{}",
        String::from_utf8_lossy(&out.stderr)
    );
    assert!(
        text.contains("built-in controller (answers each tick"),
        "{text}"
    );
    let line = text
        .lines()
        .find(|l| l.starts_with("round trip"))
        .unwrap_or_else(|| panic!("no round trip line: {text}"));
    let matched: u64 = line
        .split(": ")
        .nth(1)
        .and_then(|s| s.split(' ').next())
        .and_then(|n| n.parse().ok())
        .unwrap_or_else(|| panic!("{line}"));
    // How many depends on the host's scheduling; that the answers are matched does not.
    assert!(matched > 0, "{text}");
    assert!(text.contains("taken in tick +"), "{text}");
    assert!(text.contains("histogram: from µs"), "{text}");
}

#[test]
fn run_refuses_an_unknown_controller_and_the_echoing_controller_refuses_inprocess() {
    let out = bin()
        .args(["run", "--interface", "inprocess", "--ticks", "10"])
        .args(["--controller", "skyhook9"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{err}");
    assert!(
        err.contains("skyhook9") && err.contains("reference"),
        "{err}"
    );
    let out = bin()
        .args(["controller", "--interface", "inprocess", "--echo-tick"])
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&out.stderr);
    assert_ne!(out.status.code(), Some(0), "{err}");
    assert!(err.contains("inprocess"), "{err}");
}

#[test]
fn sigint_stops_run_and_its_built_in_controller_with_the_summary() {
    let mut child = bin()
        .args([
            "run",
            "--interface",
            "inprocess",
            "--controller",
            "reference",
        ])
        .args(["--round-trip", "--log-format", "text"])
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .unwrap();
    // The session is assembled once "plant ready" is logged (the signal may reach it
    // before the first tick: the stop and the summary are what is tested).
    let stderr = child.stderr.take().unwrap();
    let mut lines = BufReader::new(stderr).lines();
    for l in lines.by_ref() {
        if l.unwrap().contains("plant ready") {
            break;
        }
    }
    std::thread::spawn(move || lines.for_each(drop));
    // SAFETY: plain kill(2) on the child's pid.
    unsafe { libc::kill(child.id() as i32, libc::SIGINT) };
    let out = child.wait_with_output().unwrap();
    let text = String::from_utf8_lossy(&out.stdout);
    assert!(out.status.success(), "{text}");
    assert!(text.contains("built-in controller"), "{text}");
    assert!(text.contains("commands matched"), "{text}");
}
