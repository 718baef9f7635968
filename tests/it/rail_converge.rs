//! The window model's truncation (issue 18): the default continuous-rail window against
//! the long-beam reference (`benches/peers/long_beam.py`, its output committed as
//! `benches/peers/long_beam_reference.csv`), the second collector kept clear of the
//! window's rear end, and the convergence check of `compare-rails`.

use std::path::Path;

use collector_hil::model::rail::{
    CONTINUOUS_SPANS_AHEAD, CONTINUOUS_SPANS_BEHIND, CONVERGENCE_BOUND, REAR_MARGIN_SPANS,
    RailError, SupportKind, WindowModel, WindowParams,
};
use collector_hil::model::{IntegrationParameters, LOWER, ModelParams};
use collector_hil::offline::converge::{check_compare, longer_window};
use collector_hil::offline::rails::{RailCase, RailPoint, compare, run_point};
use collector_hil::units::MPH;

use super::preset;

/// One row of the reference: speed (m/s), run and statistics window (s), collector and
/// rail half peak-to-peak (m), lower brush σ (N).
struct Reference {
    speed: f64,
    duration: f64,
    window: f64,
    collector_osc: f64,
    rail_midspan_osc: f64,
    lower_std: f64,
}

fn reference() -> Vec<Reference> {
    let path = Path::new(env!("CARGO_MANIFEST_DIR")).join("benches/peers/long_beam_reference.csv");
    let text = std::fs::read_to_string(&path).unwrap();
    text.lines()
        .filter(|l| !l.starts_with('#') && !l.starts_with("speed"))
        .map(|l| {
            let v: Vec<f64> = l.split(',').map(|x| x.parse().unwrap()).collect();
            Reference {
                speed: v[0] * MPH,
                duration: v[1],
                window: v[2],
                collector_osc: v[3],
                rail_midspan_osc: v[4],
                lower_std: v[5],
            }
        })
        .collect()
}

/// The window the config gives continuous rail when it names no spans.
fn default_window() -> WindowParams {
    let cfg = preset(
        "tacrv-1972.toml",
        &[
            "rail_model.kind=\"window\"",
            "rail_model.support=\"continuous\"",
        ],
    );
    cfg.rail_model.unwrap().window
}

/// Relative difference from the reference of each output at each of `speeds_mph`:
/// `(mph, output, window model, reference, relative)`.
fn differences(
    model: &ModelParams,
    w: &WindowParams,
    speeds_mph: &[f64],
) -> Vec<(f64, &'static str, f64, f64, f64)> {
    let integ = preset("tacrv-1972.toml", &[]).integration;
    let case = RailCase {
        name: "continuous".into(),
        window: w.clone(),
    };
    let mut out = Vec::new();
    for r in reference() {
        if !speeds_mph.iter().any(|v| (v * MPH - r.speed).abs() < 1e-6) {
            continue;
        }
        let p: RailPoint = run_point(
            model,
            &case,
            integ,
            r.speed,
            r.duration,
            r.window,
            [None, None],
        )
        .unwrap();
        for (name, got, want) in [
            ("collector osc", p.collector_osc, r.collector_osc),
            ("rail midspan osc", p.rail_midspan_osc, r.rail_midspan_osc),
            ("lower brush σ", p.brush[LOWER].std_n, r.lower_std),
        ] {
            out.push((r.speed / MPH, name, got, want, got / want - 1.0));
        }
    }
    out
}

fn worst_difference(w: &WindowParams, speeds_mph: &[f64]) -> (f64, String) {
    let model = preset("tacrv-1972.toml", &[]).model;
    let mut worst = (0.0f64, String::new());
    for (mph, name, got, want, rel) in differences(&model, w, speeds_mph) {
        if rel.abs() > worst.0 {
            worst = (
                rel.abs(),
                format!("{name} at {mph:.0} mph: {got:e} vs {want:e}"),
            );
        }
    }
    worst
}

#[test]
fn the_default_continuous_window_agrees_with_the_long_beam_within_the_bound() {
    let w = default_window();
    assert_eq!(
        (w.spans_behind, w.spans_ahead),
        (CONTINUOUS_SPANS_BEHIND, CONTINUOUS_SPANS_AHEAD)
    );
    let (rel, what) = worst_difference(&w, &[150.0, 275.0]);
    assert!(rel <= CONVERGENCE_BOUND, "{:.2} %: {what}", 100.0 * rel);
    // The old default (3 + 1 + 4) is outside the bound on the same runs: the test can
    // tell a truncated window from a converged one.
    let old = WindowParams {
        spans_behind: 3,
        spans_ahead: 4,
        ..w
    };
    let (rel, what) = worst_difference(&old, &[150.0, 275.0]);
    assert!(
        rel > 2.0 * CONVERGENCE_BOUND,
        "{:.2} %: {what}",
        100.0 * rel
    );
}

#[test]
fn a_second_collector_near_the_rear_end_of_continuous_rail_is_refused() {
    let cfg = preset("tacrv-1972.toml", &[]);
    let l = cfg.model.span;
    let w = |support, d: f64| WindowParams {
        support,
        spans_behind: 4,
        spans_ahead: 1,
        second_collector: Some(d),
        ..WindowParams::report()
    };
    let integ = IntegrationParameters {
        dt: 1e-4,
        substeps: 1,
    };
    let new = |w: WindowParams| WindowModel::new(cfg.model.clone(), w, integ, [None, None]);
    let at_margin = (4 - REAR_MARGIN_SPANS) as f64 * l;
    assert!(new(w(SupportKind::Continuous, at_margin)).is_ok());
    match new(w(SupportKind::Continuous, at_margin + 0.01)) {
        Err(RailError::SecondCollectorNearRearEnd {
            spacing,
            max,
            margin,
        }) => {
            assert_eq!(margin, REAR_MARGIN_SPANS);
            assert!((spacing - at_margin - 0.01).abs() < 1e-12 && (max - at_margin).abs() < 1e-12);
            let text = new(w(SupportKind::Continuous, at_margin + 0.01))
                .unwrap_err()
                .to_string();
            assert!(text.contains("clamped rear end") && text.contains("keep more spans behind"));
        }
        other => panic!("{other:?}"),
    }
    // Simply supported spans are uncoupled: the rear end reflects nothing, the whole
    // window may hold the second collector.
    assert!(new(w(SupportKind::SimplySupported, 4.0 * l)).is_ok());
}

#[test]
fn the_convergence_check_finds_the_largest_difference_and_flags_a_short_window() {
    let cfg = preset("tacrv-1972.toml", &[]);
    let integ = cfg.integration;
    let cases = vec![
        RailCase {
            name: "simple".into(),
            window: WindowParams {
                spans_behind: 1,
                spans_ahead: 1,
                ..WindowParams::report()
            },
        },
        RailCase {
            name: "continuous".into(),
            window: WindowParams {
                support: SupportKind::Continuous,
                spans_behind: 1,
                spans_ahead: 1,
                ..WindowParams::report()
            },
        },
    ];
    let speeds = [150.0 * MPH, 275.0 * MPH];
    let (duration, window) = (0.5, 0.25);
    let points = compare(&cfg.model, integ, &cases, &speeds, duration, window, &|| {}).unwrap();
    let check = check_compare(
        &cfg.model,
        integ,
        &cases,
        &points,
        &speeds,
        duration,
        window,
        &|| {},
    )
    .unwrap();
    assert_eq!(check.speeds, speeds.to_vec());
    assert_eq!(check.skipped.len(), 1, "simple spans are not re-run");
    let longer = longer_window(&cases[1].window).unwrap();
    assert_eq!((longer.spans_behind, longer.spans_ahead), (2, 2));
    // Recompute every difference by hand: the check must report the largest.
    let long_case = RailCase {
        name: "continuous".into(),
        window: longer,
    };
    let mut largest = 0.0f64;
    for &v in &speeds {
        let a = points
            .iter()
            .find(|p| p.case == "continuous" && p.speed == v)
            .unwrap();
        let b = run_point(
            &cfg.model,
            &long_case,
            integ,
            v,
            duration,
            window,
            [None, None],
        )
        .unwrap();
        let sigma = |p: &RailPoint| p.brush[0].std_n.max(p.brush[1].std_n);
        for (x, y) in [
            (a.collector_osc, b.collector_osc),
            (a.rail_midspan_osc, b.rail_midspan_osc),
            (sigma(a), sigma(&b)),
        ] {
            largest = largest.max((x - y).abs() / y.abs());
        }
    }
    let d = check.largest.as_ref().unwrap();
    assert!(
        (d.relative - largest).abs() <= 1e-12 * largest,
        "{d:?} vs {largest}"
    );
    // Three spans of continuous rail are far from converged.
    assert!(check.exceeds_bound(), "{d:?}");
    let text = check.summary();
    assert!(text.contains("WARNING: above the 3 % bound"), "{text}");
    assert!(
        text.contains("continuous: 1 + 1 + 1 spans → 2 + 1 + 2"),
        "{text}"
    );
}

#[test]
fn a_shift_changes_the_kept_spans_by_a_stated_share_of_their_dynamic_deflection() {
    // The re-projection on a shift against the dynamic part of the deflection (the total
    // is mostly static sag): the default window, Table 1 (one mode per span), every
    // 500th step of a 0.6 s run at each speed, both directions.
    let cfg = preset("tacrv-1972.toml", &[]);
    let w = default_window();
    let mut worst = (0.0f64, 0.0f64);
    for v in [150.0, 275.0] {
        let mut m =
            WindowModel::new(cfg.model.clone(), w.clone(), cfg.integration, [None, None]).unwrap();
        let inputs = collector_hil::model::StepInputs::passive(v * MPH);
        for k in 0..6000 {
            m.step(&inputs, collector_hil::model::rail::VehicleHeave::default());
            if k % 500 == 499 {
                for dir in [1, -1] {
                    let c = m.reprojection_check(dir);
                    worst.0 = worst.0.max(c.surviving_change / c.surviving_max);
                    worst.1 = worst.1.max(c.surviving_change / c.surviving_dynamic_max);
                }
            }
        }
    }
    println!(
        "re-projection per shift: {:.3} % of the total, {:.2} % of the dynamic deflection",
        100.0 * worst.0,
        100.0 * worst.1
    );
    assert!(worst.0 < 0.01, "{worst:?}");
    assert!(worst.1 < SHIFT_BOUND_DYNAMIC, "{worst:?}");
}

/// Stated in docs/continuous-rail.md: a shift changes the kept spans by less than this
/// share of their largest dynamic deflection (default window, Table 1).
const SHIFT_BOUND_DYNAMIC: f64 = 0.06;

#[test]
fn three_modes_per_span_separate_the_modal_truncation_from_the_window_s_own() {
    // The modal truncation beside the window's own: the same default window with one
    // and with three modes per span against the reference at all its speeds. The
    // reference keeps 432 modes of a 72-span beam (six pass bands).
    let speeds = [100.0, 150.0, 200.0, 250.0, 275.0, 300.0];
    let w = default_window();
    // Worst |relative difference|: [all outputs, all speeds], [collector and brush,
    // all speeds], [all outputs, 150–300 mph], and the rail midspan at 100 mph (signed).
    let mut worst = [[0.0f64; 4]; 2];
    for (k, modes) in [1usize, 3].into_iter().enumerate() {
        let m = format!("rails.modes={modes}");
        let model = preset("tacrv-1972.toml", &[&m]).model;
        for (mph, name, got, want, rel) in differences(&model, &w, &speeds) {
            println!(
                "{modes} mode(s): {name} at {mph:.0} mph: {got:.5e} vs {want:.5e} ({:+.2} %)",
                100.0 * rel
            );
            let rail = name == "rail midspan osc";
            let wk = &mut worst[k];
            wk[0] = wk[0].max(rel.abs());
            if !rail {
                wk[1] = wk[1].max(rel.abs());
            }
            if mph > 100.0 {
                wk[2] = wk[2].max(rel.abs());
            } else if rail {
                wk[3] = rel;
            }
        }
    }
    println!("worst (all, collector and brush, 150–300 mph, rail at 100 mph): {worst:?}");
    // One mode per span: the stated bound (measured 2.52 %, rail midspan at 275 mph).
    assert!(worst[0][0] <= CONVERGENCE_BOUND, "{worst:?}");
    // Three: the collector and the brush within 0.2 % at every speed (measured 0.053 %),
    // every output within 1 % from 150 mph on (measured 0.82 %, rail at 150 mph) ...
    assert!(worst[1][1] < 0.002 && worst[1][2] < 0.01, "{worst:?}");
    // ... but not the rail midspan at 100 mph, where the window's length moves it most:
    // three modes do not reduce it (measured −1.95 % with one mode, −3.31 % with three).
    assert!((-0.045..-0.025).contains(&worst[1][3]), "{worst:?}");
    assert!((-0.025..-0.015).contains(&worst[0][3]), "{worst:?}");
}
