//! The actuator's stages, one test each that fails if the stage is removed:
//! transport delay, rate limit, first-order lag (the plant at 1 kHz, commands every tick);
//! and the command watchdog's exact expiry tick.

use collector_hil::can::{MODE_DAMPING, MODE_FORCE, damper_command};
use collector_hil::hil::rt::plant::{ActuatorParams, Plant, PlantParams};

use super::preset;

/// Force applied in each of `ticks` ticks for a step command of `force` from tick 0.
fn step_response(actuator: impl FnOnce(&mut ActuatorParams), force: f64, ticks: usize) -> Vec<f64> {
    let cfg = preset("tacrv-1972.toml", &["hil.rate=\"1 kHz\""]);
    let h = &cfg.hil;
    let mut params = h.plant.clone();
    params.resync_commands = 1;
    params.actuator.max_force = 1.0e5;
    params.actuator.command_force_limit = 1.0e5;
    params.actuator.rate_limit = 1.0e12;
    params.actuator.lag = 0.0;
    params.actuator.delay_ticks = 0;
    actuator(&mut params.actuator);
    let id = params.ids.damper_command;
    let mut plant = Plant::new(cfg.model.clone(), h.integration, params);
    (0..ticks)
        .map(|k| {
            plant.on_frame(&damper_command(id, MODE_FORCE, k as u8, force, 0.0));
            plant.tick();
            plant.applied().damper_force
        })
        .collect()
}

#[test]
fn with_every_stage_off_the_step_is_applied_in_its_first_tick() {
    // The reference for the three tests below: without delay, slew limit or lag, the
    // command is applied in the tick it arrives.
    let f = step_response(|_| {}, 1000.0, 5);
    assert_eq!(f, vec![1000.0; 5]);
}

#[test]
fn transport_delay_holds_the_command_back_exactly_delay_ticks() {
    let f = step_response(|a| a.delay_ticks = 3, 1000.0, 8);
    assert_eq!(&f[..3], &[0.0, 0.0, 0.0], "{f:?}");
    assert_eq!(&f[3..], &[1000.0; 5], "{f:?}");
}

#[test]
fn rate_limit_slews_the_force_at_the_limit() {
    // 200 kN/s at 1 kHz: 200 N per tick, so a 1000 N step takes 5 ticks.
    let f = step_response(|a| a.rate_limit = 2.0e5, 1000.0, 7);
    let want = [200.0, 400.0, 600.0, 800.0, 1000.0, 1000.0, 1000.0];
    for (k, (&got, &w)) in f.iter().zip(&want).enumerate() {
        assert!(
            (got - w).abs() < 1e-6,
            "tick {k}: {got} N, want {w} N ({f:?})"
        );
    }
}

#[test]
fn lag_is_first_order_with_its_time_constant() {
    // tau = 5 ms at dt = 1 ms: after k ticks F (1 − e^(−k dt/tau)), exactly (discrete step).
    let tau = 0.005;
    let f = step_response(|a| a.lag = tau, 1000.0, 20);
    for (k, &got) in f.iter().enumerate() {
        let want = 1000.0 * (1.0 - (-(k as f64 + 1.0) * 0.001 / tau).exp());
        assert!(
            (got - want).abs() < 1e-9,
            "tick {k}: {got} N, want {want} N"
        );
    }
    assert!(f[0] < 200.0 && f[19] > 980.0, "{f:?}");
}

/// A plant at 1 kHz with every actuator stage off, one command restoring active mode.
fn bare_plant(overrides: &[&str], set: impl FnOnce(&mut PlantParams)) -> (Plant, u16) {
    let mut o = vec!["hil.rate=\"1 kHz\""];
    o.extend_from_slice(overrides);
    let cfg = preset("tacrv-1972.toml", &o);
    let h = &cfg.hil;
    let mut params = h.plant.clone();
    params.resync_commands = 1;
    params.actuator.max_force = 1.0e5;
    params.actuator.command_force_limit = 1.0e5;
    params.actuator.rate_limit = 1.0e12;
    params.actuator.delay_ticks = 0;
    set(&mut params);
    let id = params.ids.damper_command;
    (Plant::new(cfg.model.clone(), h.integration, params), id)
}

#[test]
fn the_command_watchdog_expires_exactly_watchdog_periods_after_the_last_command() {
    for w in [1u32, 2, 7] {
        let (mut plant, id) = bare_plant(&[], |p| {
            p.actuator.lag = 0.0;
            p.watchdog_periods = w;
        });
        // Commands before ticks 0, 1, 2, then silence: the last one arrived at tick 2.
        for k in 0..3u8 {
            plant.on_frame(&damper_command(id, MODE_FORCE, k, 1000.0, 0.0));
            plant.tick();
            assert!(
                !plant.command_stale(),
                "w {w}: active from the first command"
            );
        }
        // Active while `now − 2 ≤ w`: ticks 3..=2+w, then passive from tick 3+w on.
        let active: Vec<bool> = (0..w + 3)
            .map(|_| {
                plant.tick();
                let on = !plant.command_stale();
                assert_eq!(
                    plant.applied().damper_force,
                    if on { 1000.0 } else { 0.0 },
                    "w {w}: the passive fallback applies no force"
                );
                on
            })
            .collect();
        let mut want = vec![true; w as usize];
        want.extend([false; 3]);
        assert_eq!(active, want, "watchdog {w} ticks");
        assert_eq!(plant.counters().watchdog_fallbacks, 1, "w {w}");
    }
}

#[test]
fn the_configured_lag_shapes_the_damping_coefficient_with_its_time_constant() {
    // Independent of the force-path test above: the lag comes from the config text
    // (`hil.actuator.lag`), and the stage is the brush-damping coefficient's.
    let coefficient = 1500.0;
    let run = |lag: &str| {
        let key = format!("hil.actuator.lag=\"{lag}\"");
        let (mut plant, id) = bare_plant(&[&key], |p| p.actuator.max_coefficient = 1.0e6);
        (0..12u8)
            .map(|k| {
                plant.on_frame(&damper_command(id, MODE_DAMPING, k, 0.0, coefficient));
                plant.tick();
                plant.applied().brush_damping.expect("damping mode")
            })
            .collect::<Vec<f64>>()
    };
    let target = run("0 s")[0];
    assert!((target - coefficient).abs() < 1.0, "{target}");
    let lagged = run("4 ms");
    // One time constant (4 ticks) reaches 1 − 1/e of the step, two 1 − 1/e².
    for (k, e) in [(3, 1.0f64), (7, 2.0)] {
        let want = target * (1.0 - (-e).exp());
        assert!(
            (lagged[k] - want).abs() < 1e-9 * target,
            "after {} ticks: {} of {target}, want {want}",
            k + 1,
            lagged[k]
        );
    }
}
