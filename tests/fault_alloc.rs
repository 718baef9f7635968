//! The fault engine allocates and frees nothing in the tick: a counting global allocator
//! (this test binary only) watches ticks with every kind of fault active, and live
//! starts and stops between ticks.

use std::path::Path;

#[path = "support/counting_alloc.rs"]
mod counting_alloc;
use counting_alloc::watched;

#[test]
fn ticks_with_faults_and_live_start_stop_do_not_allocate() {
    counting_alloc::self_check();
    use collector_hil::can::damper_command;
    use collector_hil::config::Config;
    use collector_hil::hil::fault::{FaultTimeline, TimedFault};
    use collector_hil::hil::rt::plant::Plant;

    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    let cfg = Config::load(&root.join("hil-config/closed-loop-demo.toml")).unwrap();
    let h = &cfg.hil;
    let mut plant = Plant::new(cfg.model.clone(), h.integration, h.plant.clone());
    let timeline: Vec<TimedFault> = [
        "noise signal=CollectorVel sigma=20 seed=1 at_tick=0",
        "freeze signal=CollectorDisp at_tick=10 for_ticks=300",
        "offset signal=BrushForceUpper value=5 at_tick=0",
        "scale signal=CollectorAcc factor=2 at_tick=0",
        "speed-sensor mode=stuck at_tick=0",
        "drop message=PlantMotion every=3 at_tick=0",
        "delay message=PlantRails ticks=7 at_tick=0 for_ticks=500",
        "actuator-stuck at_tick=100 for_ticks=100",
        "actuator-passive at_tick=300 for_ticks=100",
        "silence at_tick=600 for_ticks=50",
        "rail-defect span=0 position=0.5m shape=kink height=0.002m",
        "rail-sag from_span=1 to_span=5 factor=1.5",
        "support-stiffness from_span=2 to_span=3 factor=0.8",
    ]
    .iter()
    .map(|t| TimedFault::parse(t).unwrap())
    .collect();
    plant
        .set_faults(FaultTimeline::new(timeline, h.plant.rate_hz).unwrap())
        .unwrap();
    let live = TimedFault::parse("drop message=PlantForces").unwrap().spec;
    let id = h.plant.ids.damper_command;
    let commands: Vec<_> = (0..2000u32)
        .map(|k| damper_command(id, 1, k as u8, 100.0, 0.0))
        .collect();
    let (sent, n) = watched(|| {
        let mut sent = 0usize;
        for (k, c) in commands.iter().enumerate() {
            plant.on_frame(c);
            if k == 700 {
                let slot = plant.start_fault(live, Some(100)).unwrap();
                assert_eq!(plant.faults().active_slots() & (1 << slot), 0);
            }
            if k == 750 {
                plant.stop_all_faults();
            }
            sent += plant.tick().iter().count();
        }
        sent
    });
    assert!(sent > 2000, "frames were sent ({sent})");
    assert!(
        plant.outputs().span_index >= 1,
        "the collector crossed a support"
    );
    assert_eq!(n, 0, "allocations in ticks with faults active");
}
