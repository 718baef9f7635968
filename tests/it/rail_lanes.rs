//! The window model over lanes (issue 18): every lane of `WindowLanes` equals the
//! scalar `WindowModel` for its run bit for bit, on simply supported and continuous
//! rail, with joints, a second collector, rough rail per lane and a convective term;
//! and the offline runners over lanes equal the scalar runners.

use std::sync::Arc;

use collector_hil::model::rail::irregularity::{Band, Psd, Track, generate};
use collector_hil::model::rail::{
    LANES, RailProfile, RailSetup, SupportKind, VehicleHeave, WindowLanes, WindowModel,
    WindowParams,
};
use collector_hil::model::{IntegrationParameters, ModelParams, StepInputs};
use collector_hil::offline::rail_lanes::{run_points, sweep_points_window};
use collector_hil::offline::rails::{RailCase, run_point, run_runs};
use collector_hil::offline::sweep::sweep_point_window;
use collector_hil::units::MPH;

use super::preset;

type Profiles = [Option<Arc<RailProfile>>; 2];

fn rough(seed: u64) -> Profiles {
    let band = Band {
        min_wavelength: 0.5,
        max_wavelength: 30.0,
    };
    let p = |s| {
        Some(Arc::new(RailProfile {
            track: Some(Track::Grid(
                generate(&Psd::FraClass(6), band, 400.0, 0.05, s).unwrap(),
            )),
            scatter: None,
        }))
    };
    [p(2 * seed), p(2 * seed + 1)]
}

/// Speeds that cross supports at different substeps (and one that stands still).
fn speeds() -> [f64; LANES] {
    [
        0.0,
        35.0 * MPH,
        101.3 * MPH,
        150.0 * MPH,
        151.0 * MPH,
        222.2 * MPH,
        275.0 * MPH,
        300.0 * MPH,
    ]
}

fn windows(span: f64) -> Vec<(&'static str, WindowParams)> {
    let w = |support, second| WindowParams {
        support,
        spans_behind: 3,
        spans_ahead: 2,
        elements_per_span: 4,
        second_collector: second,
        ..WindowParams::report()
    };
    vec![
        ("simple", w(SupportKind::SimplySupported, None)),
        (
            "simple-2c",
            w(SupportKind::SimplySupported, Some(1.7 * span)),
        ),
        ("continuous", w(SupportKind::Continuous, None)),
        (
            "continuous-2c-joints",
            WindowParams {
                joint_every: Some(3),
                suspension_stiffness: 2e4,
                // A second collector on continuous rail stays 3 spans from the rear end.
                spans_behind: 6,
                ..w(SupportKind::Continuous, Some(2.5 * span))
            },
        ),
    ]
}

fn lanes_equal_scalar(params: &ModelParams, rough_rail: bool) {
    let integ = IntegrationParameters {
        dt: 5e-4,
        substeps: 3,
    };
    let v = speeds();
    let profiles: Vec<Profiles> = (0..LANES as u64)
        .map(|l| if rough_rail { rough(l) } else { [None, None] })
        .collect();
    for (name, w) in windows(params.span) {
        let mut lanes =
            WindowLanes::new_lanes(params.clone(), w.clone(), integ, &profiles).unwrap();
        let mut scalar: Vec<WindowModel> = (0..LANES)
            .map(|l| {
                WindowModel::new(params.clone(), w.clone(), integ, profiles[l].clone()).unwrap()
            })
            .collect();
        let inputs: Vec<StepInputs> = v
            .iter()
            .enumerate()
            .map(|(l, &s)| StepInputs {
                speed: s,
                damper_force: 10.0 * l as f64,
                brush_damping: (l % 2 == 1).then_some(50.0 * l as f64),
            })
            .collect();
        let heave: Vec<VehicleHeave> = (0..LANES)
            .map(|l| VehicleHeave {
                disp: 1e-4 * l as f64,
                vel: -1e-3 * l as f64,
            })
            .collect();
        let mut shifts = 0;
        for step in 0..1500 {
            lanes.step_lanes(&inputs, &heave);
            for (l, m) in scalar.iter_mut().enumerate() {
                m.step(&inputs[l], heave[l]);
                let want = m.outputs();
                shifts += usize::from(want.lead.span_entered);
                let got = lanes.lane_window_outputs(l, v[l]);
                assert_eq!(
                    &got,
                    want,
                    "{name}, lane {l} ({:.1} mph), step {step}",
                    v[l] / MPH
                );
            }
        }
        assert!(shifts > 100, "{name}: the window moved ({shifts} shifts)");
    }
}

#[test]
fn every_lane_equals_the_scalar_window_model_bit_for_bit() {
    let cfg = preset("tacrv-1972.toml", &["rails.modes=2"]);
    lanes_equal_scalar(&cfg.model, false);
}

#[test]
fn every_lane_equals_the_scalar_model_on_rough_rail_with_the_convective_term() {
    let mut cfg = preset("tacrv-1972.toml", &["rails.modes=2"]);
    cfg.model.convective_term = true;
    lanes_equal_scalar(&cfg.model, true);
}

#[test]
fn the_offline_runners_over_lanes_equal_the_scalar_runners() {
    let cfg = preset("tacrv-1972.toml", &[]);
    let p = &cfg.model;
    let integ = IntegrationParameters {
        dt: 2e-4,
        substeps: 2,
    };
    // Five runs: the lanes past them are padding and must not leak into the results.
    let v = &speeds()[1..6];
    for (name, w) in windows(p.span) {
        let case = RailCase {
            name: name.into(),
            window: w.clone(),
        };
        let profiles: Vec<Profiles> = (0..v.len() as u64).map(rough).collect();
        let got = run_points(p, &case, integ, v, 0.6, 0.3, &profiles).unwrap();
        assert_eq!(got.len(), v.len());
        for (l, &s) in v.iter().enumerate() {
            let want = run_point(p, &case, integ, s, 0.6, 0.3, profiles[l].clone()).unwrap();
            assert_eq!(got[l], want, "{name} at {:.1} mph", s / MPH);
        }
        let setup = RailSetup {
            window: w,
            ..RailSetup::report()
        };
        let got = sweep_points_window(p, integ, &setup, v, 0.6, 0.3).unwrap();
        for (l, &s) in v.iter().enumerate() {
            let want = sweep_point_window(p, integ, &setup, s, 0.6, 0.3).unwrap();
            assert_eq!(got[l], want, "sweep, {name} at {:.1} mph", s / MPH);
        }
    }
}

#[test]
fn the_scalar_fallback_of_the_runners_gives_the_lanes_numbers() {
    // An x86-64 without AVX2 has no lane kernel and runs `run_point` run by run.
    let cfg = preset("tacrv-1972.toml", &[]);
    let p = &cfg.model;
    let integ = IntegrationParameters {
        dt: 2e-4,
        substeps: 2,
    };
    let v = &speeds()[2..5];
    let (name, w) = windows(p.span).swap_remove(1);
    let case = RailCase {
        name: name.into(),
        window: w,
    };
    let own: Vec<Profiles> = (0..v.len() as u64).map(rough).collect();
    for profiles in [own, vec![rough(9)]] {
        let lanes = run_runs(true, p, &case, integ, v, 0.6, 0.3, &profiles).unwrap();
        let scalar = run_runs(false, p, &case, integ, v, 0.6, 0.3, &profiles).unwrap();
        assert_eq!(scalar.len(), v.len());
        assert_eq!(lanes, scalar, "{} set(s) of profiles", profiles.len());
    }
}
