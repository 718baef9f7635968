//! The tick allocates nothing, in a run session with its record ring and consumer: a
//! counting global allocator (its own test binary, so no other test shares it) counts
//! allocator calls made on the session's loop thread between the end of tick 10 and the
//! end of the run.

use collector_hil::can::{Bus, InProcessBus, VEHICLE_MOTION, encode_message};
use collector_hil::config::Config;
use collector_hil::controller::SkyhookController;
use collector_hil::hil::ring::RecordSink;
use collector_hil::hil::rt::record::Record;
use collector_hil::hil::rt::{SimClock, TickHook, Timing};
use collector_hil::hil::session::Session;
use collector_hil::model::ContactModel;
use std::path::Path;
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

#[path = "support/counting_alloc.rs"]
mod counting_alloc;

/// The controller on the other end, stepped after each tick; it arms the counter after
/// tick 10 (the allocations of the loop's set-up are behind it). Its own work is
/// not counted: it disarms while it runs.
struct Bench {
    bus: InProcessBus,
    controller: SkyhookController,
    ids: collector_hil::can::Ids,
    /// Also send a `VehicleMotion` frame each tick (window model, heave from the bus).
    heave: bool,
    /// The last tick: the count is taken there, on the loop's thread.
    last: u64,
    /// Allocator calls counted on the loop thread.
    allocations: Option<u64>,
}

impl TickHook for Bench {
    fn after_tick(&mut self, tick: u64, _: &Timing) {
        counting_alloc::watch(false);
        while let Ok(Some(f)) = self.bus.try_recv() {
            self.controller.on_frame(&self.ids, &f);
        }
        self.bus.send(&self.controller.command(&self.ids)).unwrap();
        if self.heave {
            let z = 5.0 * (tick as f64 * 0.01).sin();
            let f = encode_message(&VEHICLE_MOTION, self.ids.vehicle_motion, &[z, 0.0, 0.0]).0;
            self.bus.send(&f).unwrap();
        }
        if tick == self.last {
            self.allocations = Some(counting_alloc::take_count());
        } else {
            counting_alloc::watch(tick >= 10);
        }
    }
}

struct Count(u64);
impl RecordSink for Count {
    fn record(&mut self, _: &Record) -> std::io::Result<()> {
        self.0 += 1;
        Ok(())
    }
}

#[test]
fn the_tick_allocates_nothing_with_the_recording_ring_attached() {
    ticks_allocate_nothing(&[]);
}

#[test]
fn the_tick_allocates_nothing_through_lift_offs_and_re_contacts() {
    // One-sided contact at the 52.5 mph resonance with the actuator held at zero force:
    // the brushes leave the rails and come back, so the located contact changes run.
    ticks_allocate_nothing(&["run.speed=\"52.5 mph\"", "hil.actuator.max_force=\"0 N\""]);
}

#[test]
fn the_window_models_tick_allocates_nothing() {
    // Continuous rail over 11 spans, a second collector (4 spans clear of the window's
    // rear end), a random irregularity, heave from the bus: everything the window model
    // does in a tick.
    ticks_allocate_nothing(&[
        // The window model has linear contact only; the preset's is one-sided.
        "collector.contact=linear",
        "rail_model.kind=\"window\"",
        "rail_model.support=\"continuous\"",
        "rail_model.spans_behind=6",
        "rail_model.spans_ahead=4",
        "rail_model.second_collector=\"7.62 m\"",
        "rail_model.suspension_stiffness=\"40 lbf/in\"",
        "rail_model.heave_from_bus=true",
        "rail_model.irregularity.psd=\"fra-5\"",
    ]);
}

fn ticks_allocate_nothing(overrides: &[&str]) {
    counting_alloc::self_check();
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("hil-config/closed-loop-demo.toml");
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let cfg = Config::load_with_overrides(&path, &o).unwrap_or_else(|e| panic!("{e}"));
    let h = &cfg.hil;
    let setup = cfg.setup();
    let ticks = 5000u64;
    let mut count = Count(0);
    let session = Session::new(&setup, Default::default(), Arc::new(AtomicBool::new(false)))
        .unwrap()
        .ring_capacity(1 << 16)
        .sink(&mut count);
    let heave = session.plant().reads_vehicle_motion();
    assert_eq!(
        heave,
        overrides.iter().any(|o| o.contains("heave_from_bus"))
    );
    let (mut plant_bus, bench_bus) = InProcessBus::pair(1 << 16);
    let mut bench = Bench {
        bus: bench_bus,
        controller: SkyhookController::new(2000.0, h.plant.actuator.max_force),
        ids: h.plant.ids,
        heave,
        last: ticks,
        allocations: None,
    };
    let out = session
        .run(
            &mut plant_bus,
            &mut SimClock::new(|_| 20_000),
            Some(ticks),
            &mut bench,
        )
        .unwrap();
    let timing = out.timing.unwrap();
    let allocations = bench.allocations.expect("the last tick was reached");
    let plant = out.plant;
    let dropped = out.dropped;
    assert!(out.sink_error.is_none());
    let records = count.0;
    // The ring did carry everything (so the pushes happened), and commands flowed.
    assert_eq!(dropped.total(), 0);
    assert_eq!(timing.telemetry_dropped, 0);
    assert!(plant.counters().commands_received >= ticks - 1);
    let c = plant.counters();
    assert_eq!(c.vehicle_motion, if heave { ticks - 1 } else { 0 }, "{c:?}");
    // PlantContact every tick with one-sided contact.
    let per_tick = if cfg.model.contact == ContactModel::Linear {
        3
    } else {
        4
    };
    assert_eq!(
        records,
        ticks + per_tick * ticks + ticks / 10 + c.commands_received + c.vehicle_motion
    );
    if overrides.iter().any(|o| o.contains("max_force")) {
        assert!(c.contact_lost_ticks > 100, "no contact lost: {c:?}");
    }
    assert_eq!(
        allocations,
        0,
        "{allocations} allocations on the loop thread in {} ticks",
        ticks - 10
    );
}
