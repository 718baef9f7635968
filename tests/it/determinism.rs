//! Same config, same inputs → byte-identical outputs.

use collector_hil::model::SpeedProfile;
use collector_hil::offline::simulate::simulate;
use collector_hil::offline::sweep::{sweep, write_sweep_csv};
use collector_hil::units::MPH;

use super::preset;

#[test]
fn two_runs_write_identical_bytes() {
    let cfg = preset(
        "tacrv-1972.toml",
        &["rails.modes=3", "model.convective_term=true"],
    );
    let profile = SpeedProfile::from_points(vec![(0.0, 0.0), (0.5, 250.0 * MPH)]).unwrap();
    let once = || {
        let mut buf = Vec::new();
        simulate(&cfg.model, cfg.integration, &profile, 0.5, Some(&mut buf)).unwrap();
        buf
    };
    let (a, b) = (once(), once());
    assert!(a.len() > 100_000);
    assert!(a == b, "time series differ between runs");
}

#[test]
fn parallel_sweep_is_byte_identical_to_itself() {
    let cfg = preset("tacrv-1972.toml", &[]);
    let speeds: Vec<f64> = (1..=24).map(|k| k as f64 * 12.5 * MPH).collect();
    let once = || {
        let points = sweep(&cfg.model, cfg.integration, &speeds, 0.3, 0.1, &|| {});
        let mut buf = Vec::new();
        write_sweep_csv(&mut buf, &points, false).unwrap();
        buf
    };
    assert_eq!(once(), once());
}

#[test]
fn batched_sweep_equals_scalar_model_bit_for_bit() {
    use collector_hil::offline::sweep::sweep_point;
    for (file, overrides, speeds) in [
        (
            "tacrv-1972.toml",
            vec![],
            vec![
                5.0, 52.5, 104.5, 133.3, 200.0, 271.0, 299.5, 300.0, 17.5, 26.5, 88.0,
            ],
        ),
        (
            "tacrv-1972.toml",
            vec![
                "rails.modes=3",
                "collector.damping_ratio=0.1",
                "integrator.substeps=2",
            ],
            vec![40.0, 150.0, 290.0],
        ),
        (
            "tacrv-1972.toml",
            vec![
                "collector.brush_mass=\"0.5 kg\"",
                "model.convective_term=true",
            ],
            vec![60.0, 250.0],
        ),
        // Single-sided preload loads the rails; the collector weight on them too.
        ("aerotrain-preload.toml", vec![], vec![30.0, 120.0, 280.0]),
        ("collector-sag.toml", vec![], vec![45.0, 210.0]),
    ] {
        let cfg = preset(file, &overrides);
        let speeds: Vec<f64> = speeds.iter().map(|s| s * MPH).collect();
        let batched = sweep(&cfg.model, cfg.integration, &speeds, 0.6, 0.3, &|| {});
        for (p, &v) in batched.iter().zip(&speeds) {
            let scalar = sweep_point(&cfg.model, cfg.integration, v, 0.6, 0.3);
            assert_eq!(*p, scalar, "{file} {overrides:?} at {v} m/s");
        }
    }
}
