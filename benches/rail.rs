//! Window-model tick cost at 1 kHz (dt = 1 ms, 10 RK4 substeps of 0.1 ms): the report
//! model as a baseline, 8 simply supported spans × 8 modes, continuous rail over the
//! same 8 spans (64 window modes), and the continuous rail with a second collector and
//! a random irregularity. The "shift every tick" cases move the window on every tick
//! (a speed of one span per tick): the worst case for the re-projection.

use std::hint::black_box;
use std::path::Path;
use std::sync::Arc;

use collector_hil::config::Config;
use collector_hil::model::IntegrationParameters;
use collector_hil::model::rail::irregularity::{Band, Psd, Track, generate};
use collector_hil::model::rail::{
    RailProfile, SupportKind, VehicleHeave, WindowModel, WindowParams,
};
use collector_hil::model::{Model, StepInputs};
use collector_hil::units::MPH;
use criterion::{Criterion, criterion_group, criterion_main};

fn preset(overrides: &[&str]) -> Config {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("../hil-config/tacrv-1972.toml");
    let o: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    Config::load_with_overrides(&path, &o).expect("preset loads")
}

const TICK: IntegrationParameters = IntegrationParameters {
    dt: 1e-3,
    substeps: 10,
};

fn eight_spans(support: SupportKind) -> WindowParams {
    WindowParams {
        support,
        spans_behind: 3,
        spans_ahead: 4,
        elements_per_span: 16,
        ..WindowParams::report()
    }
}

fn tick(c: &mut Criterion) {
    let cfg = preset(&["rails.modes=8"]);
    let cruise = StepInputs::passive(300.0 * MPH);
    let every_tick = StepInputs::passive(cfg.model.span / TICK.dt);
    let heave = VehicleHeave::default();
    let mut g = c.benchmark_group("rail_tick_1khz");
    let mut report = Model::<8>::new(cfg.model.clone(), TICK);
    g.bench_function("report_1span_8modes", |b| {
        b.iter(|| report.step(black_box(&cruise)))
    });
    for (name, w, inputs) in [
        (
            "simple_8spans_8modes",
            eight_spans(SupportKind::SimplySupported),
            cruise,
        ),
        (
            "continuous_8spans_64modes",
            eight_spans(SupportKind::Continuous),
            cruise,
        ),
        (
            "simple_8spans_8modes_shift_every_tick",
            eight_spans(SupportKind::SimplySupported),
            every_tick,
        ),
        (
            "continuous_8spans_64modes_shift_every_tick",
            eight_spans(SupportKind::Continuous),
            every_tick,
        ),
    ] {
        let mut m = WindowModel::new(cfg.model.clone(), w, TICK, [None, None]).unwrap();
        g.bench_function(name, |b| b.iter(|| m.step(black_box(&inputs), heave)));
    }
    let band = Band {
        min_wavelength: 0.5,
        max_wavelength: 60.0,
    };
    let rough = |seed| {
        Some(Arc::new(RailProfile {
            track: Some(Track::Grid(
                generate(&Psd::FraClass(6), band, 4000.0, 0.05, seed).unwrap(),
            )),
            scatter: None,
        }))
    };
    let w = WindowParams {
        // One span behind the lead, 3 spans from the rear end (continuous rail's margin).
        spans_behind: 4,
        spans_ahead: 3,
        second_collector: Some(cfg.model.span),
        ..eight_spans(SupportKind::Continuous)
    };
    let mut m = WindowModel::new(cfg.model.clone(), w, TICK, [rough(1), rough(2)]).unwrap();
    g.bench_function("continuous_8spans_64modes_2collectors_rough", |b| {
        b.iter(|| m.step(black_box(&cruise), heave))
    });
    g.finish();
}

fn build(c: &mut Criterion) {
    let cfg = preset(&["rails.modes=8"]);
    let mut g = c.benchmark_group("rail_new");
    g.sample_size(10);
    g.bench_function("continuous_8spans_64modes", |b| {
        b.iter(|| {
            WindowModel::new(
                cfg.model.clone(),
                eight_spans(SupportKind::Continuous),
                TICK,
                [None, None],
            )
            .unwrap()
        })
    });
    g.finish();
}

/// One RK4 step of 0.1 ms (and the outputs after it) as the window grows: spans × modes
/// per span from 8 to 256 window modes per rail, simply supported and continuous
/// (8 elements per span), at 300 mph (a shift every ~280 steps, amortised in the figure).
fn scaling(c: &mut Criterion) {
    let step = IntegrationParameters {
        dt: 1e-4,
        substeps: 1,
    };
    let cruise = StepInputs::passive(300.0 * MPH);
    let heave = VehicleHeave::default();
    let mut g = c.benchmark_group("window_step_scaling");
    for (spans, modes) in [(8, 1), (8, 2), (32, 1), (8, 4), (8, 8), (16, 8), (32, 8)] {
        let cfg = preset(&[&format!("rails.modes={modes}")]);
        for (kind, support) in [
            ("simple", SupportKind::SimplySupported),
            ("continuous", SupportKind::Continuous),
        ] {
            let w = WindowParams {
                support,
                spans_behind: spans / 2 - 1,
                spans_ahead: spans / 2,
                elements_per_span: 8,
                ..WindowParams::report()
            };
            let mut m = WindowModel::new(cfg.model.clone(), w, step, [None, None]).unwrap();
            let name = format!("{kind}_{spans}x{modes}_{}modes", spans * modes);
            g.bench_function(name, |b| b.iter(|| m.step(black_box(&cruise), heave)));
        }
    }
    g.finish();
}

criterion_group!(benches, tick, build, scaling);
criterion_main!(benches);
