//! Issue 7: varying speed. Position must follow the exact integral of the speed: a
//! known profile (piecewise linear) exactly, bus samples by the trapezoid (second
//! order); the old zero-order hold was first order (0.022 in behind after a 20 s ramp
//! at 1.25 mph/s).

use collector_hil::config::Config;
use collector_hil::hil::rt::plant::{Plant, SpeedSource};
use collector_hil::model::{IntegrationParameters, Model, SpeedProfile, StepInputs};
use collector_hil::units::MPH;

use super::preset;

/// Position after `seconds` of a 1.25 mph/s ramp from 0, stepped at `dt`, `hold` or mean speed.
fn ramp_position(cfg: &Config, dt: f64, seconds: f64, hold: bool) -> f64 {
    let a = 1.25 * MPH;
    let profile = SpeedProfile::from_points(vec![(0.0, 0.0), (seconds, a * seconds)]).unwrap();
    let integration = IntegrationParameters { dt, substeps: 1 };
    let mut m = Model::<1>::new(cfg.model.clone(), integration);
    let steps = (seconds / dt).round() as u64;
    for k in 0..steps {
        let t = k as f64 * dt;
        let v = if hold {
            profile.speed_at(t)
        } else {
            profile.mean_speed(t, t + dt)
        };
        m.step(&StepInputs::passive(v));
    }
    m.outputs().position
}

#[test]
fn a_profile_is_integrated_exactly_and_the_old_hold_was_first_order() {
    let cfg = preset("tacrv-1972.toml", &[]);
    let seconds = 20.0;
    let exact = 0.5 * 1.25 * MPH * seconds * seconds;
    let hold = |dt| (ramp_position(&cfg, dt, seconds, true) - exact).abs();
    let mean = |dt| (ramp_position(&cfg, dt, seconds, false) - exact).abs();
    // The zero-order hold: v·dt/2 behind per unit of speed gained — first order.
    let (h1, h2) = (hold(1e-4), hold(5e-5));
    assert!((h1 / h2 - 2.0).abs() < 0.05, "hold error ratio {}", h1 / h2);
    assert!(
        (h1 / 0.0254 - 0.022).abs() < 0.001,
        "hold error {} in",
        h1 / 0.0254
    );
    // The mean speed: exact to rounding at any step.
    for dt in [1e-4, 5e-5, 1e-3] {
        let e = mean(dt);
        assert!(e < 1e-7, "dt {dt}: position error {e} m");
    }
}

/// Plant position after `seconds` with `SpeedCommand` samples of `v(t)` every tick at `rate`.
fn bus_position(rate: f64, seconds: f64, v: impl Fn(f64) -> f64) -> f64 {
    let cfg = preset(
        "tacrv-1972.toml",
        &[
            &format!("hil.rate=\"{rate} Hz\""),
            "hil.speed_source=\"bus\"",
        ],
    );
    let h = &cfg.hil;
    assert_eq!(h.plant.speed, SpeedSource::Bus);
    let mut plant = Plant::new(cfg.model.clone(), h.integration, h.plant.clone());
    let ticks = (seconds * rate).round() as u64;
    for k in 1..=ticks {
        // The sample at the end of tick k arrives before it is stepped.
        let f = collector_hil::can::speed_command(
            h.plant.ids.speed_command,
            v(k as f64 / rate),
            k as u8,
        );
        plant.on_frame(&f);
        plant.tick();
    }
    plant.outputs().position
}

#[test]
fn bus_speed_is_integrated_by_the_trapezoid() {
    // A ramp of 10 km/h per second: every sample at 100 Hz and 200 Hz is a whole
    // number of the signal's 0.01 km/h steps, so no quantisation enters. The
    // trapezoid integrates a linear ramp exactly (it is second order); holding the
    // newest sample (the old code) ran ahead by v·dt/2 — first order.
    let seconds = 2.0;
    let a = 10.0 / 3.6; // m/s²
    let exact = 0.5 * a * seconds * seconds;
    for rate in [100.0, 200.0] {
        let e = (bus_position(rate, seconds, |t| a * t) - exact).abs();
        assert!(e < 1e-6, "{rate} Hz: position error {e} m");
    }
}
