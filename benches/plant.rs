//! Plant step cost (N = 1 and N = 8 rail modes), the plant tick without and with active
//! faults, and sweep throughput.

use std::hint::black_box;
use std::path::Path;
use std::time::{Duration, Instant};

use collector_hil::config::Config;

#[path = "common/demo_plant.rs"]
mod demo;
use collector_hil::model::{Model, StepInputs};
use collector_hil::offline::sweep::sweep;
use collector_hil::units::MPH;
use criterion::{Criterion, Throughput, criterion_group, criterion_main};
use demo::{CASES, TICKS_PER_PLANT, check_active, demo_plant};

fn preset(overrides: &[&str]) -> Config {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../hil-config/tacrv-1972.toml");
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

/// `Plant::tick` (the whole tick the loop times as compute, bus aside) without and with
/// active faults: noise on a signal, a rail defect under the brushes, both.
fn plant_tick_with_faults(c: &mut Criterion) {
    let mut g = c.benchmark_group("plant_tick_with_faults");
    for (name, faults) in CASES {
        // Each fault is active on the timed ticks (checked once, not timed).
        check_active(name, faults);
        let make = demo_plant(faults);
        g.bench_function(name, |b| {
            b.iter_custom(|iters| {
                let mut total = Duration::ZERO;
                let mut done = 0;
                while done < iters {
                    let mut p = make();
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
