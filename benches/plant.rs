//! Plant step cost (N = 1 and N = 8 rail modes), the plant tick without and with active
//! faults, and sweep throughput.

use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

use collector_hil::config::Config;
use collector_hil::hil::fault::{FaultTimeline, TimedFault};
use collector_hil::hil::plant::{Plant, SpeedSource};
use collector_hil::model::{Model, StepInputs};
use collector_hil::offline::sweep::sweep;
use collector_hil::units::MPH;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};

fn preset(overrides: &[&str]) -> Config {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("hil-config/tacrv-1972.toml");
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Config::load_with_overrides(&path, &o).expect("preset loads")
}

fn plant_step(c: &mut Criterion) {
    let mut g = c.benchmark_group("plant_step");
    let inputs = StepInputs::passive(300.0 * MPH);
    let one = preset(&[]);
    let mut m1 = Model::<1>::new(one.model.clone(), one.integration);
    g.bench_function("modes_1", |b| b.iter(|| m1.step(black_box(&inputs))));
    let eight = preset(&["rails.modes=8"]);
    let mut m8 = Model::<8>::new(eight.model.clone(), eight.integration);
    g.bench_function("modes_8", |b| b.iter(|| m8.step(black_box(&inputs))));
    g.finish();
}

/// A plant of the closed-loop demo (1 kHz, 10 RK4 substeps of 0.1 ms, 1 rail mode) at a
/// constant 52.5 mph, with these faults (the `--fault` text form) from tick 0.
fn demo_plant(faults: &[&str]) -> Plant<1> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("hil-config/closed-loop-demo.toml");
    let mut cfg = Config::load(&path).expect("demo config loads");
    cfg.hil.plant.speed = SpeedSource::Constant(52.5 * MPH);
    let mut p = Plant::<1>::new(
        cfg.model.clone(),
        cfg.hil.integration,
        cfg.hil.plant.clone(),
    );
    let entries = faults
        .iter()
        .map(|f| TimedFault::parse(f).expect("fault parses"))
        .collect();
    let timeline = FaultTimeline::new(entries, cfg.hil.plant.rate_hz).expect("timeline");
    p.set_faults(timeline).expect("faults fit the plant");
    p
}

/// Ticks a fresh plant runs before it is replaced: the collector (52.5 mph, 150 in spans)
/// stays in the first span for 162 ticks, so a defect there is under the brushes on every
/// timed tick and no support crossing falls into the timing.
const TICKS_PER_PLANT: u64 = 150;

/// `Plant::tick` (the whole tick the loop times as compute, bus aside) without and with
/// active faults: noise on a signal, a rail defect under the brushes, both.
fn plant_tick_with_faults(c: &mut Criterion) {
    const NOISE: &str = "noise signal=PlantMotion.CollectorVel sigma=5 seed=1";
    const DEFECT: &str = "rail-defect span=0 position=1.9m shape=kink height=3mm";
    let cases: [(&str, &[&str]); 4] = [
        ("no_fault", &[]),
        ("noise", &[NOISE]),
        ("rail_defect", &[DEFECT]),
        ("noise_and_rail_defect", &[NOISE, DEFECT]),
    ];
    let mut g = c.benchmark_group("plant_tick_with_faults");
    for (name, faults) in cases {
        // Each fault is active on the timed ticks (checked once, not timed).
        let mut probe = demo_plant(faults);
        probe.tick();
        assert_eq!(
            probe.faults().active_slots().count_ones() as usize,
            faults.len(),
            "{name}"
        );
        g.bench_function(name, |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                let mut done = 0;
                while done < iters {
                    let mut p = demo_plant(faults);
                    let n = (iters - done).min(TICKS_PER_PLANT);
                    let t = Instant::now();
                    for _ in 0..n {
                        black_box(p.tick());
                    }
                    total += t.elapsed();
                    done += n;
                }
                total
            })
        });
    }
    g.finish();
}

fn sweep_throughput(c: &mut Criterion) {
    let cfg = preset(&[]);
    let speeds: Vec<f64> = (0..16).map(|k| (5.0 + 18.5 * k as f64) * MPH).collect();
    let duration = 0.5;
    let steps = speeds.len() as u64 * (duration / cfg.integration.dt).round() as u64;
    let mut g = c.benchmark_group("sweep");
    g.throughput(Throughput::Elements(steps));
    g.sample_size(10);
    g.bench_function("16_speeds_0.5s", |b| {
        b.iter(|| {
            sweep(
                &cfg.model,
                cfg.integration,
                black_box(&speeds),
                duration,
                0.1,
                &|| {},
            )
        })
    });
    g.finish();
}

criterion_group!(
    benches,
    plant_step,
    plant_tick_with_faults,
    sweep_throughput
);
criterion_main!(benches);
