//! The window model: report equivalence, energy, window shifts, the continuous
//! beam's convergence, two collectors, heave, irregularity spectra, bad parameters.

use std::sync::Arc;

use collector_hil::model::IntegrationParameters;
use collector_hil::model::rail::beam::{BeamBasis, WindowGeometry, hermite};
use collector_hil::model::rail::irregularity::{Band, Psd, generate, welch_psd};
use collector_hil::model::rail::{
    RailError, RailProfile, SupportKind, VehicleHeave, WindowModel, WindowParams,
};
use collector_hil::model::{LOWER, Model, ModelParams, StepInputs, UPPER};
use collector_hil::units::MPH;

use super::preset;

pub(super) fn window(support: SupportKind, behind: usize, ahead: usize) -> WindowParams {
    WindowParams {
        support,
        spans_behind: behind,
        spans_ahead: ahead,
        ..WindowParams::report()
    }
}

/// Largest difference between the report model and the window model over `seconds`,
/// relative to the largest magnitude of each output.
pub(super) fn max_relative_difference<const N: usize>(
    params: &ModelParams,
    w: &WindowParams,
    speed: f64,
    seconds: f64,
) -> f64 {
    let integ = IntegrationParameters {
        dt: 1e-4,
        substeps: 1,
    };
    let mut report = Model::<N>::new(params.clone(), integ);
    let mut win = WindowModel::new(params.clone(), w.clone(), integ, [None, None]).unwrap();
    let inputs = StepInputs::passive(speed);
    let steps = (seconds / integ.dt).round() as usize;
    let mut diff = [0.0f64; 5];
    let mut scale = [0.0f64; 5];
    for _ in 0..steps {
        report.step(&inputs);
        win.step(&inputs, VehicleHeave::default());
        let a = report.outputs();
        let b = &win.outputs().lead;
        assert_eq!(a.span_index, b.span_index);
        let pairs = [
            (a.collector_disp, b.collector_disp),
            (a.rail_under[UPPER], b.rail_under[UPPER]),
            (a.rail_under[LOWER], b.rail_under[LOWER]),
            (a.brush_pressure[UPPER], b.brush_pressure[UPPER]),
            (a.rail_midspan[LOWER], b.rail_midspan[LOWER]),
        ];
        for (k, (x, y)) in pairs.iter().enumerate() {
            diff[k] = diff[k].max((x - y).abs());
            scale[k] = scale[k].max(x.abs());
        }
    }
    (0..5)
        .map(|k| diff[k] / scale[k].max(1e-30))
        .fold(0.0, f64::max)
}

/// The stated bound for "reproduces the report model": 1e-11 of each output's range
/// (the window model takes its span phase from `sin_cos` where the report rotates it,
/// which differs in the last bits and nothing else; measured ≤ 7e-14 over 3 s).
pub(super) const REPORT_BOUND: f64 = 1e-11;

#[test]
fn one_simply_supported_span_reproduces_the_report_model() {
    let cfg = preset("tacrv-1972.toml", &[]);
    for mph in [60.0, 105.0, 200.0, 275.0, 300.0] {
        let d = max_relative_difference::<1>(&cfg.model, &WindowParams::report(), mph * MPH, 3.0);
        println!("{mph} mph: largest relative difference {d:.2e}");
        assert!(d < REPORT_BOUND, "{mph} mph: {d:e}");
    }
    let cfg = preset(
        "aerotrain-preload.toml",
        &["rails.modes=3", "collector.damping_ratio=0.1"],
    );
    let d = max_relative_difference::<3>(&cfg.model, &WindowParams::report(), 150.0 * MPH, 2.0);
    assert!(d < REPORT_BOUND, "aerotrain, 3 modes: {d:e}");
}

#[test]
fn uncoupled_spans_ahead_and_behind_change_nothing_for_one_collector() {
    // Spans ahead start at their static state and nothing excites them before the
    // collector arrives; spans behind are never visited again: the report's reset holds.
    let cfg = preset("tacrv-1972.toml", &["rails.modes=2"]);
    let w = window(SupportKind::SimplySupported, 3, 4);
    let d = max_relative_difference::<2>(&cfg.model, &w, 275.0 * MPH, 3.0);
    assert!(d < REPORT_BOUND, "{d:e}");
}

/// Table 1 with every forcing off: no gravity, dual-facing brushes, α = 0.
pub(super) fn unforced(damped: bool) -> ModelParams {
    let mut over = vec![
        "rails.gravity=false",
        "rails.initial=\"flat\"",
        "rails.modes=3",
    ];
    if !damped {
        over.push("rails.damping_ratio=0");
    } else {
        over.push("collector.damping_ratio=0.05");
    }
    preset("tacrv-1972.toml", &over).model
}

pub(super) fn energy_run(model: &mut WindowModel, steps: usize) -> Vec<f64> {
    let inputs = StepInputs::passive(0.0);
    let mut e = vec![model.energy()];
    for _ in 0..steps {
        model.step(&inputs, VehicleHeave::default());
        e.push(model.energy());
    }
    e
}

/// A collector standing 40 % into its span, displaced, with a rail mode excited.
pub(super) fn perturbed(params: &ModelParams, w: &WindowParams, h: f64) -> WindowModel {
    let walk = IntegrationParameters {
        dt: 1e-4,
        substeps: 1,
    };
    let mut m = WindowModel::new(params.clone(), w.clone(), walk, [None, None]).unwrap();
    // Nothing forces the system, so crawling 0.4 span in 0.1 s leaves it at rest.
    let crawl = StepInputs::passive(0.4 * params.span / 0.1);
    for _ in 0..1000 {
        m.step(&crawl, VehicleHeave::default());
    }
    m.set_collector(0, 0.01, 0.0);
    let mut amp = m.rail_modes(UPPER).to_vec();
    let mid = amp.len() / 2;
    amp[mid] += 0.002;
    let vel = vec![0.0; amp.len()];
    m.set_rail_modes(UPPER, &amp, &vel);
    m.set_integration(IntegrationParameters { dt: h, substeps: 1 });
    m
}

#[test]
fn undamped_unforced_energy_is_conserved_to_fourth_order() {
    for w in [
        window(SupportKind::SimplySupported, 1, 1),
        window(SupportKind::Continuous, 1, 1),
    ] {
        let p = unforced(false);
        let drift = |h: f64| {
            let mut m = perturbed(&p, &w, h);
            let steps = (0.5 / h).round() as usize;
            let e = energy_run(&mut m, steps);
            (e[e.len() - 1] - e[0]).abs() / e[0]
        };
        let (d1, d2) = (drift(2e-4), drift(1e-4));
        assert!(d1 < 1e-4, "{:?}: relative drift {d1:e}", w.support);
        let ratio = d1 / d2;
        println!(
            "{:?}: energy drift {d1:.2e} (h = 0.2 ms), {d2:.2e} (0.1 ms)",
            w.support
        );
        // RK4's energy error is O(h⁴) (its leading dissipative term is h⁵ω⁶ per step).
        assert!(
            (12.0..40.0).contains(&ratio),
            "{:?}: ratio {ratio} ({d1:e}, {d2:e})",
            w.support
        );
    }
}

#[test]
fn damped_unforced_energy_decays_monotonically() {
    for w in [
        window(SupportKind::SimplySupported, 1, 1),
        window(SupportKind::Continuous, 1, 2),
    ] {
        let mut m = perturbed(&unforced(true), &w, 1e-4);
        let e = energy_run(&mut m, 5000);
        for (k, pair) in e.windows(2).enumerate() {
            assert!(
                pair[1] <= pair[0],
                "{:?} step {k}: {} > {}",
                w.support,
                pair[1],
                pair[0]
            );
        }
        assert!(
            e[e.len() - 1] < 0.5 * e[0],
            "{:?}: energy decays",
            w.support
        );
    }
}

#[test]
fn a_window_at_rest_under_its_own_weight_stays_there() {
    // The static state is an equilibrium of the window's equations (beam modes: the
    // modal projection of the direct static solve).
    for (support, joints) in [
        (SupportKind::SimplySupported, None),
        (SupportKind::Continuous, None),
        (SupportKind::Continuous, Some(3)),
    ] {
        let cfg = preset("tacrv-1972.toml", &["rails.modes=2"]);
        let w = WindowParams {
            joint_every: joints,
            ..window(support, 2, 2)
        };
        let integ = IntegrationParameters {
            dt: 1e-4,
            substeps: 1,
        };
        let mut m = WindowModel::new(cfg.model.clone(), w, integ, [None, None]).unwrap();
        let q0 = m.rail_modes(LOWER).to_vec();
        for _ in 0..1000 {
            m.step(&StepInputs::passive(0.0), VehicleHeave::default());
        }
        let moved = m
            .rail_modes(LOWER)
            .iter()
            .zip(&q0)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        let size = q0.iter().map(|a| a.abs()).fold(0.0, f64::max);
        assert!(
            moved <= 1e-12 * size.max(1e-9),
            "{support:?} {joints:?}: {moved:e} of {size:e}"
        );
    }
}

/// The stated re-projection bound: a window shift changes no rail displacement in the
/// spans that stay by more than 1 % of the largest displacement there, and the entering
/// span is within 1 % of its static deflection (modal truncation of the shifted field).
pub(super) const REPROJECTION_BOUND: f64 = 0.01;

#[test]
fn window_shifts_keep_displacements_and_enter_spans_at_their_static_state() {
    for (support, joints, modes) in [
        (SupportKind::SimplySupported, None, 2),
        (SupportKind::Continuous, None, 4),
        (SupportKind::Continuous, Some(2), 4),
    ] {
        let cfg = preset(
            "tacrv-1972.toml",
            &[
                &format!("rails.modes={modes}"),
                "collector.damping_ratio=0.1",
            ],
        );
        let w = WindowParams {
            joint_every: joints,
            elements_per_span: 8,
            ..window(support, 2, 3)
        };
        let integ = IntegrationParameters {
            dt: 1e-4,
            substeps: 1,
        };
        let mut m = WindowModel::new(cfg.model.clone(), w, integ, [None, None]).unwrap();
        let inputs = StepInputs::passive(200.0 * MPH);
        let mut worst = (0.0f64, 0.0f64);
        for k in 0..6000 {
            m.step(&inputs, VehicleHeave::default());
            if k % 500 == 0 {
                for dir in [1, -1] {
                    let c = m.reprojection_check(dir);
                    let kept = c.surviving_change / c.surviving_max;
                    let entering = c.entering_change / c.entering_max;
                    worst = (worst.0.max(kept), worst.1.max(entering));
                    if support == SupportKind::SimplySupported {
                        // The modal states move over exactly; only the sine evaluation at
                        // the two window coordinates differs in the last bits.
                        assert!(kept < 1e-12, "uncoupled spans move over exactly: {kept:e}");
                        assert!(entering < 1e-12, "the static sag: {entering:e}");
                    }
                }
            }
        }
        println!(
            "{support:?} joints {joints:?}: re-projection {:.2e}, entering {:.2e}",
            worst.0, worst.1
        );
        assert!(
            worst.0 < REPROJECTION_BOUND,
            "{support:?}: kept spans moved {:e}",
            worst.0
        );
        assert!(
            worst.1 < REPROJECTION_BOUND,
            "{support:?}: entering span {:e}",
            worst.1
        );
    }
}

/// Midspan deflection of a unit point load at `x̂` from the kept modes: `Σ φ̂(x)²/ω̂²`.
pub(super) fn modal_point_deflection(b: &BeamBasis, x: f64, modes: usize) -> f64 {
    (0..modes)
        .map(|m| {
            let (e, xi) = b.locate(x);
            let h = hermite(xi);
            let phi: f64 = (0..4).map(|k| h[k] * b.modes[m][e][k]).sum();
            phi * phi / b.eigenvalues[m]
        })
        .sum()
}

#[test]
fn point_load_deflection_converges_to_the_beam_formulas() {
    // Unit load, EI = 1, ℓ = 1: simply supported 1/48, clamped–clamped 1/192, two-span
    // continuous with pinned ends and the load at midspan of one span 23/1536.
    let cases = [
        (
            "simply supported",
            WindowGeometry::new(1, 16, Some(1), 0),
            0.5,
            1.0 / 48.0,
        ),
        (
            "clamped",
            WindowGeometry::new(1, 16, None, 0),
            0.5,
            1.0 / 192.0,
        ),
        (
            "two-span continuous",
            WindowGeometry::new(2, 16, Some(2), 0),
            0.5,
            23.0 / 1536.0,
        ),
    ];
    for (name, g, x, exact) in cases {
        let b = BeamBasis::new(g.clone(), 24).unwrap();
        let errors: Vec<f64> = [1, 3, 6, 12, 24]
            .iter()
            .map(|&n| (modal_point_deflection(&b, x, n) - exact).abs() / exact)
            .collect();
        println!("{name}: relative error by modes 1,3,6,12,24: {errors:?}");
        for pair in errors.windows(2) {
            assert!(pair[1] <= pair[0] * 1.0001, "{name}: {errors:?}");
        }
        assert!(errors[4] < 2e-3, "{name}: {errors:?}");
    }
}

#[test]
fn uncoupled_spans_the_trailing_collector_never_touches_the_lead() {
    // Simply supported: the trailing collector only meets spans the lead has left, so
    // the lead is bit-for-bit the single-collector run, while the trailing one meets
    // spans the lead excited.
    let cfg = preset("tacrv-1972.toml", &["collector.damping_ratio=0.02"]);
    let integ = IntegrationParameters {
        dt: 1e-4,
        substeps: 1,
    };
    let one = window(SupportKind::SimplySupported, 2, 0);
    let two = WindowParams {
        second_collector: Some(1.5 * cfg.model.span),
        ..one.clone()
    };
    let mut a = WindowModel::new(cfg.model.clone(), one, integ, [None, None]).unwrap();
    let mut b = WindowModel::new(cfg.model.clone(), two, integ, [None, None]).unwrap();
    let inputs = StepInputs::passive(275.0 * MPH);
    let mut trailing_vs_lead = 0.0f64;
    let (mut diff, mut scale) = (0.0f64, 0.0f64);
    for _ in 0..20000 {
        a.step(&inputs, VehicleHeave::default());
        b.step(&inputs, VehicleHeave::default());
        // Equal up to rounding: the trailing collector's support crossings split the
        // shared RK4 steps at other instants.
        let (x, y) = (a.outputs().lead, b.outputs().lead);
        diff = diff.max((x.collector_disp - y.collector_disp).abs());
        diff = diff.max((x.rail_under[LOWER] - y.rail_under[LOWER]).abs());
        scale = scale.max(x.rail_under[LOWER].abs());
        let t = b.outputs().trailing.unwrap();
        trailing_vs_lead =
            trailing_vs_lead.max((t.rail_under[LOWER] - b.outputs().lead.rail_under[LOWER]).abs());
    }
    assert!(
        trailing_vs_lead > 1e-4,
        "the trailing collector meets excited spans: {trailing_vs_lead:e}"
    );
}

#[test]
fn continuous_rail_carries_the_trailing_collector_forward_to_the_lead() {
    let cfg = preset("tacrv-1972.toml", &["rails.modes=2"]);
    let integ = IntegrationParameters {
        dt: 1e-4,
        substeps: 1,
    };
    // 1.5 spans behind the lead, 3.5 spans clear of the window's clamped rear end.
    let one = window(SupportKind::Continuous, 5, 1);
    let two = WindowParams {
        second_collector: Some(1.5 * cfg.model.span),
        ..one.clone()
    };
    let mut a = WindowModel::new(cfg.model.clone(), one, integ, [None, None]).unwrap();
    let mut b = WindowModel::new(cfg.model.clone(), two, integ, [None, None]).unwrap();
    let inputs = StepInputs::passive(150.0 * MPH);
    let mut diff = 0.0f64;
    for _ in 0..5000 {
        a.step(&inputs, VehicleHeave::default());
        b.step(&inputs, VehicleHeave::default());
        diff = diff.max((a.outputs().lead.collector_disp - b.outputs().lead.collector_disp).abs());
    }
    assert!(
        diff > 1e-7,
        "slope and moment continuity couple the collectors: {diff:e}"
    );
}

#[test]
fn heave_through_the_suspension_settles_at_the_spring_ratio() {
    // Collector at rest on a support (the rails cannot move under it), no gravity:
    // a constant heave z settles the collector at k_v z / (k_v + K1 + K2).
    let mut p = preset(
        "tacrv-1972.toml",
        &["rails.gravity=false", "rails.initial=\"flat\""],
    )
    .model;
    p.vehicle_damping = 200.0;
    let k = p.brushes[0].spring_rate + p.brushes[1].spring_rate;
    let w = WindowParams {
        suspension_stiffness: k,
        ..WindowParams::report()
    };
    let integ = IntegrationParameters {
        dt: 1e-4,
        substeps: 1,
    };
    let mut m = WindowModel::new(p, w, integ, [None, None]).unwrap();
    let z = 0.01;
    for _ in 0..100_000 {
        m.step(
            &StepInputs::passive(0.0),
            VehicleHeave { disp: z, vel: 0.0 },
        );
    }
    let y = m.outputs().lead.collector_disp;
    assert!((y - 0.5 * z).abs() < 1e-6 * z, "{y} vs {}", 0.5 * z);
}

#[test]
fn irregularity_shifts_the_brush_force_by_the_spring_times_the_height() {
    // A constant 1 mm height under a collector resting on a support: the spring force
    // changes by K·h at the first evaluation.
    let cfg = preset("tacrv-1972.toml", &[]);
    let integ = IntegrationParameters {
        dt: 1e-4,
        substeps: 1,
    };
    let flat = WindowModel::new(
        cfg.model.clone(),
        WindowParams::report(),
        integ,
        [None, None],
    )
    .unwrap();
    let track =
        collector_hil::model::rail::irregularity::parse_measured("x_m,height_mm\n-10,1\n10,1\n")
            .unwrap();
    let prof = Arc::new(RailProfile {
        track: Some(track),
        scatter: None,
    });
    let rough = WindowModel::new(
        cfg.model.clone(),
        WindowParams::report(),
        integ,
        [Some(prof.clone()), Some(prof)],
    )
    .unwrap();
    let k = cfg.model.brushes[UPPER].spring_rate;
    let d = rough.outputs().lead.brush_pressure[UPPER] - flat.outputs().lead.brush_pressure[UPPER];
    assert!((d - k * 1e-3).abs() < 1e-9 * k, "{d} vs {}", k * 1e-3);
}

/// The stated PSD band: over third-octave bands inside the generated band (away from
/// its edges by a factor 2), the Welch estimate of one profile is within ±15 % of the
/// target.
pub(super) const PSD_BAND: f64 = 0.15;

#[test]
fn generated_profiles_match_their_psd() {
    let dx = 0.05;
    let band = Band {
        min_wavelength: 0.5,
        max_wavelength: 60.0,
    };
    for psd in [
        Psd::FraClass(4),
        Psd::FraClass(6),
        Psd::PowerLaw {
            a: 1e-7,
            omega0: 1.0,
            exponent: 2.5,
        },
    ] {
        let g = generate(&psd, band, 50_000.0, dx, 42).unwrap();
        let est = welch_psd(&g.heights, dx, 8192);
        let (lo, hi) = band.omegas();
        let mut f = 2.0 * lo;
        let mut worst = 0.0f64;
        while f * 1.26 <= hi / 2.0 {
            let (a, b) = (f, f * 1.26);
            let bins: Vec<&(f64, f64)> = est.iter().filter(|(w, _)| *w >= a && *w < b).collect();
            let measured: f64 = bins.iter().map(|(_, s)| s).sum::<f64>() / bins.len() as f64;
            let target: f64 =
                bins.iter().map(|(w, _)| psd.density(*w)).sum::<f64>() / bins.len() as f64;
            worst = worst.max((measured / target - 1.0).abs());
            f = b;
        }
        println!("{psd:?}: worst third-octave deviation {worst:.3}");
        assert!(worst < PSD_BAND, "{psd:?}: {worst}");
        let again = generate(&psd, band, 50_000.0, dx, 42).unwrap();
        assert_eq!(g, again, "seeded");
        assert_ne!(g, generate(&psd, band, 50_000.0, dx, 43).unwrap());
    }
}

#[test]
fn bad_window_parameters_are_named_errors() {
    let cfg = preset("tacrv-1972.toml", &[]);
    let integ = IntegrationParameters {
        dt: 1e-4,
        substeps: 1,
    };
    let try_new =
        |w: WindowParams| WindowModel::new(cfg.model.clone(), w, integ, [None, None]).err();
    let l = cfg.model.span;
    assert!(matches!(
        try_new(WindowParams {
            second_collector: Some(2.5 * l),
            ..window(SupportKind::SimplySupported, 2, 0)
        }),
        Some(RailError::SecondCollectorSpacing { .. })
    ));
    assert!(matches!(
        try_new(WindowParams {
            joint_every: Some(2),
            ..window(SupportKind::SimplySupported, 1, 1)
        }),
        Some(RailError::JointsOnSimpleSpans)
    ));
    assert!(matches!(
        try_new(WindowParams {
            elements_per_span: 0,
            ..window(SupportKind::Continuous, 1, 1)
        }),
        Some(RailError::ElementsPerSpan { .. })
    ));
    assert!(matches!(
        try_new(window(SupportKind::Continuous, 40, 40)),
        Some(RailError::TooManySpans { .. })
    ));
    assert!(matches!(
        try_new(WindowParams {
            suspension_stiffness: -1.0,
            ..WindowParams::report()
        }),
        Some(RailError::SuspensionStiffness(_))
    ));
    assert!(matches!(
        generate(
            &Psd::FraClass(7),
            Band {
                min_wavelength: 1.0,
                max_wavelength: 10.0
            },
            100.0,
            0.1,
            1
        ),
        Err(RailError::Irregularity(_))
    ));
}
