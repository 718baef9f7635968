//! The plant the fault benches tick (shared by `plant.rs` and `fault_tick.rs`).

use std::path::Path;

use collector_hil::config::Config;
use collector_hil::hil::fault::{FaultTimeline, TimedFault};
use collector_hil::hil::rt::plant::{Plant, SpeedSource};
use collector_hil::units::MPH;

/// Noise on a signal the controller reads.
pub const NOISE: &str = "noise signal=PlantMotion.CollectorVel sigma=5 seed=1";
/// A kink in both rails over the whole first span (under the brushes on every tick of it).
pub const DEFECT: &str = "rail-defect span=0 position=1.9m shape=kink height=3mm";

/// The cases, by name: no fault, noise, rail defect, both.
pub const CASES: [(&str, &[&str]); 4] = [
    ("no_fault", &[]),
    ("noise", &[NOISE]),
    ("rail_defect", &[DEFECT]),
    ("noise_and_rail_defect", &[NOISE, DEFECT]),
];

/// Ticks a fresh plant runs before it is replaced: the collector (52.5 mph, 150 in spans)
/// stays in the first span for 162 ticks, so a defect there is under the brushes on every
/// timed tick and no support crossing falls into the timing.
pub const TICKS_PER_PLANT: u64 = 150;

/// A maker of plants of the closed-loop demo (1 kHz, 10 RK4 substeps of 0.1 ms, 1 rail
/// mode) at a constant 52.5 mph, with these faults (the `--fault` text form) from tick 0.
/// The config is read and the faults parsed once; each call builds a fresh plant at tick 0.
pub fn demo_plant(faults: &[&str]) -> impl Fn() -> Plant {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../hil-config/closed-loop-demo.toml");
    let mut cfg = Config::load(&path).expect("demo config loads");
    cfg.hil.plant.speed = SpeedSource::Constant(52.5 * MPH);
    let entries = faults
        .iter()
        .map(|f| TimedFault::parse(f).expect("fault parses"))
        .collect();
    let timeline = FaultTimeline::new(entries, cfg.hil.plant.rate_hz).expect("timeline");
    move || {
        let mut p = Plant::new(
            cfg.model.clone(),
            cfg.hil.integration,
            cfg.hil.plant.clone(),
        );
        p.set_faults(timeline.clone())
            .expect("faults fit the plant");
        p
    }
}

/// Check once (untimed) that each of `faults` is active after the first tick.
pub fn check_active(name: &str, faults: &[&str]) {
    let mut probe = demo_plant(faults)();
    probe.tick();
    assert_eq!(
        probe.faults().active_slots().count_ones() as usize,
        faults.len(),
        "{name}"
    );
}
