//! Integrator order through many span resets, exact span tracking under varying speed.

use collector_hil::model::IntegrationParameters;
use collector_hil::model::SpeedProfile;
use collector_hil::model::{Model, StepInputs};
use collector_hil::units::MPH;

use super::preset;

#[test]
fn rk4_error_falls_sixteenfold_per_halving_across_span_resets() {
    // The speed changes every 8 ms block (held constant within), so every run sees the
    // same speed history whatever its step; span boundaries fall mid-step throughout.
    let cfg = preset("tacrv-1972.toml", &["collector.damping_ratio=0.05"]);
    let run = |h: f64| {
        let mut m = Model::<1>::new(
            cfg.model.clone(),
            IntegrationParameters { dt: h, substeps: 1 },
        );
        let block = 8e-3;
        let per_block = (block / h).round() as usize;
        for b in 0..200 {
            let v = (60.0 + 0.5 * b as f64) * MPH;
            for _ in 0..per_block {
                m.step(&StepInputs::passive(v));
            }
        }
        (
            m.state().collector[0],
            m.state().rail_amp[1][0],
            m.outputs().span_index,
        )
    };
    let reference = run(8e-3 / 512.0);
    let e = |h: f64| {
        let r = run(h);
        assert_eq!(r.2, reference.2, "same span at the end");
        (r.0 - reference.0).abs() + (r.1 - reference.1).abs()
    };
    let (e1, e2, e3) = (e(8e-3 / 4.0), e(8e-3 / 8.0), e(8e-3 / 16.0));
    assert!(
        reference.2 >= 10,
        "the run crosses many spans: {}",
        reference.2
    );
    for (a, b) in [(e1, e2), (e2, e3)] {
        let ratio = a / b;
        assert!(
            (11.0..24.0).contains(&ratio),
            "error ratio {ratio} (errors {e1:e} {e2:e} {e3:e})"
        );
    }
}

#[test]
fn position_and_span_index_follow_integral_of_speed() {
    let cfg = preset("tacrv-1972.toml", &[]);
    let span = cfg.model.span;
    let dt = 1e-4;
    let mut m = Model::<1>::new(cfg.model, IntegrationParameters { dt, substeps: 3 });
    let profile =
        SpeedProfile::from_points(vec![(0.0, 0.0), (1.0, 300.0 * MPH), (1.5, 20.0 * MPH)]).unwrap();
    let mut x = 0.0;
    let mut entries = 0;
    for k in 0..15000 {
        let v = profile.speed_at(k as f64 * dt);
        m.step(&StepInputs::passive(v));
        x += v * dt;
        let o = m.outputs();
        assert!(
            (o.position - x).abs() < 1e-9,
            "step {k}: position {} vs ∫v dt {x}",
            o.position
        );
        assert_eq!(o.span_index, (x / span).floor() as i64, "step {k}");
        assert!((o.span_phase - (x / span).fract()).abs() < 1e-9);
        entries += o.span_entered as i64;
    }
    assert_eq!(entries, m.outputs().span_index);
    assert!(entries > 20);
}

#[test]
fn reset_happens_at_the_support_not_at_the_step() {
    // One long step straddling a support: the rail must restart from the sag at the
    // support and be integrated only for the time after it.
    let cfg = preset("tacrv-1972.toml", &[]);
    let p = cfg.model.clone();
    let v = 100.0;
    let span = p.span;
    let h = 2e-3;
    let mut m = Model::<1>::new(p.clone(), IntegrationParameters { dt: h, substeps: 1 });
    let steps_before = ((span / v) / h).floor() as usize;
    for _ in 0..steps_before {
        m.step(&StepInputs::passive(v));
    }
    assert_eq!(m.outputs().span_index, 0);
    m.step(&StepInputs::passive(v));
    let o = *m.outputs();
    assert_eq!(o.span_index, 1);
    assert!(o.span_entered);
    let after = o.span_phase * span / v;
    assert!(after > 0.0 && after < h);
    // The rail started from rest at the static sag `after` seconds ago: it has barely moved.
    let sag = p.sag_amplitude(1, 1);
    let rail = m.state().rail_amp[1][0];
    assert!((rail - sag).abs() < 1e-3 * sag, "rail {rail} vs sag {sag}");
}

#[test]
fn rail_state_stays_bounded_over_many_spans() {
    let cfg = preset("tacrv-1972.toml", &[]);
    let sag = cfg.model.sag_amplitude(0, 1);
    let mut m = Model::<1>::new(cfg.model, cfg.integration);
    let mut max_mid: f64 = 0.0;
    for _ in 0..50_000 {
        m.step(&StepInputs::passive(300.0 * MPH));
        max_mid = max_mid.max(m.outputs().rail_midspan[0].abs());
    }
    assert!(
        m.outputs().span_index > 150,
        "crossed {} spans",
        m.outputs().span_index
    );
    assert!(
        max_mid < 2.0 * sag,
        "rail midspan reached {max_mid} m, sag {sag} m"
    );
}
