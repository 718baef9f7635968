//! The model's right-hand side against eqs 19–21 written out term by term.

use collector_hil::model::IntegrationParameters;
use collector_hil::model::{BrushArrangement, Model, State, StepInputs};
use collector_hil::units::G;

use super::preset;

/// Eqs 19, 20, 21 exactly as printed (report fidelity, first mode).
fn report_rates(p: &collector_hil::model::ModelParams, s: &State<1>, phase: f64) -> [f64; 6] {
    let sn = (std::f64::consts::PI * phase).sin().abs();
    let (a1, da1, a2, da2) = (
        s.rail_amp[0][0],
        s.rail_vel[0][0],
        s.rail_amp[1][0],
        s.rail_vel[1][0],
    );
    let (yc, dyc) = (s.collector[0], s.collector[1]);
    let p0 = if p.arrangement == BrushArrangement::SingleSided {
        p.preload
    } else {
        0.0
    };
    let rail = |i: usize, a: f64, da: f64, sign: f64| {
        let r = p.rails[i];
        let m = r.mass_per_length * p.span;
        let (k, c) = (p.brushes[i].spring_rate, p.brushes[i].damping);
        -(2.0 * r.damping_ratio * r.omega1 + 2.0 * c / m * sn * sn) * da
            - (r.omega1 * r.omega1 + 2.0 * k / m * sn * sn) * a
            + 2.0 * c / m * sn * dyc
            + 2.0 * k / m * sn * yc
            + 4.0 * G / std::f64::consts::PI
            + sign * 2.0 * p0 / m * sn
    };
    let (wc1, wc2) = (p.omega_c(0), p.omega_c(1));
    let (xc1, xc2) = (p.xi_c(0), p.xi_c(1));
    let ddyc = -2.0 * (xc1 * wc1 + xc2 * wc2) * dyc - (wc1 * wc1 + wc2 * wc2) * yc
        + 2.0 * xc1 * wc1 * sn * da1
        + 2.0 * xc2 * wc2 * sn * da2
        + wc1 * wc1 * sn * a1
        + wc2 * wc2 * sn * a2
        + p.weight_fraction * G;
    // The model's state order: [Y_c, dY_c, A_11, A_21, dA_11, dA_21].
    [
        dyc,
        ddyc,
        da1,
        da2,
        rail(0, a1, da1, -1.0),
        rail(1, a2, da2, 1.0),
    ]
}

#[test]
fn first_mode_rates_match_eqs_19_to_21_term_by_term() {
    for (file, extra) in [
        (
            "tacrv-1972.toml",
            vec![
                "collector.damping_ratio=0.3",
                "collector.weight_fraction_on_rails=0.4",
            ],
        ),
        (
            "aerotrain-preload.toml",
            vec!["collector.damping_ratio=0.05", "rails.gravity=true"],
        ),
    ] {
        let cfg = preset(file, &extra);
        let model = Model::<1>::new(
            cfg.model.clone(),
            IntegrationParameters {
                dt: 1e-4,
                substeps: 1,
            },
        );
        let mut s = State::<1>::zeros();
        let values = [0.013, -0.7, 0.021, 0.4, -0.017, 1.1];
        for (k, v) in values.iter().enumerate() {
            *s.component_mut(k) = *v;
        }
        for phase in [0.0, 0.1, 0.37, 0.5, 0.81, 0.999] {
            let got = model.rates(&s, phase, &StepInputs::passive(30.0));
            let want = report_rates(&cfg.model, &s, phase);
            for (k, w) in want.iter().enumerate() {
                let g = got.component(k);
                assert!(
                    (g - w).abs() <= 1e-9 * w.abs().max(1.0),
                    "{file} phase {phase} rate {k}: model {g}, eqs {w}"
                );
            }
        }
    }
}

#[test]
fn static_sag_modes_sum_to_eq_11() {
    let cfg = preset("tacrv-1972.toml", &["rails.modes=8"]);
    let p = &cfg.model;
    let r = p.rails[0];
    // eq 11 with EI/ρa from ω_11 = (π/ℓ)² sqrt(EI/ρa), weight per length ρa·g.
    let ei_over_rho_a = r.omega1 * r.omega1 * p.span.powi(4) / std::f64::consts::PI.powi(4);
    for x_over_l in [0.1, 0.3, 0.5] {
        let x = x_over_l * p.span;
        let l = p.span;
        let eq11 = G * x * (l.powi(3) - 2.0 * l * x * x + x.powi(3)) / (24.0 * ei_over_rho_a);
        let modal: f64 = (1..=8)
            .map(|n| p.sag_amplitude(0, n) * (n as f64 * std::f64::consts::PI * x_over_l).sin())
            .sum();
        assert!(
            (modal - eq11).abs() < 5e-5 * eq11,
            "x/ℓ = {x_over_l}: modes {modal}, eq 11 {eq11}"
        );
    }
}

#[test]
fn tuned_brush_eq4_with_eq5_is_eq7() {
    use collector_hil::offline::analysis::{
        contact_fluctuation_eq4, contact_fluctuation_eq7, tuned_brush_mass,
    };
    let cfg = preset("tacrv-1972.toml", &[]);
    let p = &cfg.model;
    let (k, mc, l, a) = (p.brushes[0].spring_rate, p.collector_mass, p.span, 0.0006);
    let v0 = 120.0;
    let mb = tuned_brush_mass(k, mc, l, v0);
    assert!(
        mb > 0.0,
        "eq 6 holds at {v0} m/s, so the tuned mass is physical"
    );
    for v in [20.0, 60.0, 100.0, 134.0] {
        let e4 = contact_fluctuation_eq4(k, mc, mb, l, a, v);
        let e7 = contact_fluctuation_eq7(k, mc, l, a, v, v0);
        assert!(
            (e4 - e7).abs() < 1e-9 * e4.abs().max(1e-9),
            "v {v}: eq4 {e4}, eq7 {e7}"
        );
    }
    assert!(
        contact_fluctuation_eq4(k, mc, mb, l, a, v0).abs() < 1e-9,
        "constant force at v0"
    );
}
