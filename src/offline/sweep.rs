//! Speed sweeps (figs 9–11): constant-speed runs in parallel, through the batch
//! kernel where it applies; CSV output.

use std::io::Write;

use rayon::prelude::*;

use super::batch;
use super::window::{SweepPoint, SweepWindow, sweep_steps};
use crate::model::rail::{LANES, RailError, RailSetup, WindowModel};
use crate::model::{
    ContactModel, IntegrationParameters, Model, ModelParams, SpeedProfile, StepInputs,
};

/// Simulate `duration` s at constant `speed`, measuring over the last `window` s.
pub fn sweep_point(
    params: &ModelParams,
    integration: IntegrationParameters,
    speed: f64,
    duration: f64,
    window: f64,
) -> SweepPoint {
    crate::dispatch_modes!(
        params.modes,
        sweep_point_n(params, integration, speed, duration, window)
    )
}

fn sweep_point_n<const N: usize>(
    params: &ModelParams,
    integration: IntegrationParameters,
    speed: f64,
    duration: f64,
    window: f64,
) -> SweepPoint {
    let mut model = Model::<N>::new(params.clone(), integration);
    let (steps, first_measured) = sweep_steps(integration, duration, window);
    let inputs = StepInputs::passive(speed);
    let mut w = SweepWindow::default();
    for k in 0..steps {
        model.step(&inputs);
        if k >= first_measured {
            let o = model.outputs();
            w.push(
                o.collector_disp,
                o.collector_acc,
                o.rail_midspan,
                o.brush_pressure,
            );
        }
    }
    w.point(speed)
}

/// Run a sweep over `speeds` in parallel; `progress` is called once per finished speed.
pub fn sweep(
    params: &ModelParams,
    integration: IntegrationParameters,
    speeds: &[f64],
    duration: f64,
    window: f64,
    progress: &(dyn Fn() + Sync),
) -> Vec<SweepPoint> {
    if !batch::fits(params, integration, speeds) {
        return speeds
            .par_iter()
            .map(|&v| {
                let p = sweep_point(params, integration, v, duration, window);
                progress();
                p
            })
            .collect();
    }
    let one_sided = params.contact != ContactModel::Linear;
    speeds
        .par_chunks(batch::LANES)
        .flat_map_iter(|chunk| {
            let points = batch::sweep_chunk(params, integration, chunk, duration, window);
            let points: Vec<SweepPoint> = points
                .into_iter()
                .map(|(p, touched)| {
                    // One-sided contact: the linear lane is the one-sided run where no
                    // brush reached zero pressure; the others run the scalar model.
                    if one_sided && touched {
                        sweep_point(params, integration, p.speed, duration, window)
                    } else {
                        p
                    }
                })
                .collect();
            chunk.iter().for_each(|_| progress());
            points
        })
        .collect()
}

/// As [`sweep_point`], with the window model of `setup` (the lead collector's outputs).
pub fn sweep_point_window(
    params: &ModelParams,
    integration: IntegrationParameters,
    setup: &RailSetup,
    speed: f64,
    duration: f64,
    window: f64,
) -> Result<SweepPoint, RailError> {
    let model = WindowModel::new(
        params.clone(),
        setup.window.clone(),
        integration,
        [None, None],
    )?;
    sweep_point_from(model, setup, speed, duration, window)
}

/// As [`sweep_point_window`] from a model at its initial state without profiles (built
/// once and cloned per speed: a long continuous window's eigenproblem costs more than a
/// short run); the profiles for this speed's run length are generated here.
pub fn sweep_point_from(
    mut model: WindowModel,
    setup: &RailSetup,
    speed: f64,
    duration: f64,
    window: f64,
) -> Result<SweepPoint, RailError> {
    let integration = model.integration();
    let params = model.params();
    let length = setup.run_length(params.span, &SpeedProfile::constant(speed), duration);
    let profiles = setup.irregularity.profiles(params.span, length)?;
    if profiles.iter().any(Option::is_some) {
        model.set_profiles(profiles);
    }
    let (steps, first_measured) = sweep_steps(integration, duration, window);
    let inputs = StepInputs::passive(speed);
    let mut w = SweepWindow::default();
    let dt = integration.dt;
    for k in 0..steps {
        let t = k as f64 * dt;
        model.step(&inputs, setup.heave_over(t, t + dt));
        if k >= first_measured {
            let o = &model.outputs().lead;
            w.push(
                o.collector_disp,
                o.collector_acc,
                o.rail_midspan,
                o.brush_pressure,
            );
        }
    }
    Ok(w.point(speed))
}

/// As [`sweep`], with the window model of `setup`, in parallel over lanes of speeds
/// ([`super::rail_lanes`]: each point equal to [`sweep_point_window`]'s).
pub fn sweep_window(
    params: &ModelParams,
    integration: IntegrationParameters,
    setup: &RailSetup,
    speeds: &[f64],
    duration: f64,
    window: f64,
    progress: &(dyn Fn() + Sync),
) -> Result<Vec<SweepPoint>, RailError> {
    setup.window.validate(params)?;
    let runs = speeds
        .par_chunks(LANES)
        .map(|v| {
            let p = if super::rail_lanes::available() {
                super::rail_lanes::sweep_points_window(
                    params,
                    integration,
                    setup,
                    v,
                    duration,
                    window,
                )
            } else {
                v.iter()
                    .map(|&s| sweep_point_window(params, integration, setup, s, duration, window))
                    .collect()
            };
            v.iter().for_each(|_| progress());
            p
        })
        .collect::<Result<Vec<_>, _>>()?;
    Ok(runs.into_iter().flatten().collect())
}

/// Column names of a sweep CSV in the report's units.
pub const SWEEP_HEADER_REPORT: &str = "speed_mph,collector_osc_in,collector_dc_in,collector_acc_osc_g,\
rail_upper_midspan_osc_in,rail_lower_midspan_osc_in,rail_upper_midspan_dc_in,rail_lower_midspan_dc_in,\
brush_upper_min_lbf,brush_lower_min_lbf,\
contact_lost_upper_percent,contact_lost_lower_percent,contact_lost_either_percent";

/// Column names of a sweep CSV in SI.
pub const SWEEP_HEADER_SI: &str = "speed_m_per_s,collector_osc_m,collector_dc_m,collector_acc_osc_m_per_s2,\
rail_upper_midspan_osc_m,rail_lower_midspan_osc_m,rail_upper_midspan_dc_m,rail_lower_midspan_dc_m,\
brush_upper_min_n,brush_lower_min_n,\
contact_lost_upper_percent,contact_lost_lower_percent,contact_lost_either_percent";

/// Write sweep points as CSV, in report units (`si = false`) or SI.
pub fn write_sweep_csv(w: &mut dyn Write, points: &[SweepPoint], si: bool) -> std::io::Result<()> {
    use crate::units::{G, INCH, LBF, MPH};
    let (lv, ll, la, lf) = if si {
        (1.0, 1.0, 1.0, 1.0)
    } else {
        (MPH, INCH, G, LBF)
    };
    writeln!(
        w,
        "{}",
        if si {
            SWEEP_HEADER_SI
        } else {
            SWEEP_HEADER_REPORT
        }
    )?;
    for p in points {
        writeln!(
            w,
            "{:.4},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.6e},{:.4},{:.4},{:.3},{:.3},{:.3}",
            p.speed / lv,
            p.collector_osc / ll,
            p.collector_dc / ll,
            p.collector_acc_osc / la,
            p.rail_midspan_osc[0] / ll,
            p.rail_midspan_osc[1] / ll,
            p.rail_midspan_dc[0] / ll,
            p.rail_midspan_dc[1] / ll,
            p.brush_min[0] / lf,
            p.brush_min[1] / lf,
            p.contact_lost_upper_percent,
            p.contact_lost_lower_percent,
            p.contact_lost_either_percent
        )?;
    }
    Ok(())
}
