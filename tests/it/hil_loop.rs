//! The real-time loop on the in-process bus with a simulated clock: closed loop,
//! watchdog, rejected commands, overruns, bus-load refusal, determinism.

use std::sync::atomic::AtomicBool;

use collector_hil::can::damper_command;
use collector_hil::can::{Bus, Frame, InProcessBus};
use collector_hil::config::Config;
use collector_hil::controller::SkyhookController;
use collector_hil::hil::rt::plant::Plant;
use collector_hil::hil::rt::{LoopParams, SimClock, TickHook, Timing, period_ns, run_loop};

use super::preset;

/// The controller end of the bus, stepped once per plant tick.
pub(super) struct Bench<F: FnMut(u64, &mut SkyhookController) -> Option<Frame>> {
    bus: InProcessBus,
    controller: SkyhookController,
    ids: collector_hil::can::Ids,
    decide: F,
    seen: Vec<Frame>,
    max_disp: f64,
    record_from: u64,
}

impl<F: FnMut(u64, &mut SkyhookController) -> Option<Frame>> TickHook for Bench<F> {
    fn after_tick(&mut self, tick: u64, _: &Timing) {
        while let Ok(Some(f)) = self.bus.try_recv() {
            self.controller.on_frame(&self.ids, &f);
            self.seen.push(f);
        }
        if tick >= self.record_from {
            self.max_disp = self
                .max_disp
                .max(self.controller.observed().collector_disp.abs());
        }
        if let Some(cmd) = (self.decide)(tick, &mut self.controller) {
            self.bus.send(&cmd).unwrap();
        }
    }
}

pub(super) fn run<F: FnMut(u64, &mut SkyhookController) -> Option<Frame>>(
    cfg: &Config,
    ticks: u64,
    decide: F,
    compute_ns: impl FnMut(u64) -> u64 + Send + 'static,
) -> (Plant, Bench<F>, Timing) {
    let h = &cfg.hil;
    let mut plant = Plant::new(cfg.model.clone(), h.integration, h.plant.clone());
    let (mut plant_bus, bench_bus) = InProcessBus::pair(1 << 16);
    let mut bench = Bench {
        bus: bench_bus,
        controller: SkyhookController::new(2000.0, h.plant.actuator.max_force),
        ids: h.plant.ids,
        decide,
        seen: Vec::new(),
        max_disp: 0.0,
        record_from: ticks / 2,
    };
    let mut clock = SimClock::new(compute_ns);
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
        &mut bench,
        None,
    )
    .unwrap();
    (plant, bench, timing)
}

pub(super) fn resonant() -> Config {
    // The n = 2 resonance of the undamped collector (fig 9) at 1 kHz.
    preset(
        "tacrv-1972.toml",
        &["run.speed=\"52.5 mph\"", "hil.rate=\"1 kHz\""],
    )
}

#[test]
fn skyhook_controller_removes_the_resonance_seen_in_passive_mode() {
    let cfg = resonant();
    let (_, passive, t) = run(&cfg, 10_000, |_, _| None, |_| 20_000);
    assert_eq!(t.overruns, 0);
    let (plant, active, _) = run(
        &cfg,
        10_000,
        |_, c| Some(c.command(&cfg.hil.plant.ids)),
        |_| 20_000,
    );
    assert!(!plant.command_stale());
    assert_eq!(plant.counters().rejected_commands(), 0);
    let ratio = passive.max_disp / active.max_disp;
    println!(
        "collector amplitude over 5–10 s: passive {:.2} mm, skyhook {:.2} mm",
        passive.max_disp * 1e3,
        active.max_disp * 1e3
    );
    assert!(ratio > 5.0, "skyhook cut the resonance only {ratio:.1}×");
}

#[test]
fn watchdog_falls_back_to_passive_and_recovers() {
    let cfg = resonant();
    let watchdog = cfg.hil.plant.watchdog_periods as u64;
    let ids = cfg.hil.plant.ids;
    // Commands for ticks < 1000, silence until 1500, commands again.
    let (plant, bench, _) = run(
        &cfg,
        2000,
        |t, c| (!(1000..1500).contains(&t)).then(|| c.command(&ids)),
        |_| 20_000,
    );
    assert!(
        !plant.command_stale(),
        "active again after the controller came back"
    );
    assert_eq!(plant.counters().watchdog_fallbacks, 1);
    // The status frames say so: stale within the watchdog time after the silence, and clear after.
    let stale_at: Vec<(u64, bool)> = {
        let mut obs = collector_hil::controller::Observed::default();
        bench
            .seen
            .iter()
            .filter_map(|f| {
                obs.update(&ids, f);
                (f.id == ids.plant_status).then(|| (obs.tick, obs.command_stale.unwrap()))
            })
            .collect()
    };
    let first_stale = stale_at.iter().find(|(t, s)| *t > 900 && *s).unwrap().0;
    assert!(
        first_stale <= 1000 + watchdog + cfg.hil.plant.status_every as u64 + 1,
        "stale reported at tick {first_stale}"
    );
    assert!(stale_at.iter().any(|(t, s)| (1300..1500).contains(t) && *s));
    assert!(stale_at.iter().any(|(t, s)| *t > 1510 && !*s), "recovered");
}

#[test]
fn bad_commands_are_rejected_counted_and_never_applied() {
    let cfg = resonant();
    let id = cfg.hil.plant.ids.damper_command;
    let mut plant = Plant::new(
        cfg.model.clone(),
        cfg.hil.integration,
        cfg.hil.plant.clone(),
    );
    let force = |p: &Plant| p.applied().damper_force;
    // Two good commands restore active mode (resync), the force is applied.
    plant.on_frame(&damper_command(id, 1, 7, 100.0, 0.0));
    plant.on_frame(&damper_command(id, 1, 8, 100.0, 0.0));
    plant.tick();
    assert_eq!(force(&plant), 100.0);
    let mut nan = damper_command(id, 1, 9, 0.0, 0.0);
    nan.data[4..8].copy_from_slice(&f32::NAN.to_le_bytes());
    let mut short = damper_command(id, 1, 9, -300.0, 0.0);
    short.len = 6;
    for bad in [
        damper_command(id, 1, 11, -300.0, 0.0), // counter skips 9, 10
        damper_command(id, 1, 8, -300.0, 0.0),  // counter repeats
        damper_command(id, 7, 9, -300.0, 0.0),  // no such mode
        damper_command(id, 1, 9, -2.0e5, 0.0),  // beyond the command limit
        nan,
        short,
    ] {
        plant.on_frame(&bad);
        plant.tick();
        assert_eq!(force(&plant), 100.0, "rejected {bad} was applied");
    }
    let c = plant.counters();
    assert_eq!(
        (
            c.rejected_counter,
            c.rejected_range,
            c.rejected_not_finite,
            c.rejected_length
        ),
        (2, 2, 1, 1)
    );
    plant.on_frame(&damper_command(id, 1, 9, -300.0, 0.0));
    plant.tick();
    assert_eq!(force(&plant), -300.0, "the next good command is applied");
}

#[test]
fn actuator_saturates_and_counts() {
    let cfg = preset("tacrv-1972.toml", &["hil.actuator.max_force=\"50 N\""]);
    let id = cfg.hil.plant.ids.damper_command;
    let mut plant = Plant::new(
        cfg.model.clone(),
        cfg.hil.integration,
        cfg.hil.plant.clone(),
    );
    plant.on_frame(&damper_command(id, 1, 0, 400.0, 0.0));
    plant.on_frame(&damper_command(id, 1, 1, 400.0, 0.0));
    plant.tick();
    assert_eq!(plant.applied().damper_force, 50.0);
    assert_eq!(plant.counters().actuator_saturations, 1);
}

#[test]
fn overruns_are_counted_rephased_and_trip_the_fault_policy() {
    let cfg = preset(
        "tacrv-1972.toml",
        &[
            "hil.overrun_policy=\"fault\"",
            "hil.overrun_fault_count=3",
            "hil.overrun_window=\"100 ms\"",
        ],
    );
    // Ticks 100, 101, 102 take 2.5 periods each; everything else 20 µs.
    let (plant, bench, t) = run(
        &cfg,
        400,
        |_, _| None,
        |k| {
            if (100..103).contains(&k) {
                2_500_000
            } else {
                20_000
            }
        },
    );
    assert_eq!(t.overruns, 3);
    assert_eq!(
        t.skipped_ticks, 6,
        "each overrun skips the two deadlines it missed, no burst"
    );
    assert_eq!(plant.ticks(), 400);
    let ids = cfg.hil.plant.ids;
    let status = bench
        .seen
        .iter()
        .rev()
        .find(|f| f.id == ids.plant_status)
        .unwrap();
    assert_eq!(
        collector_hil::can::decode(collector_hil::can::signal::STATUS_STATE, &status.data) as u8,
        collector_hil::can::STATE_FAULT
    );
    assert_eq!(
        collector_hil::can::decode(collector_hil::can::signal::STATUS_OVERRUNS, &status.data)
            as u64,
        3
    );
}

#[test]
fn same_inputs_give_byte_identical_frames() {
    let cfg = preset("tacrv-1972.toml", &["run.speed=\"120 mph\""]);
    let ids = cfg.hil.plant.ids;
    let once = || {
        run(
            &cfg,
            3000,
            |t, c| (t % 7 != 3).then(|| c.command(&ids)),
            |k| 10_000 + (k % 13) * 1000,
        )
        .1
        .seen
    };
    let (a, b) = (once(), once());
    assert!(a.len() > 9000);
    assert_eq!(a, b);
}

#[test]
fn bus_load_over_70_percent_is_refused_with_the_margin_on_a_can_interface_only() {
    let cfg = preset("tacrv-1972.toml", &["hil.rate=\"10 kHz\""]);
    let e = cfg.hil.check_bus_load("vcan0").unwrap_err().to_string();
    assert!(
        e.contains("hil.rate") && e.contains("bus load") && e.contains("exceeds the 70 % limit by"),
        "{e}"
    );
    assert!(
        e.contains("`vcan0`") && e.contains("--interface inprocess"),
        "{e}"
    );
    // The in-process bus has no wire to overload.
    cfg.hil.check_bus_load("inprocess").unwrap();
    let ok = preset("tacrv-1972.toml", &["hil.rate=\"1 kHz\""]);
    assert!(ok.hil.bus_load < 0.7, "1 kHz load {}", ok.hil.bus_load);
}

#[test]
fn damping_mode_sets_the_brush_damping_and_passive_mode_clears_it() {
    let cfg = preset(
        "tacrv-1972.toml",
        &["hil.actuator.max_coefficient=\"3000 N*s/m\""],
    );
    let id = cfg.hil.plant.ids.damper_command;
    let mut plant = Plant::new(
        cfg.model.clone(),
        cfg.hil.integration,
        cfg.hil.plant.clone(),
    );
    plant.on_frame(&damper_command(id, 2, 0, 0.0, 1500.0));
    plant.on_frame(&damper_command(id, 2, 1, 0.0, 1500.0));
    plant.tick();
    assert_eq!(plant.applied().brush_damping, Some(1500.0));
    assert_eq!(plant.applied().damper_force, 0.0);
    plant.on_frame(&damper_command(id, 2, 2, 0.0, 9000.0));
    plant.tick();
    assert_eq!(
        plant.applied().brush_damping,
        Some(3000.0),
        "saturated at max_coefficient"
    );
    assert_eq!(plant.counters().actuator_saturations, 1);
    plant.on_frame(&damper_command(id, 0, 3, 0.0, 0.0));
    plant.tick();
    assert_eq!(
        plant.applied().brush_damping,
        None,
        "passive: the configured C_i"
    );
}

#[test]
fn can_fd_carries_a_rate_classical_can_refuses_and_bad_fd_settings_are_named() {
    let load = |overrides: &[&str]| {
        Config::load_with_overrides(
            &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("hil-config/tacrv-1972.toml"),
            &overrides.iter().map(|s| s.to_string()).collect::<Vec<_>>(),
        )
        .map_err(|e| e.to_string())
    };
    let classical = load(&["hil.rate=\"2 kHz\""]).unwrap();
    let refused = classical
        .hil
        .check_bus_load("can0")
        .unwrap_err()
        .to_string();
    assert!(refused.contains("use CAN FD"), "{refused}");
    let fd = load(&[
        "hil.rate=\"2 kHz\"",
        "hil.can_fd=true",
        "hil.data_bitrate_bit_per_s=5000000",
    ])
    .unwrap();
    assert_eq!(fd.hil.data_bitrate, Some(5e6));
    assert!(
        (0.40..0.50).contains(&fd.hil.bus_load),
        "{}",
        fd.hil.bus_load
    );
    let default_fd = load(&["hil.can_fd=true"]).unwrap();
    assert_eq!(
        default_fd.hil.data_bitrate,
        Some(2e6),
        "2 Mbit/s by default"
    );
    let orphan = load(&["hil.data_bitrate_bit_per_s=5000000"]).unwrap_err();
    assert!(
        orphan.contains("hil.data_bitrate_bit_per_s") && orphan.contains("hil.can_fd"),
        "{orphan}"
    );
    let slow = load(&["hil.can_fd=true", "hil.data_bitrate_bit_per_s=500000"]).unwrap_err();
    assert!(
        slow.contains("hil.data_bitrate_bit_per_s") && slow.contains("500000"),
        "{slow}"
    );
}

#[test]
fn watchdog_counts_skipped_ticks_as_wall_time() {
    // The controller stops at tick 300; from then every tick overruns, so each executed
    // tick is w/2 + 1 periods of wall time. Six executed ticks exceed the w-period watchdog:
    // by wall time it falls back; by executed ticks (6 ≤ w) it would not.
    let cfg = resonant();
    assert_eq!(cfg.hil.plant.watchdog_periods, 10);
    let ids = cfg.hil.plant.ids;
    let period = period_ns(cfg.hil.plant.rate_hz);
    let (plant, _, timing) = run(
        &cfg,
        306,
        |t, c| (t < 300).then(|| c.command(&ids)),
        move |k| {
            if k >= 300 {
                3 * period + period / 2
            } else {
                20_000
            }
        },
    );
    assert!(timing.skipped_ticks >= 18, "{}", timing.skipped_ticks);
    assert_eq!(plant.counters().watchdog_fallbacks, 1);
    assert!(plant.command_stale());
}

#[test]
fn skipped_ticks_alone_expire_the_watchdog_of_the_plant() {
    let cfg = resonant();
    let h = &cfg.hil;
    let mut p = h.plant.clone();
    p.resync_commands = 1;
    let w = p.watchdog_periods as u64;
    let id = p.ids.damper_command;
    let mut plant = Plant::new(cfg.model.clone(), h.integration, p);
    plant.on_frame(&damper_command(
        id,
        collector_hil::can::MODE_FORCE,
        0,
        10.0,
        0.0,
    ));
    plant.tick();
    assert!(!plant.command_stale());
    // One executed tick later, but `w` periods of wall time skipped in between.
    plant.skip_ticks(w);
    plant.tick();
    assert!(
        plant.command_stale(),
        "the watchdog ignored {w} skipped ticks"
    );
    assert_eq!(plant.counters().watchdog_fallbacks, 1);
}

#[test]
fn status_counters_wrap_mod_65536() {
    use collector_hil::can::{decode, signal};
    let cfg = resonant();
    let h = &cfg.hil;
    let ids = h.plant.ids;
    let mut plant = Plant::new(cfg.model.clone(), h.integration, h.plant.clone());
    let short = Frame::received(ids.damper_command as u32, &[0; 4]);
    for _ in 0..70_000 {
        plant.on_frame(&short);
    }
    let status = (0..h.plant.status_every)
        .flat_map(|_| plant.tick().iter().copied().collect::<Vec<_>>())
        .find(|f| f.id == ids.plant_status)
        .expect("a status frame within one interval");
    assert_eq!(plant.counters().rejected_length, 70_000);
    assert_eq!(
        decode(signal::STATUS_REJECTED_COMMANDS, &status.data),
        (70_000 % 65_536) as f64
    );
}
