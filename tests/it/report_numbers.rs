//! Every number of design.md §2 that comes from the analysis, at the report's precision.

use collector_hil::model::SpeedProfile;
use collector_hil::offline::analysis::analyze;
use collector_hil::offline::simulate::simulate;
use collector_hil::offline::sweep::sweep_point;
use collector_hil::units::{MPH, to_inch};

use super::preset;

fn within(what: &str, got: f64, want: f64, tol: f64) {
    assert!(
        (got - want).abs() <= tol,
        "{what}: got {got}, report {want} ± {tol}"
    );
}

#[test]
fn table1_frequencies_eigenvalues_and_bands() {
    let cfg = preset("tacrv-1972.toml", &[]);
    let a = analyze(&cfg.model, 300.0 * MPH, 300.0 * MPH);
    within("ω_c1", a.omega_c[0], 27.8, 0.1);
    within("ω_c2", a.omega_c[1], 27.8, 0.1);
    within(
        "collector frequency at span ends",
        a.collector_frequency_span_end,
        39.3,
        0.1,
    );
    let mid = &a.eigenvalues_midspan;
    within("λ1 at midspan", mid[0], 38.2, 0.1);
    // The report's repeated root λ2 = λ3 = 102.7 is the mean of two roots 0.4 rad/s apart.
    within(
        "λ2,3 at midspan (mean)",
        0.5 * (mid[1] + mid[2]),
        102.7,
        0.1,
    );
    within("λ2", mid[1], 102.7, 0.5);
    within("λ3", mid[2], 102.7, 0.5);
    let band = |m: &str| a.bands.iter().find(|b| b.mode == m).unwrap().speed_mph;
    let c = band("collector");
    within("collector band low", c.0, 103.6, 0.5);
    within("collector band high", c.1, 106.6, 0.5);
    for rail in ["upper rail", "lower rail"] {
        let r = band(rail);
        within("rail band low", r.0, 271.3, 0.5);
        within("rail band high", r.1, 278.6, 0.5);
    }
    for m in &a.mathieu {
        within("Mathieu a at 300 mph", m.a_at_max_speed, 0.838, 0.0005);
        within("speed at a = 1", m.speed_a_n_squared_mph[0], 275.0, 0.5);
    }
}

#[test]
fn rail_sag_dc_offsets() {
    // A speed away from every resonance; the report says the dc level is the same at all speeds.
    let cfg = preset("tacrv-1972.toml", &[]);
    let p = sweep_point(&cfg.model, cfg.integration, 200.0 * MPH, 4.0, 2.0);
    within(
        "collector dc offset (in)",
        to_inch(p.collector_dc),
        0.03,
        0.003,
    );
    within(
        "rail midspan dc offset (in)",
        to_inch(p.rail_midspan_dc[1]),
        0.05,
        0.005,
    );
}

#[test]
fn collector_weight_on_rails_offsets_collector_quarter_inch() {
    let cfg = preset("collector-sag.toml", &[]);
    let s = simulate(
        &cfg.model,
        cfg.integration,
        &SpeedProfile::constant(300.0 * MPH),
        2.0,
        None,
    )
    .unwrap();
    within(
        "collector below the rails' midpoint (in)",
        to_inch(s.collector_rel_dc_m),
        0.25,
        0.025,
    );
    assert!(
        s.rail_under_dc_m[0] > 0.0 && s.rail_under_dc_m[1] > 0.0,
        "both rails displaced downward"
    );
    assert!(
        to_inch(s.collector_osc_m) < 0.025,
        "negligible oscillation: {} in",
        to_inch(s.collector_osc_m)
    );
}

#[test]
fn single_sided_preload_spreads_rails_and_asymmetry_excites_collector() {
    let cfg = preset("aerotrain-preload.toml", &[]);
    let run = |c: &collector_hil::config::Config| {
        simulate(
            &c.model,
            c.integration,
            &SpeedProfile::constant(300.0 * MPH),
            2.0,
            None,
        )
        .unwrap()
    };
    let s = run(&cfg);
    assert!(
        s.rail_under_dc_m[0] < 0.0,
        "upper rail pushed up: {}",
        s.rail_under_dc_m[0]
    );
    assert!(
        s.rail_under_dc_m[1] > 0.0,
        "lower rail pushed down: {}",
        s.rail_under_dc_m[1]
    );
    // With both rails alike the preloads cancel on the collector: it stays put.
    let sym = preset(
        "aerotrain-preload.toml",
        &["rails.upper.natural_frequency=\"100 rad/s\""],
    );
    let t = run(&sym);
    assert!(
        t.collector_osc_m < 1e-12,
        "symmetric rails: collector moved {}",
        t.collector_osc_m
    );
    assert!(
        s.collector_osc_m > 1e-3 * s.rail_under_dc_m[1].abs(),
        "asymmetric rails excite the collector"
    );
}
