//! Same config, same inputs → byte-identical outputs.

use collector_hil::profile::SpeedProfile;
use collector_hil::simulate::{simulate, sweep, write_sweep_csv};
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
