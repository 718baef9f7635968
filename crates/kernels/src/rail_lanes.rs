//! The window model's offline runs over lanes: up to [`LANES`] constant-speed runs of
//! one rail case (each with its own speed and rail profiles) advanced together by
//! [`WindowLanes`], for `sweep`, `compare-rails` and `monte-carlo`.
//!
//! A lane does the scalar [`WindowModel`](crate::model::rail::WindowModel)'s operations
//! for its run, and the statistics here are the scalar runners' per lane, so each
//! result equals `collector_hil::offline::rails::run_point` or
//! `collector_hil::offline::sweep::sweep_point_window` bit for bit (a test holds it
//! to that). On x86-64 the step is compiled for AVX2 and for AVX-512F and picked at run
//! time, as the report model's batch kernel is; an x86-64 without AVX2 takes the scalar
//! runners ([`available`]).

use std::sync::Arc;

use crate::model::rail::{
    LANES, RailError, RailProfile, RailSetup, VehicleHeave, WindowLanes, WindowParams,
};
use crate::model::{
    EitherLost, IntegrationParameters, LOWER, Lanes, ModelParams, Running, StepInputs,
};
use crate::rail_case::{RailCase, RailPoint};
use crate::window::{SweepPoint, SweepWindow, sweep_steps};
use crate::{Isa, isa};

/// Whether this CPU has a lane kernel ([`run_points`], [`sweep_points_window`]): not an
/// x86-64 without AVX2, which takes the scalar runners instead (the same numbers).
pub fn available() -> bool {
    isa().is_some()
}

/// One step of the lanes compiled for `isa`. Not inlined into the runs' loops: the two
/// runners share one copy of the step per instruction set (the step is most of this
/// crate's code; the statistics around it are a few lane operations per step).
#[inline]
fn step(isa: Isa, m: &mut WindowLanes, inputs: &[StepInputs], heave: &[VehicleHeave]) {
    match isa {
        // SAFETY: `isa()` found AVX-512F on this CPU.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx512 => unsafe { step_avx512(m, inputs, heave) },
        // SAFETY: `isa()` found AVX2 on this CPU.
        #[cfg(target_arch = "x86_64")]
        Isa::Avx2 => unsafe { step_avx2(m, inputs, heave) },
        #[cfg(not(target_arch = "x86_64"))]
        Isa::Baseline => step_baseline(m, inputs, heave),
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f")]
#[inline(never)]
fn step_avx512(m: &mut WindowLanes, inputs: &[StepInputs], heave: &[VehicleHeave]) {
    m.step_lanes(inputs, heave);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2")]
#[inline(never)]
fn step_avx2(m: &mut WindowLanes, inputs: &[StepInputs], heave: &[VehicleHeave]) {
    m.step_lanes(inputs, heave);
}

#[cfg(not(target_arch = "x86_64"))]
#[inline(never)]
fn step_baseline(m: &mut WindowLanes, inputs: &[StepInputs], heave: &[VehicleHeave]) {
    m.step_lanes(inputs, heave);
}

/// The lane kernel of this CPU; panics where [`available`] is false.
fn lane_isa() -> Isa {
    isa().expect("rail_lanes is called only where rail_lanes::available() holds")
}

/// One run's rail profiles.
pub type Profiles = [Option<Arc<RailProfile>>; 2];

/// Pad `xs` (1..=LANES entries) to `LANES` by repeating its last entry.
fn padded<X: Clone>(xs: &[X]) -> Vec<X> {
    assert!(!xs.is_empty() && xs.len() <= LANES, "1..={LANES} runs");
    (0..LANES)
        .map(|l| xs[l.min(xs.len() - 1)].clone())
        .collect()
}

/// `collector_hil::offline::rails::run_point` for up to [`LANES`] runs of `case` at once:
/// run `l` at `speeds[l]` over `profiles[l]` (one entry: the same for all). Call only
/// where [`available`] holds.
pub fn run_points(
    params: &ModelParams,
    case: &RailCase,
    integration: IntegrationParameters,
    speeds: &[f64],
    duration: f64,
    window: f64,
    profiles: &[Profiles],
) -> Result<Vec<RailPoint>, RailError> {
    let runs = speeds.len();
    let profiles = if profiles.len() == 1 {
        profiles.to_vec()
    } else {
        assert_eq!(profiles.len(), runs, "one set of profiles per run");
        padded(profiles)
    };
    let speeds = padded(speeds);
    let mut m =
        WindowLanes::new_lanes(params.clone(), case.window.clone(), integration, &profiles)?;
    let inputs: Vec<StepInputs> = speeds.iter().map(|&v| StepInputs::passive(v)).collect();
    let steps = (duration / integration.dt).round() as u64;
    let from = steps.saturating_sub((window / integration.dt).round() as u64);
    let two = case.window.second_collector.is_some();
    let stats = run_stats(lane_isa(), &mut m, &inputs, steps, from, two);
    Ok((0..runs)
        .map(|l| stats[l].point(&case.name, speeds[l], &case.window))
        .collect())
}

/// The statistics of one lane's run (the scalar runner's).
#[derive(Clone, Copy, Default)]
struct LaneStats {
    yc: Running,
    mid: Running,
    under_max: f64,
    brush: [Running; 2],
    trailing: [Running; 2],
    either: EitherLost,
    trailing_either: EitherLost,
}

impl LaneStats {
    fn point(&self, case: &str, speed: f64, w: &WindowParams) -> RailPoint {
        RailPoint {
            case: case.to_string(),
            speed,
            collector_osc: self.yc.half_range(),
            rail_midspan_osc: self.mid.half_range(),
            rail_under_max: self.under_max,
            brush: [
                self.brush[0].contact_summary(),
                self.brush[1].contact_summary(),
            ],
            contact_lost_either_percent: self.either.percent(),
            trailing_brush: w.second_collector.map(|_| {
                [
                    self.trailing[0].contact_summary(),
                    self.trailing[1].contact_summary(),
                ]
            }),
            trailing_contact_lost_either_percent: w
                .second_collector
                .map(|_| self.trailing_either.percent()),
        }
    }
}

/// The lanes' statistics over `steps` steps, from step `from` on.
fn run_stats(
    isa: Isa,
    m: &mut WindowLanes,
    inputs: &[StepInputs],
    steps: u64,
    from: u64,
    two: bool,
) -> [LaneStats; LANES] {
    let mut s = [LaneStats::default(); LANES];
    let heave = [VehicleHeave::default()];
    for k in 0..steps {
        step(isa, m, inputs, &heave);
        if k < from {
            continue;
        }
        let o = m.lane_outputs();
        for (l, s) in s.iter_mut().enumerate() {
            s.yc.push(o.disp[0].0[l]);
            s.mid.push(o.rail_midspan[LOWER].0[l]);
            s.under_max = s.under_max.max(o.rail_under[0][LOWER].0[l].abs());
            let lane = |c: usize| [0, 1].map(|i| o.brush_pressure[c][i].0[l]);
            s.either.push(lane(0));
            for i in 0..2 {
                s.brush[i].push(o.brush_pressure[0][i].0[l]);
                if two {
                    s.trailing[i].push(o.brush_pressure[1][i].0[l]);
                }
            }
            if two {
                s.trailing_either.push(lane(1));
            }
        }
    }
    s
}

/// `collector_hil::offline::sweep::sweep_point_window` for up to [`LANES`] speeds at once.
/// Call only where [`available`] holds.
pub fn sweep_points_window(
    params: &ModelParams,
    integration: IntegrationParameters,
    setup: &RailSetup,
    speeds: &[f64],
    duration: f64,
    window: f64,
) -> Result<Vec<SweepPoint>, RailError> {
    let runs = speeds.len();
    let speeds = padded(speeds);
    let profiles = speeds
        .iter()
        .map(|&v| {
            let length = setup.run_length(
                params.span,
                &crate::model::SpeedProfile::constant(v),
                duration,
            );
            setup.irregularity.profiles(params.span, length)
        })
        .collect::<Result<Vec<_>, _>>()?;
    let mut m =
        WindowLanes::new_lanes(params.clone(), setup.window.clone(), integration, &profiles)?;
    let (steps, first_measured) = sweep_steps(integration, duration, window);
    let inputs: Vec<StepInputs> = speeds.iter().map(|&v| StepInputs::passive(v)).collect();
    let w = sweep_stats(lane_isa(), &mut m, &inputs, setup, steps, first_measured);
    Ok((0..runs).map(|l| w.lane(l).point(speeds[l])).collect())
}

/// The lanes' sweep window over `steps` steps, measured from step `first` on.
fn sweep_stats(
    isa: Isa,
    m: &mut WindowLanes,
    inputs: &[StepInputs],
    setup: &RailSetup,
    steps: u64,
    first: u64,
) -> SweepWindow<Lanes<LANES>> {
    let mut w = SweepWindow::<Lanes<LANES>>::default();
    let dt = m.integration().dt;
    for k in 0..steps {
        let t = k as f64 * dt;
        step(isa, m, inputs, &[setup.heave_over(t, t + dt)]);
        if k >= first {
            let o = m.lane_outputs();
            w.push(o.disp[0], o.acc[0], o.rail_midspan, o.brush_pressure[0]);
        }
    }
    w
}
