//! The continuous window's re-projection at a support crossing, seen through the step
//! path (not `reprojection_check`): the rail displacement in the spans that stay in the
//! window is where it was before the step that shifted it.

use collector_hil::model::IntegrationParameters;
use collector_hil::model::StepInputs;
use collector_hil::model::rail::{SupportKind, VehicleHeave, WindowModel, WindowParams};
use collector_hil::units::MPH;

use super::preset;

#[test]
fn a_window_shift_in_a_step_keeps_the_surviving_spans_in_place() {
    let cfg = preset(
        "tacrv-1972.toml",
        &["rails.modes=4", "collector.damping_ratio=0.1"],
    );
    let w = WindowParams {
        support: SupportKind::Continuous,
        spans_behind: 2,
        spans_ahead: 3,
        elements_per_span: 8,
        ..WindowParams::report()
    };
    // A short step: the rail moves little within it, so what the shift does shows.
    let integ = IntegrationParameters {
        dt: 1e-5,
        substeps: 1,
    };
    let mut m = WindowModel::new(cfg.model.clone(), w.clone(), integ, [None, None]).unwrap();
    let l = cfg.model.span;
    let spans = w.spans_behind + 1 + w.spans_ahead;
    let inputs = StepInputs::passive(200.0 * MPH);
    // Window positions in the spans that survive a forward shift (old spans 1.., 24 points each).
    let xs: Vec<f64> = (24..spans * 24).map(|k| k as f64 * l / 24.0).collect();
    let (mut shifts, mut worst) = (0, 0.0f64);
    for _ in 0..40_000 {
        let first = m.first_span();
        let before: Vec<[f64; 2]> = xs
            .iter()
            .map(|&x| [m.rail_deflection(0, x), m.rail_deflection(1, x)])
            .collect();
        m.step(&inputs, VehicleHeave::default());
        if m.first_span() == first {
            continue;
        }
        assert_eq!(m.first_span(), first + 1, "one span forward");
        shifts += 1;
        let size = before.iter().flatten().map(|d| d.abs()).fold(0.0, f64::max);
        for (x, b) in xs.iter().zip(&before) {
            for (i, before) in b.iter().enumerate() {
                let after = m.rail_deflection(i, x - l);
                worst = worst.max((after - before).abs() / size);
            }
        }
    }
    assert!(shifts >= 5, "{shifts} shifts");
    // The stated re-projection bound (1 %) plus one short step's motion.
    assert!(
        worst < 0.02,
        "a shift moved the staying rail by {:.2} % of its largest displacement",
        100.0 * worst
    );
}
