//! Issue 26 §3, one definition of contact loss: for the same run, `simulate`'s summary,
//! `sweep`'s CSV, `compare-rails`' CSV and a Monte Carlo run give the same per-brush
//! shares of steps with contact lost and the same share with either brush lost (one or
//! both: not the larger of the two per-brush shares, nor their sum).

use std::collections::HashMap;

use collector_hil::model::rail::IrregularitySpec;
use collector_hil::model::rail::irregularity::{Band, Psd};
use collector_hil::model::{LOWER, SpeedProfile, UPPER};
use collector_hil::offline::rails::{
    self, RailCase, compare, monte_carlo_samples, run_point, write_compare_csv,
};
use collector_hil::offline::simulate::{RunSummary, simulate, simulate_window};
use collector_hil::offline::sweep::{
    sweep, sweep_point, sweep_point_window, sweep_window, write_sweep_csv,
};
use collector_hil::offline::window::SweepPoint;
use collector_hil::units::MPH;

use super::preset;

/// Table 1's undamped collector at its n = 2 resonance: both brushes lose contact, not
/// always at the same steps.
const SPEED: f64 = 52.5 * MPH;
/// The whole run is the measured window: `simulate` summarises every step.
const DURATION: f64 = 4.0;

/// The rows of a CSV text, each by column name.
fn rows(csv: &str) -> Vec<HashMap<String, String>> {
    let mut lines = csv.lines();
    let names: Vec<&str> = lines.next().unwrap().split(',').collect();
    lines
        .map(|l| {
            names
                .iter()
                .zip(l.split(','))
                .map(|(n, v)| (n.to_string(), v.to_string()))
                .collect()
        })
        .collect()
}

/// (upper, lower, either) of a run summary.
fn of_summary(s: &RunSummary) -> [f64; 3] {
    [
        s.brush_upper.contact_lost_percent,
        s.brush_lower.contact_lost_percent,
        s.contact_lost_either_percent,
    ]
}

fn of_sweep(p: &SweepPoint) -> [f64; 3] {
    [
        p.contact_lost_upper_percent,
        p.contact_lost_lower_percent,
        p.contact_lost_either_percent,
    ]
}

/// The three contact-loss cells of a CSV row (`prefix` "" or "trailing_"), as printed.
fn cells(row: &HashMap<String, String>, prefix: &str) -> [String; 3] {
    ["upper", "lower", "either"].map(|b| {
        let k = format!("{prefix}contact_lost_{b}_percent");
        row.get(&k)
            .unwrap_or_else(|| panic!("no column {k}"))
            .clone()
    })
}

fn printed(x: [f64; 3]) -> [String; 3] {
    x.map(|v| format!("{v:.3}"))
}

/// The figures must show the two definitions apart, or the test holds nothing.
fn assert_either_is_its_own_figure(x: [f64; 3], what: &str) {
    let [u, l, e] = x;
    assert!(
        u > 0.0 && l > 0.0,
        "{what}: both brushes lose contact: {x:?}"
    );
    // At most the sum (each share is rounded on its own: allow the last bit).
    assert!(
        e > u.max(l) && e <= (u + l) * (1.0 + 1e-12),
        "{what}: either {e} vs {u}, {l}"
    );
}

#[test]
fn simulate_and_sweep_give_the_same_contact_loss_per_brush_and_either() {
    let cfg = preset("tacrv-1972.toml", &[]);
    let profile = SpeedProfile::constant(SPEED);
    let s = simulate(&cfg.model, cfg.integration, &profile, DURATION, None).unwrap();
    let want = of_summary(&s);
    assert_either_is_its_own_figure(want, "simulate");
    // The sweep measured over the whole run: scalar and batch kernel, bit for bit.
    let scalar = sweep_point(&cfg.model, cfg.integration, SPEED, DURATION, DURATION);
    let batch = sweep(
        &cfg.model,
        cfg.integration,
        &[SPEED, 60.0 * MPH],
        DURATION,
        DURATION,
        &|| {},
    );
    assert_eq!(of_sweep(&scalar), want, "sweep_point vs simulate");
    assert_eq!(of_sweep(&batch[0]), want, "batch sweep vs simulate");
    for si in [false, true] {
        let mut csv = Vec::new();
        write_sweep_csv(&mut csv, &batch, si).unwrap();
        let r = rows(std::str::from_utf8(&csv).unwrap());
        assert_eq!(cells(&r[0], ""), printed(want), "sweep.csv (si {si})");
    }
}

#[test]
fn the_window_model_gives_the_same_contact_loss_in_simulate_sweep_compare_and_monte_carlo() {
    let cfg = preset("tacrv-1972.toml", &["rail_model.kind=window"]);
    let setup = cfg.rail_model.clone().expect("window model");
    let (params, integration) = (&cfg.model, cfg.integration);
    let profile = SpeedProfile::constant(SPEED);
    let s = simulate_window(params, integration, &setup, &profile, DURATION, None).unwrap();
    let want = of_summary(&s);
    assert_either_is_its_own_figure(want, "simulate (window model)");
    // sweep: the scalar run and the lanes.
    let scalar = sweep_point_window(params, integration, &setup, SPEED, DURATION, DURATION);
    assert_eq!(of_sweep(&scalar.unwrap()), want, "sweep_point_window");
    let lanes = sweep_window(
        params,
        integration,
        &setup,
        &[SPEED, 60.0 * MPH],
        DURATION,
        DURATION,
        &|| {},
    )
    .unwrap();
    assert_eq!(of_sweep(&lanes[0]), want, "sweep_window");
    // compare-rails on the config's window: the scalar run, the lanes and the CSV.
    let case = RailCase {
        name: "config".into(),
        window: setup.window.clone(),
    };
    let p = run_point(
        params,
        &case,
        integration,
        SPEED,
        DURATION,
        DURATION,
        [None, None],
    );
    let p = p.unwrap();
    let of_point = |p: &rails::RailPoint| {
        [
            p.brush[UPPER].contact_lost_percent,
            p.brush[LOWER].contact_lost_percent,
            p.contact_lost_either_percent,
        ]
    };
    assert_eq!(of_point(&p), want, "run_point");
    let cases = [case.clone()];
    let all = compare(
        params,
        integration,
        &cases,
        &[SPEED, 60.0 * MPH],
        DURATION,
        DURATION,
        &|| {},
    )
    .unwrap();
    assert_eq!(all[0], p, "compare (lanes) vs run_point");
    let mut csv = Vec::new();
    write_compare_csv(&mut csv, &all).unwrap();
    let r = rows(std::str::from_utf8(&csv).unwrap());
    assert_eq!(cells(&r[0], ""), printed(want), "compare.csv");
    assert_eq!(cells(&r[0], "trailing_"), [""; 3].map(String::from));
}

#[test]
fn a_monte_carlo_run_gives_compare_rails_figures_for_its_track() {
    let cfg = preset("tacrv-1972.toml", &["rail_model.kind=window"]);
    let (params, integration) = (&cfg.model, cfg.integration);
    let case = RailCase {
        name: "config".into(),
        window: cfg.rail_model.clone().expect("window model").window,
    };
    let spec = IrregularitySpec {
        psd: Psd::FraClass(6),
        band: Band {
            min_wavelength: 1.0,
            max_wavelength: 100.0,
        },
        dx: 0.1,
        support_sigma: 0.0,
        correlation: 0.99,
    };
    let seed = 7;
    let mc = monte_carlo_samples(
        params,
        integration,
        std::slice::from_ref(&case),
        &spec,
        &[SPEED],
        1,
        seed,
        DURATION,
        DURATION,
        &|| {},
    )
    .unwrap();
    let m = &mc[0];
    // The track monte_carlo_samples draws for this run (its length: the distance run,
    // plus the second collector's spacing, here none, plus two spans).
    let length = SPEED * DURATION + 2.0 * params.span;
    let profiles = spec.profiles(params.span, length, seed).unwrap();
    let p = run_point(
        params,
        &case,
        integration,
        SPEED,
        DURATION,
        DURATION,
        profiles,
    )
    .unwrap();
    let want = [
        p.brush[UPPER].contact_lost_percent,
        p.brush[LOWER].contact_lost_percent,
        p.contact_lost_either_percent,
    ];
    assert_either_is_its_own_figure(want, "compare-rails' run of the Monte Carlo track");
    let got = [
        m.contact_lost_upper_percent,
        m.contact_lost_lower_percent,
        m.contact_lost_either_percent,
    ];
    assert_eq!(got, want, "monte-carlo sample vs run_point");
    assert_eq!(m.std_n, p.worst_brush().std_n, "the same run");
}

#[test]
fn compare_rails_gives_the_trailing_collector_its_own_three_figures() {
    let cfg = preset("tacrv-1972.toml", &["rail_model.kind=window"]);
    let mut window = cfg.rail_model.expect("window model").window;
    window.spans_behind = 3;
    window.second_collector = Some(2.5 * cfg.model.span);
    let case = RailCase {
        name: "two".into(),
        window,
    };
    let p = run_point(
        &cfg.model,
        &case,
        cfg.integration,
        SPEED,
        DURATION,
        DURATION,
        [None, None],
    )
    .unwrap();
    let t = p.trailing_brush.expect("second collector");
    let either = p
        .trailing_contact_lost_either_percent
        .expect("second collector");
    let x = [
        t[UPPER].contact_lost_percent,
        t[LOWER].contact_lost_percent,
        either,
    ];
    assert_either_is_its_own_figure(x, "trailing collector");
    let mut csv = Vec::new();
    write_compare_csv(&mut csv, &[p]).unwrap();
    let r = rows(std::str::from_utf8(&csv).unwrap());
    assert_eq!(cells(&r[0], "trailing_"), printed(x));
}

#[test]
fn replay_statistics_give_both_brushes_and_either() {
    use collector_hil::hil::replay::{RunStats, TracePoint};
    let tick = |upper: f64, lower: f64| TracePoint {
        time_s: 0.0,
        speed_m_per_s: 0.0,
        collector_disp_m: 0.0,
        brush_n: [upper, lower],
        applied_force_n: 0.0,
    };
    let trace = [
        tick(10.0, 10.0),
        tick(0.0, 10.0),
        tick(-1.0, -1.0),
        tick(10.0, -2.0),
    ];
    let s = RunStats::of(&trace);
    let x = [
        s.contact[UPPER].contact_lost_percent,
        s.contact[LOWER].contact_lost_percent,
        s.contact_lost_either_percent,
    ];
    // A tick with both brushes off counts once for either.
    assert_eq!(x, [50.0, 50.0, 75.0]);
}
