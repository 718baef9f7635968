//! What the continuous-rail window leaves out (issue 26, section 5): the modal
//! truncation of its static state against the clamped–clamped beam formula, and of its
//! dynamic outputs against the long-beam reference, with one and three modes per span.

use collector_hil::model::rail::{WindowModel, WindowParams};
use collector_hil::model::{LOWER, ModelParams};
use collector_hil::units::G;

use super::preset;

/// The default continuous-rail window of Table 1 with `modes` modes per span.
fn continuous(modes: usize) -> (ModelParams, WindowParams, collector_hil::config::Config) {
    let m = format!("rails.modes={modes}");
    let cfg = preset(
        "tacrv-1972.toml",
        &[
            "rail_model.kind=\"window\"",
            "rail_model.support=\"continuous\"",
            &m,
        ],
    );
    let w = cfg.rail_model.clone().unwrap().window;
    (cfg.model.clone(), w, cfg)
}

/// Midspan sag of the lower rail at rest, m: `(modal, direct solve)` in the collector's
/// span, and the range of the modal sag over every span of the window.
fn midspan_sag(modes: usize) -> ((f64, f64), (f64, f64)) {
    let (params, w, cfg) = continuous(modes);
    let l = params.span;
    let m = WindowModel::new(params, w.clone(), cfg.integration, [None, None]).unwrap();
    // At t = 0 the rail modes hold the window's static state: their field is the
    // modal sag, `static_deflection` the direct solve `K u = f` it was projected from.
    let x = (w.spans_behind as f64 + 0.5) * l;
    let here = (m.rail_deflection(LOWER, x), m.static_deflection(LOWER, x));
    let all: Vec<f64> = (0..w.spans())
        .map(|s| m.rail_deflection(LOWER, (s as f64 + 0.5) * l))
        .collect();
    let range = all
        .iter()
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), &v| {
            (a.min(v), b.max(v))
        });
    (here, range)
}

#[test]
fn the_static_midspan_sag_of_the_continuous_window_against_the_clamped_beam() {
    let (params, ..) = continuous(1);
    // qℓ⁴/384EI with EI/ρa = ω_11² ℓ⁴/π⁴ (docs/continuous-rail.md): gπ⁴/(384 ω_11²).
    let w11 = params.rails[LOWER].omega1;
    let exact = G * std::f64::consts::PI.powi(4) / (384.0 * w11 * w11);
    let mut rel = Vec::new();
    for modes in [1, 3] {
        let ((modal, direct), (lo, hi)) = midspan_sag(modes);
        let e = modal / exact - 1.0;
        println!(
            "{modes} mode(s) per span: modal midspan sag {modal:.5e} m, direct solve \
             {direct:.5e} m, qℓ⁴/384EI {exact:.5e} m: modal {:+.3} %, direct {:+.1e}; \
             over the window's spans {lo:.5e}–{hi:.5e} m",
            100.0 * e,
            direct / exact - 1.0
        );
        // Hermite cubics with the consistent load are exact at the nodes (midspan is
        // one with 8 elements per span): only the modal projection departs.
        assert!((direct / exact - 1.0).abs() < 1e-9, "{direct} vs {exact}");
        rel.push(e);
    }
    // Measured +1.226 % with one mode per span and −0.118 % with three.
    assert!((0.011..0.0135).contains(&rel[0]), "{rel:?}");
    assert!((-2e-3..-5e-4).contains(&rel[1]), "{rel:?}");
}
