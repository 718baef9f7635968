//! Issue 19 §3: a Monte Carlo split into parts (speeds, seeds) and joined equals the
//! single run bit for bit, and the rail options refuse what the commands refuse.

use collector_hil::model::IntegrationParameters;
use collector_hil::model::rail::irregularity::{Band, Psd};
use collector_hil::offline::rail_setup::{self, WindowOptions};
use collector_hil::offline::rails::{
    IrregularitySpec, monte_carlo, monte_carlo_bands, monte_carlo_samples,
};
use collector_hil::units::MPH;

use super::preset;

#[test]
fn monte_carlo_over_parts_of_speeds_and_seeds_equals_the_whole() {
    let cfg = preset("tacrv-1972.toml", &[]);
    let integ = IntegrationParameters {
        dt: 2e-4,
        substeps: 2,
    };
    let cases = rail_setup::cases(
        &cfg.model,
        None,
        &WindowOptions {
            behind: Some(4),
            ahead: Some(1),
            elements_per_span: Some(4),
            ..WindowOptions::default()
        },
        &["simple", "continuous"],
    )
    .unwrap();
    let spec = IrregularitySpec {
        psd: Psd::FraClass(6),
        band: Band {
            min_wavelength: 1.0,
            max_wavelength: 60.0,
        },
        dx: 0.1,
        support_sigma: 1e-4,
        correlation: 0.0,
    };
    // 3 speeds × 5 seeds = 15 runs per case: lanes of 8 straddle speeds, so a part sees
    // other lane neighbours than the whole does.
    let speeds = [80.0 * MPH, 150.0 * MPH, 275.0 * MPH];
    let (duration, window) = (0.4, 0.2);
    let whole = monte_carlo(
        &cfg.model,
        integ,
        &cases,
        &spec,
        &speeds,
        5,
        7,
        duration,
        window,
        &|| {},
    )
    .unwrap();
    let part = |v: &[f64], seeds, first| {
        monte_carlo_samples(
            &cfg.model,
            integ,
            &cases,
            &spec,
            v,
            seeds,
            first,
            duration,
            window,
            &|| {},
        )
        .unwrap()
    };
    // Speed 1 alone; speeds 0 and 2 each with seeds split 2 + 3.
    let joined = part(&speeds, 5, 7);
    assert_eq!(monte_carlo_bands(&joined), whole, "samples of the whole");
    let mut parts = Vec::new();
    for (c, case) in cases.iter().enumerate() {
        for (k, &v) in speeds.iter().enumerate() {
            let one = std::slice::from_ref(&cases[c]);
            let run = |seeds, first| {
                monte_carlo_samples(
                    &cfg.model,
                    integ,
                    one,
                    &spec,
                    &[v],
                    seeds,
                    first,
                    duration,
                    window,
                    &|| {},
                )
                .unwrap()
            };
            if k == 1 {
                parts.extend(run(5, 7));
            } else {
                // Later seeds first: the bands must not depend on the order.
                parts.extend(run(3, 9));
                parts.extend(run(2, 7));
            }
            assert_eq!(parts.last().unwrap().case, case.name);
        }
    }
    assert_eq!(monte_carlo_bands(&parts), whole, "joined parts");
    assert_eq!(whole[1].seeds, 5);
}

#[test]
fn rail_options_refuse_with_the_flag_named() {
    let cfg = preset("tacrv-1972.toml", &[]);
    let err = |w: WindowOptions, names: &[&str]| {
        rail_setup::cases(&cfg.model, None, &w, names)
            .unwrap_err()
            .to_string()
    };
    assert!(err(WindowOptions::default(), &["nope"]).contains("case `nope`"));
    let far = WindowOptions {
        behind: Some(2),
        spacing: Some(10.0 * cfg.model.span),
        ..WindowOptions::default()
    };
    assert!(err(far, &["simple-2c"]).starts_with("--spacing"));
    let e = rail_setup::rail_speeds(1.0, 1e6, 1e-3, 10.0, 2.0).unwrap_err();
    assert!(e.to_string().starts_with("--step: gives"), "{e}");
    let e = rail_setup::rail_speeds(1.0, f64::NAN, 1.0, 10.0, 2.0).unwrap_err();
    assert!(e.to_string().starts_with("--step"), "{e}");
    assert!(rail_setup::rail_speeds(2.0, 1.0, 1.0, 10.0, 2.0).is_err());
    assert!(rail_setup::rail_speeds(1.0, 2.0, 1.0, 1.0, 2.0).is_err());
    assert_eq!(
        rail_setup::rail_speeds(1.0, 3.0, 1.0, 1.0, 0.5).unwrap(),
        [1.0, 2.0, 3.0]
    );
    assert!(rail_setup::parse_psd("fra-7").is_err());
    assert!(rail_setup::parse_psd("power-law:1e-6,1").is_err());
    assert!(rail_setup::check_correlation(f64::NAN).is_err());
}
