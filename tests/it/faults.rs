//! Fault insertion on the in-process bus with a simulated clock: each fault changes
//! what the controller sees or what the plant does the way it claims, measurably,
//! and everything is back to normal when it ends; the same timeline twice gives
//! byte-identical frames.

use std::sync::atomic::AtomicBool;

use collector_hil::can::{
    self, Bus, Frame, Ids, InProcessBus, PLANT_MOTION, PLANT_RAILS, PLANT_STATUS,
};
use collector_hil::config::Config;
use collector_hil::controller::SkyhookController;
use collector_hil::hil::fault::{FaultTimeline, TimedFault};
use collector_hil::hil::rt::plant::Plant;
use collector_hil::hil::rt::{LoopParams, SimClock, TickHook, Timing, period_ns, run_loop};
use collector_hil::model::StepInputs;

use super::preset;

/// The controller end of the bus: records every frame with the tick that sent it.
pub(super) struct Bench {
    bus: InProcessBus,
    controller: Option<SkyhookController>,
    ids: Ids,
    /// (index of the tick that sent it, frame); tick `k`'s frames carry `Tick = k + 1`.
    seen: Vec<(u64, Frame)>,
}

impl TickHook for Bench {
    fn after_tick(&mut self, ticks_done: u64, _: &Timing) {
        while let Ok(Some(f)) = self.bus.try_recv() {
            if let Some(c) = self.controller.as_mut() {
                c.on_frame(&self.ids, &f);
            }
            self.seen.push((ticks_done - 1, f));
        }
        if let Some(c) = self.controller.as_mut() {
            let cmd = c.command(&self.ids);
            self.bus.send(&cmd).unwrap();
        }
    }
}

pub(super) struct Run {
    plant: Plant,
    pub(super) seen: Vec<(u64, Frame)>,
    /// What the actuator applied in tick `k` (index `k`), the brush pressures and rail midspans after it.
    applied: Vec<StepInputs>,
    pub(super) pressure: Vec<[f64; 2]>,
    pub(super) rail_midspan: Vec<[f64; 2]>,
}

pub(super) fn timeline(cfg: &Config, faults: &[&str]) -> FaultTimeline {
    let entries: Vec<TimedFault> = faults
        .iter()
        .map(|t| TimedFault::parse(t).unwrap_or_else(|e| panic!("{t}: {e}")))
        .collect();
    FaultTimeline::new(entries, cfg.hil.plant.rate_hz).unwrap()
}

/// The real loop, one tick per call so the plant's state can be read between ticks.
pub(super) fn run(cfg: &Config, faults: &[&str], ticks: u64, controlled: bool) -> Run {
    let h = &cfg.hil;
    let mut plant = Plant::new(cfg.model.clone(), h.integration, h.plant.clone());
    plant.set_faults(timeline(cfg, faults)).unwrap();
    let (mut plant_bus, bench_bus) = InProcessBus::pair(1 << 16);
    let mut bench = Bench {
        bus: bench_bus,
        controller: controlled.then(|| SkyhookController::new(2000.0, h.plant.actuator.max_force)),
        ids: h.plant.ids,
        seen: Vec::new(),
    };
    let mut clock = SimClock::new(|_| 20_000);
    let stop = AtomicBool::new(false);
    let (mut applied, mut pressure, mut rail_midspan) = (Vec::new(), Vec::new(), Vec::new());
    for t in 0..ticks {
        let params = LoopParams {
            period_ns: period_ns(h.plant.rate_hz),
            overrun: h.overrun,
            max_ticks: Some(t + 1),
        };
        run_loop(
            &mut plant,
            &mut plant_bus,
            &mut clock,
            params,
            &stop,
            None,
            &mut bench,
            None,
        )
        .unwrap();
        applied.push(plant.applied());
        pressure.push(plant.outputs().brush_pressure);
        rail_midspan.push(plant.outputs().rail_midspan);
    }
    Run {
        plant,
        seen: bench.seen,
        applied,
        pressure,
        rail_midspan,
    }
}

pub(super) fn cfg() -> Config {
    // The n = 2 resonance of the undamped collector (fig 9) at 1 kHz: plenty of motion.
    preset(
        "tacrv-1972.toml",
        &["run.speed=\"52.5 mph\"", "hil.rate=\"1 kHz\""],
    )
}

pub(super) fn frames_of(r: &Run, id: u16) -> Vec<(u64, Frame)> {
    r.seen.iter().filter(|(_, f)| f.id == id).copied().collect()
}

pub(super) fn signal(f: &Frame, m: &can::Message, name: &str) -> f64 {
    let s = m.signals.iter().find(|s| s.name == name).unwrap();
    can::decode(s, &f.data)
}

/// Signal `name` of message `m` (id `id`) as the bench received it: (sending tick, value).
pub(super) fn series(r: &Run, id: u16, m: &can::Message, name: &str) -> Vec<(u64, f64)> {
    frames_of(r, id)
        .iter()
        .map(|(t, f)| (*t, signal(f, m, name)))
        .collect()
}

pub(super) fn within(t: u64, from: u64, to: u64) -> bool {
    (from..to).contains(&t)
}

#[test]
fn drop_all_one_message_and_every_kth() {
    let cfg = cfg();
    let ids = cfg.hil.plant.ids;
    let clean = run(&cfg, &[], 1000, false);
    let count = |r: &Run, id: u16, a: u64, b: u64| {
        frames_of(r, id)
            .iter()
            .filter(|(t, _)| within(*t, a, b))
            .count()
    };
    assert_eq!(count(&clean, ids.plant_motion, 200, 300), 100);
    let all = run(&cfg, &["drop at_tick=200 for_ticks=100"], 1000, false);
    for id in [
        ids.plant_forces,
        ids.plant_motion,
        ids.plant_rails,
        ids.plant_status,
    ] {
        assert_eq!(count(&all, id, 200, 300), 0, "0x{id:X} during drop-all");
        assert_eq!(
            count(&all, id, 300, 1000),
            count(&clean, id, 300, 1000),
            "0x{id:X} after"
        );
    }
    assert_eq!(all.plant.fault_counters().tx_dropped, 100 * 3 + 10);
    let one = run(
        &cfg,
        &["drop message=PlantMotion at_tick=200 for_ticks=100"],
        1000,
        false,
    );
    assert_eq!(count(&one, ids.plant_motion, 200, 300), 0);
    assert_eq!(count(&one, ids.plant_forces, 200, 300), 100);
    let kth = run(
        &cfg,
        &["drop message=PlantMotion every=4 at_tick=200 for_ticks=100"],
        1000,
        false,
    );
    assert_eq!(count(&kth, ids.plant_motion, 200, 300), 75);
    assert_eq!(
        count(&kth, ids.plant_motion, 300, 400),
        100,
        "all back after the fault"
    );
}

#[test]
fn delay_shifts_frames_by_n_ticks_and_ends_clean() {
    let cfg = cfg();
    let ids = cfg.hil.plant.ids;
    let r = run(
        &cfg,
        &["delay message=PlantForces ticks=5 at_tick=200 for_ticks=100"],
        400,
        false,
    );
    let ticks = series(&r, ids.plant_forces, &can::PLANT_FORCES, "Tick");
    for &(sent, tick) in &ticks {
        let lag = sent + 1 - tick as u64;
        let expect = if within(sent, 205, 300) { 5 } else { 0 };
        assert_eq!(lag, expect, "sent in tick {sent}: Tick {tick}");
    }
    // Nothing for the first 5 ticks of the delay; the 5 frames in the line at its end are discarded.
    assert_eq!(
        ticks.iter().filter(|(s, _)| within(*s, 200, 205)).count(),
        0
    );
    assert_eq!(ticks.len(), 400 - 5 - 5 + 5);
    assert_eq!(r.plant.fault_counters().tx_delay_discarded, 5);
    assert_eq!(
        frames_of(&r, ids.plant_motion).len(),
        400,
        "other messages on time"
    );
}

#[test]
fn signal_faults_falsify_what_the_controller_sees_and_stop() {
    let cfg = cfg();
    let ids = cfg.hil.plant.ids;
    // Passive plant: signal faults do not change its dynamics, so the clean run is the truth.
    let clean = run(&cfg, &[], 600, false);
    let truth = series(&clean, ids.plant_motion, &PLANT_MOTION, "CollectorVel");
    let lsb = 0.1 + 1e-9; // mm/s
    let check = |faults: &[&str], expect: &dyn Fn(f64, f64) -> bool, what: &str| {
        let r = run(&cfg, faults, 600, false);
        let seen = series(&r, ids.plant_motion, &PLANT_MOTION, "CollectorVel");
        assert_eq!(seen.len(), truth.len());
        for ((t, v), (_, x)) in seen.iter().zip(&truth) {
            if within(*t, 200, 400) {
                assert!(expect(*v, *x), "{what} at {t}: saw {v}, truth {x}");
            } else {
                assert_eq!(v, x, "{what} outside its window at {t}");
            }
        }
        assert_eq!(r.pressure, clean.pressure, "{what} changed the plant");
    };
    check(
        &["offset signal=CollectorVel value=50 at_tick=200 for_ticks=200"],
        &|v, x| (v - (x + 50.0)).abs() <= lsb,
        "offset",
    );
    check(
        &["scale signal=PlantMotion.CollectorVel factor=-2 at_tick=200 for_ticks=200"],
        &|v, x| (v + 2.0 * x).abs() <= lsb,
        "scale",
    );
    let before = truth.iter().find(|(t, _)| *t == 199).unwrap().1;
    check(
        &["freeze signal=CollectorVel at_tick=200 for_ticks=200"],
        &|v, _| v == before,
        "freeze",
    );
    assert!(
        truth
            .iter()
            .filter(|(t, _)| within(*t, 200, 400))
            .any(|(_, x)| *x != before),
        "the truth moves while frozen (the test can fail)"
    );
    // Noise: the error has the asked-for standard deviation and no bias.
    let sigma = 20.0;
    let r = run(
        &cfg,
        &["noise signal=CollectorVel sigma=20 seed=3 at_tick=200 for_ticks=200"],
        600,
        false,
    );
    let seen = series(&r, ids.plant_motion, &PLANT_MOTION, "CollectorVel");
    let mut err = Vec::new();
    for ((t, v), (_, x)) in seen.iter().zip(&truth) {
        if within(*t, 200, 400) {
            err.push(v - x);
        } else {
            assert_eq!(v, x, "noise outside its window at {t}");
        }
    }
    let n = err.len() as f64;
    let mean = err.iter().sum::<f64>() / n;
    let sd = (err.iter().map(|e| (e - mean).powi(2)).sum::<f64>() / n).sqrt();
    println!("noise σ = {sigma} mm/s: measured mean {mean:.2}, σ {sd:.2} over {n} ticks");
    assert!((sd - sigma).abs() < 0.15 * sigma, "σ {sd}");
    assert!(mean.abs() < 4.0 * sigma / n.sqrt(), "mean {mean}");
}

#[test]
fn speed_sensor_fault_changes_the_speed_signal_only() {
    let cfg = cfg();
    let ids = cfg.hil.plant.ids;
    let clean = run(&cfg, &[], 300, false);
    let truth = series(&clean, ids.plant_rails, &PLANT_RAILS, "Speed");
    let true_kmh = truth[0].1;
    assert!((true_kmh - 84.49).abs() < 0.01, "{true_kmh}");
    for (fault, expect) in [
        ("speed-sensor mode=zero at_tick=100 for_ticks=100", 0.0),
        (
            "speed-sensor mode=value value=100km/h at_tick=100 for_ticks=100",
            100.0,
        ),
        (
            "speed-sensor mode=scale factor=0.5 at_tick=100 for_ticks=100",
            0.5 * true_kmh,
        ),
    ] {
        let r = run(&cfg, &[fault], 300, false);
        let seen = series(&r, ids.plant_rails, &PLANT_RAILS, "Speed");
        for ((t, v), (_, x)) in seen.iter().zip(&truth) {
            if within(*t, 100, 200) {
                assert!((v - expect).abs() <= 0.0051, "{fault} at {t}: {v} km/h");
            } else {
                assert_eq!(v, x, "{fault} at {t}");
            }
        }
        // The plant's own speed (and so its dynamics) is untouched.
        assert_eq!(r.pressure, clean.pressure, "{fault}");
    }
    let stuck = run(
        &cfg,
        &["speed-sensor mode=stuck at_tick=100 for_ticks=100"],
        300,
        false,
    );
    assert!(
        series(&stuck, ids.plant_rails, &PLANT_RAILS, "Speed")
            .iter()
            .all(|(_, v)| *v == true_kmh)
    );
}

#[test]
fn stuck_and_cut_actuator_ignore_commands_then_recover() {
    let cfg = cfg();
    let ids = cfg.hil.plant.ids;
    let clean = run(&cfg, &[], 2000, true);
    let stuck = run(
        &cfg,
        &["actuator-stuck at_tick=1000 for_ticks=300"],
        2000,
        true,
    );
    assert_eq!(
        stuck.applied[..1000],
        clean.applied[..1000],
        "before the fault"
    );
    let held = stuck.applied[999].damper_force;
    assert!(held != 0.0);
    for t in 1000..1300 {
        assert_eq!(stuck.applied[t].damper_force, held, "stuck at tick {t}");
    }
    assert!(
        clean.applied[1000..1300]
            .iter()
            .any(|a| a.damper_force != held),
        "the commands move (the test can fail)"
    );
    assert!(
        stuck.applied[1301..1400]
            .iter()
            .any(|a| a.damper_force != held),
        "follows the commands again"
    );
    assert_eq!(stuck.plant.counters().rejected_commands(), 0);

    let cut = run(
        &cfg,
        &["actuator-passive at_tick=1000 for_ticks=300"],
        2000,
        true,
    );
    for t in 1000..1300 {
        assert_eq!(cut.applied[t].damper_force, 0.0, "cut at tick {t}");
        assert_eq!(cut.applied[t].brush_damping, None);
    }
    assert!(
        cut.applied[1310..1400]
            .iter()
            .any(|a| a.damper_force.abs() > 1.0)
    );
    // Without the damper the collector moves more than with it.
    let amp = |r: &Run, a: u64, b: u64| {
        series(r, ids.plant_motion, &PLANT_MOTION, "CollectorDisp")
            .iter()
            .filter(|(t, _)| within(*t, a, b))
            .map(|(_, v)| v.abs())
            .fold(0.0, f64::max)
    };
    println!(
        "largest collector displacement in the cut window: controlled {:.3} mm, cut {:.3} mm",
        amp(&clean, 1000, 1300),
        amp(&cut, 1000, 1300)
    );
    assert!(amp(&cut, 1000, 1300) > 1.2 * amp(&clean, 1000, 1300));
}

#[test]
fn silence_cuts_both_ways_and_the_watchdog_takes_over() {
    let cfg = cfg();
    let ids = cfg.hil.plant.ids;
    let r = run(&cfg, &["silence at_tick=1000 for_ticks=300"], 2000, true);
    assert!(
        r.seen.iter().all(|(t, _)| !within(*t, 1000, 1300)),
        "frames in the silence"
    );
    let c = r.plant.fault_counters();
    assert!(c.rx_dropped >= 299, "commands discarded: {}", c.rx_dropped);
    assert_eq!(
        r.plant.counters().watchdog_fallbacks,
        1,
        "no commands reach the plant"
    );
    assert_eq!(r.applied[1200].brush_damping, None);
    assert!(r.applied[1200].damper_force.abs() < 1e-6);
    assert!(!r.plant.command_stale(), "active again after the silence");
    assert_eq!(frames_of(&r, ids.plant_motion).len(), 2000 - 300);
}

#[test]
fn plant_status_carries_the_fault_category_bits() {
    let cfg = cfg();
    let ids = cfg.hil.plant.ids;
    let r = run(
        &cfg,
        &[
            "noise signal=CollectorAcc sigma=1 at_tick=100 for_ticks=100",
            "actuator-passive at_tick=300 for_ticks=100",
            "rail-sag from_span=0 to_span=100 factor=1.0 at_tick=500 for_ticks=100",
            "drop message=PlantMotion every=2 at_tick=700 for_ticks=100",
        ],
        900,
        false,
    );
    let names = ["FaultSignal", "FaultActuator", "FaultRail", "FaultFrames"];
    let status = frames_of(&r, ids.plant_status);
    assert_eq!(status.len(), 90);
    for (t, f) in status {
        let bits: Vec<bool> = names
            .iter()
            .map(|n| signal(&f, &PLANT_STATUS, n) > 0.5)
            .collect();
        let expect: Vec<bool> = [100, 300, 500, 700]
            .iter()
            .map(|&a| within(t, a, a + 100))
            .collect();
        assert_eq!(bits, expect, "status of tick {t}");
    }
}
