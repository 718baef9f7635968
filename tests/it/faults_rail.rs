//! Rail faults and replays of fault timelines: a rail defect and sag change the spans where
//! they are only; the same timeline twice gives byte-identical frames; live start and stop
//! between ticks.

use collector_hil::can::PLANT_MOTION;
use collector_hil::hil::fault::{FaultSpec, TimedFault};
use collector_hil::hil::rt::plant::Plant;

use super::faults::*;

#[test]
fn rail_defect_changes_the_brush_force_where_it_is_and_nowhere_else() {
    let cfg = cfg();
    let span = cfg.model.span;
    let speed = 52.5 * collector_hil::units::MPH;
    let tick_of = |x: f64| (x / (speed * 1e-3)) as usize; // the tick during which the collector passes x
    let ticks = tick_of(2.5 * span) as u64;
    let clean = run(&cfg, &[], ticks, false);
    // A 2 mm step down at mid-span of span 1, upper rail only.
    let r = run(
        &cfg,
        &[&format!(
            "rail-defect span=1 position={:?}m shape=step height=0.002m rail=upper",
            span / 2.0
        )],
        ticks,
        false,
    );
    let reach = tick_of(1.5 * span);
    assert_eq!(
        r.pressure[..reach - 1],
        clean.pressure[..reach - 1],
        "before the step"
    );
    let k1 = cfg.model.brushes[0].spring_rate;
    let d = r.pressure[reach + 1][0] - clean.pressure[reach + 1][0];
    let lower = r.pressure[reach + 1][1] - clean.pressure[reach + 1][1];
    println!(
        "upper brush force change just after a 2 mm step: {d:.2} N (K·h = {:.2} N); lower {lower:.3} N",
        k1 * 0.002
    );
    // The upper rail drops 2 mm onto its brush: the pressure rises by ≈ K·h.
    assert!((d.abs() - k1 * 0.002).abs() < 0.1 * k1 * 0.002, "{d} N");
    assert!(
        lower.abs() < 0.1 * d.abs(),
        "the lower rail has no defect: {lower} N"
    );
    // The collector keeps ringing after the step, into the next span.
    let after = tick_of(2.0 * span) + 2;
    assert!(
        r.pressure[after..]
            .iter()
            .zip(&clean.pressure[after..])
            .any(|(a, b)| (a[0] - b[0]).abs() > 1.0),
        "the step excited the collector"
    );
}

#[test]
fn rail_sag_and_support_stiffness_change_the_spans_in_range() {
    let cfg = cfg();
    let span = cfg.model.span;
    let speed = 52.5 * collector_hil::units::MPH;
    let tick_of = |x: f64| (x / (speed * 1e-3)) as usize;
    let ticks = tick_of(3.5 * span) as u64;
    let clean = run(&cfg, &[], ticks, false);
    let sag = run(
        &cfg,
        &["rail-sag from_span=1 to_span=1 factor=0"],
        ticks,
        false,
    );
    let stiff = run(
        &cfg,
        &["support-stiffness from_span=1 to_span=1 factor=4"],
        ticks,
        false,
    );
    // Span 0 untouched, bit for bit.
    let first = tick_of(span);
    assert_eq!(sag.pressure[..first], clean.pressure[..first]);
    assert_eq!(stiff.pressure[..first], clean.pressure[..first]);
    // Just after entering span 1: no sag; a 4× stiffer span sags a quarter.
    let m = first + 1;
    let nominal = clean.rail_midspan[m][0];
    println!(
        "rail midspan just after entering span 1: nominal {:.4} mm, sag×0 {:.4} mm, stiffness×4 {:.4} mm",
        nominal * 1e3,
        sag.rail_midspan[m][0] * 1e3,
        stiff.rail_midspan[m][0] * 1e3
    );
    assert!(nominal > 0.0);
    assert!(sag.rail_midspan[m][0].abs() < 0.05 * nominal);
    assert!((stiff.rail_midspan[m][0] / nominal - 0.25).abs() < 0.05);
    // Span 2 starts again from the nominal sag.
    let m2 = tick_of(2.0 * span) + 1;
    for r in [&sag, &stiff] {
        assert!((r.rail_midspan[m2][0] / clean.rail_midspan[m2][0] - 1.0).abs() < 0.05);
    }
}

#[test]
fn the_same_timeline_twice_gives_byte_identical_frames() {
    let cfg = cfg();
    let faults = [
        "noise signal=CollectorVel sigma=20 seed=11 at_tick=100 for_ticks=400",
        "delay message=PlantRails ticks=3 at_tick=150 for_ticks=100",
        "drop every=5 at_tick=300 for_ticks=50",
        "actuator-stuck at_tick=600 for_ticks=50",
        "rail-defect span=0 position=3m shape=kink height=0.001m",
    ];
    let bytes = |r: &Run| -> Vec<u8> {
        r.seen
            .iter()
            .flat_map(|(t, f)| {
                let mut b = t.to_le_bytes().to_vec();
                b.extend(f.id.to_le_bytes());
                b.extend(f.data);
                b
            })
            .collect()
    };
    let a = run(&cfg, &faults, 1000, true);
    let b = run(&cfg, &faults, 1000, true);
    assert!(a.seen.len() > 2000);
    assert!(bytes(&a) == bytes(&b), "two runs of one timeline differ");
    let reseeded = faults.map(|f| f.replace("seed=11", "seed=12"));
    let c = run(&cfg, &reseeded.each_ref().map(|s| s.as_str()), 1000, true);
    assert!(bytes(&a) != bytes(&c), "the seed changes the noise");
    // The text form round-trips, so a manifest carrying it replays the same timeline.
    let again: Vec<String> = timeline(&cfg, &faults)
        .entries()
        .iter()
        .map(|e| e.to_string())
        .collect();
    let again: Vec<&str> = again.iter().map(|s| s.as_str()).collect();
    let d = run(&cfg, &again, 1000, true);
    assert!(
        bytes(&a) == bytes(&d),
        "the written-back timeline replays differently"
    );
}

#[test]
fn live_start_and_stop_between_ticks() {
    let cfg = cfg();
    let h = &cfg.hil;
    let mut plant = Plant::new(cfg.model.clone(), h.integration, h.plant.clone());
    let spec = TimedFault::parse("offset signal=CollectorDisp value=10")
        .unwrap()
        .spec;
    let motion = h.plant.ids.plant_motion;
    let disp = |p: &mut Plant| {
        let frames = p.tick();
        let f = *frames.iter().find(|f| f.id == motion).unwrap();
        (
            signal(&f, &PLANT_MOTION, "CollectorDisp"),
            p.outputs().collector_disp * 1e3,
        )
    };
    for _ in 0..10 {
        disp(&mut plant);
    }
    let slot = plant.start_fault(spec, None).unwrap();
    assert!(matches!(
        plant.faults().slot(slot),
        Some((FaultSpec::Offset { .. }, 10, None))
    ));
    for _ in 0..10 {
        let (seen, truth) = disp(&mut plant);
        assert!((seen - truth - 10.0).abs() <= 0.0051, "{seen} vs {truth}");
    }
    assert_ne!(plant.faults().active_slots(), 0);
    assert!(plant.stop_fault(slot));
    let (seen, truth) = disp(&mut plant);
    assert!(
        (seen - truth).abs() <= 0.0026,
        "back to normal: {seen} vs {truth}"
    );
    assert_eq!(plant.faults().active_slots(), 0);
    assert_eq!(
        plant.faults().slot(slot),
        None,
        "a live slot is freed when it ends"
    );
    // The second delay is refused while one runs.
    let delay = TimedFault::parse("delay ticks=2").unwrap().spec;
    assert!(plant.start_fault(delay, Some(5)).is_ok());
    assert!(plant.start_fault(delay, Some(5)).is_err());
}
