//! The window model in the offline commands: compare-rails and Monte Carlo over every case,
//! simulate and sweep with a one-span window equal to the report model, correlated rail
//! profiles.

use super::preset;
use collector_hil::model::IntegrationParameters;
use collector_hil::model::LOWER;
use collector_hil::model::rail::RailProfile;
use collector_hil::model::rail::irregularity::{Band, Psd, generate};
use collector_hil::units::MPH;
use std::sync::Arc;

#[test]
fn compare_rails_and_monte_carlo_run_every_case() {
    use collector_hil::offline::rails::{IrregularitySpec, compare, monte_carlo, standard_cases};
    let cfg = preset("tacrv-1972.toml", &[]);
    let integ = IntegrationParameters {
        dt: 2e-4,
        substeps: 2,
    };
    let cases = standard_cases(5, 1, 4, None, 1.5 * cfg.model.span);
    let speeds = [100.0 * MPH, 275.0 * MPH];
    let points = compare(&cfg.model, integ, &cases, &speeds, 1.0, 0.5, &|| {}).unwrap();
    assert_eq!(points.len(), cases.len() * speeds.len());
    // One collector on simply supported spans is the report model, so the driver must
    // give the same amplitudes for both.
    for v in speeds {
        let get = |name: &str| {
            points
                .iter()
                .find(|p| p.case == name && p.speed == v)
                .unwrap()
        };
        let (r, s) = (get("report"), get("simple"));
        assert!((r.rail_midspan_osc - s.rail_midspan_osc).abs() <= 1e-9 * r.rail_midspan_osc);
        assert!((r.brush[LOWER].std_n - s.brush[LOWER].std_n).abs() <= 1e-9 * r.brush[LOWER].std_n);
        assert!(get("continuous-2c").trailing_brush.is_some());
    }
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
    let mc = |seed| {
        monte_carlo(
            &cfg.model,
            integ,
            &cases[..2],
            &spec,
            &speeds,
            3,
            seed,
            0.5,
            0.25,
            &|| {},
        )
        .unwrap()
    };
    let a = mc(1);
    assert_eq!(a.len(), 2 * speeds.len());
    for p in &a {
        assert!(p.std_n.min <= p.std_n.median && p.std_n.median <= p.std_n.max);
        assert!(p.std_n.min < p.std_n.max, "seeds differ: {:?}", p.std_n);
    }
    assert_eq!(a, mc(1), "seeded");
}

/// Issue 11 through the commands' code paths: `simulate` and `sweep` with
/// `[rail_model] kind = "window"` (one span, no coupling, smooth rail, no heave) against
/// the report model. Stated bound: every time-series column within 1e-11 of that
/// column's largest magnitude, every sweep statistic within 1e-11 of its magnitude
/// (the model-level test above measures ≤ 7e-14; the CSV rounds to 7–10 digits, so
/// the CSV text is compared as numbers, not bytes).
#[test]
fn simulate_and_sweep_with_a_one_span_window_equal_the_report_model() {
    use collector_hil::model::SpeedProfile;
    use collector_hil::offline::simulate::{simulate, simulate_window};
    use collector_hil::offline::sweep::{sweep, sweep_window};
    let report = preset("tacrv-1972.toml", &[]);
    let window = preset("tacrv-1972.toml", &["rail_model.kind=window"]);
    assert!(report.rail_model.is_none());
    let setup = window.rail_model.clone().expect("window model selected");
    // A ramp through the collector and rail bands, across many span entries.
    let ramp = SpeedProfile::parse("time_s,speed_mph\n0,60\n2,290\n3,290\n").unwrap();
    let mut a = Vec::new();
    let mut b = Vec::new();
    let sa = simulate(&report.model, report.integration, &ramp, 3.0, Some(&mut a)).unwrap();
    let sb = simulate_window(
        &window.model,
        window.integration,
        &setup,
        &ramp,
        3.0,
        Some(&mut b),
    )
    .unwrap();
    assert_eq!(sa.steps, sb.steps);
    assert_eq!(sa.spans_entered, sb.spans_entered);
    assert!(sa.spans_entered > 50, "{}", sa.spans_entered);
    let (a, b) = (String::from_utf8(a).unwrap(), String::from_utf8(b).unwrap());
    let (la, lb): (Vec<&str>, Vec<&str>) = (a.lines().collect(), b.lines().collect());
    assert_eq!(la[0], lb[0], "same header");
    assert_eq!(la.len(), lb.len());
    let parse = |l: &str| -> Vec<f64> { l.split(',').map(|x| x.parse().unwrap()).collect() };
    let cols = la[0].split(',').count();
    let mut diff = vec![0.0f64; cols];
    let mut scale = vec![0.0f64; cols];
    for (x, y) in la[1..].iter().zip(&lb[1..]) {
        let (x, y) = (parse(x), parse(y));
        for c in 0..cols {
            diff[c] = diff[c].max((x[c] - y[c]).abs());
            scale[c] = scale[c].max(x[c].abs());
        }
    }
    for c in 0..cols {
        // One unit in the last printed digit is the CSV's own resolution.
        let printed = if la[1].split(',').nth(c).unwrap().contains('e') {
            1e-9 * scale[c]
        } else {
            1e-6
        };
        assert!(
            diff[c] <= (1e-11 * scale[c]).max(printed),
            "column {c} ({}): {} of {}",
            la[0].split(',').nth(c).unwrap(),
            diff[c],
            scale[c]
        );
    }
    let speeds: Vec<f64> = [60.0, 104.0, 180.0, 275.0]
        .iter()
        .map(|v| v * MPH)
        .collect();
    let pa = sweep(&report.model, report.integration, &speeds, 2.0, 1.0, &|| {});
    let pb = sweep_window(
        &window.model,
        window.integration,
        &setup,
        &speeds,
        2.0,
        1.0,
        &|| {},
    )
    .unwrap();
    for (x, y) in pa.iter().zip(&pb) {
        let pairs = [
            (x.collector_osc, y.collector_osc),
            (x.collector_dc, y.collector_dc),
            (x.collector_acc_osc, y.collector_acc_osc),
            (x.rail_midspan_osc[0], y.rail_midspan_osc[0]),
            (x.rail_midspan_dc[1], y.rail_midspan_dc[1]),
            (x.brush_min[0], y.brush_min[0]),
        ];
        for (u, v) in pairs {
            assert!(
                (u - v).abs() <= 1e-11 * u.abs().max(1e-12),
                "{u} vs {v} at {}",
                x.speed
            );
        }
    }
}

/// Correlated rails: each keeps the PSD, their sample correlation is ρ (fixed seeds,
/// 26 km of track in the 1–10 m band), ρ = 0 is the independent streams bit for bit and
/// ρ = 1 makes the rails equal.
#[test]
fn correlated_rail_profiles_have_the_asked_correlation_and_keep_the_psd() {
    use collector_hil::model::rail::IrregularitySpec;
    let spec = |correlation| IrregularitySpec {
        psd: Psd::FraClass(4),
        band: Band {
            min_wavelength: 1.0,
            max_wavelength: 10.0,
        },
        dx: 0.1,
        support_sigma: 0.0,
        correlation,
    };
    let heights = |rho: f64| -> [Vec<f64>; 2] {
        let [a, b] = spec(rho).profiles(3.81, 20_000.0, 7).unwrap();
        let grid = |p: Option<Arc<RailProfile>>| match &p.unwrap().track {
            Some(collector_hil::model::rail::irregularity::Track::Grid(g)) => g.heights.clone(),
            other => panic!("{other:?}"),
        };
        [grid(a), grid(b)]
    };
    let corr = |[a, b]: &[Vec<f64>; 2]| {
        let (mut ab, mut aa, mut bb) = (0.0, 0.0, 0.0);
        for (x, y) in a.iter().zip(b) {
            ab += x * y;
            aa += x * x;
            bb += y * y;
        }
        (ab / (aa * bb).sqrt(), aa / a.len() as f64)
    };
    let independent = heights(0.0);
    let (r0, var0) = corr(&independent);
    println!("ρ = 0: sample correlation {r0:.3}");
    assert!(r0.abs() < 0.1, "{r0}");
    for rho in [0.5, 0.9] {
        let h = heights(rho);
        let (r, var) = corr(&h);
        println!(
            "ρ = {rho}: sample correlation {r:.3}, variance ratio {:.3}",
            var / var0
        );
        assert!((r - rho).abs() < 0.1, "{rho}: {r}");
        // The variance (the PSD's integral) is kept: √ρ² + √(1−ρ)² = 1.
        assert!((var / var0 - 1.0).abs() < 0.2, "{}", var / var0);
    }
    let same = heights(1.0);
    assert_eq!(same[0], same[1]);
    // ρ = 0 is the generator's independent streams, unchanged.
    let plain = generate(
        &Psd::FraClass(4),
        spec(0.0).band,
        20_000.0,
        0.1,
        7u64.wrapping_mul(2),
    )
    .unwrap();
    assert_eq!(independent[0], plain.heights);
    assert!(spec(1.5).profiles(3.81, 10.0, 1).is_err());
}
