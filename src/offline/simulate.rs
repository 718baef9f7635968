//! Offline runs: one simulation to a CSV time series, and a speed sweep (figs 9–11).

use std::io::Write;

use serde::Serialize;

use crate::model::IntegrationParameters;
use crate::model::SpeedProfile;
use crate::model::rail::{CollectorOutputs, RailError, RailSetup, WindowModel, WindowOutputs};
use crate::model::{ContactSummary, Running};
use crate::model::{LOWER, Model, ModelParams, Outputs, StepInputs, UPPER};

/// The CSV header of a time series, SI with units in the names.
pub const TIME_SERIES_HEADER: &str = "time_s,position_m,speed_m_per_s,span_index,span_phase,\
collector_disp_m,collector_vel_m_per_s,collector_acc_m_per_s2,\
rail_upper_under_m,rail_lower_under_m,rail_upper_midspan_m,rail_lower_midspan_m,\
brush_upper_pressure_n,brush_lower_pressure_n,contact_lost_upper,contact_lost_lower,\
brush_upper_gap_m,brush_lower_gap_m";

/// Extra columns of a window-model time series with a second collector.
pub const TRAILING_HEADER: &str = ",trailing_position_m,trailing_collector_disp_m,\
trailing_rail_upper_under_m,trailing_rail_lower_under_m,\
trailing_brush_upper_pressure_n,trailing_brush_lower_pressure_n";

/// One CSV row for `o`.
pub fn write_row(w: &mut dyn Write, o: &Outputs) -> std::io::Result<()> {
    write_cells(w, o)?;
    writeln!(w)
}

fn write_trailing(w: &mut dyn Write, t: &CollectorOutputs) -> std::io::Result<()> {
    write!(
        w,
        ",{:.6},{:.9e},{:.9e},{:.9e},{:.6},{:.6}",
        t.position,
        t.disp,
        t.rail_under[UPPER],
        t.rail_under[LOWER],
        t.brush_pressure[UPPER],
        t.brush_pressure[LOWER]
    )
}

/// One row of a time series: the report columns, then the trailing collector's.
fn write_outputs(w: &mut dyn Write, o: &WindowOutputs) -> std::io::Result<()> {
    write_cells(w, &o.lead)?;
    if let Some(t) = &o.trailing {
        write_trailing(w, t)?;
    }
    writeln!(w)
}

fn write_cells(w: &mut dyn Write, o: &Outputs) -> std::io::Result<()> {
    write!(
        w,
        "{:.7},{:.6},{:.6},{},{:.6},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.9e},{:.6},{:.6},{},{},{:.9e},{:.9e}",
        o.time,
        o.position,
        o.speed,
        o.span_index,
        o.span_phase,
        o.collector_disp,
        o.collector_vel,
        o.collector_acc,
        o.rail_under[UPPER],
        o.rail_under[LOWER],
        o.rail_midspan[UPPER],
        o.rail_midspan[LOWER],
        o.brush_pressure[UPPER],
        o.brush_pressure[LOWER],
        o.contact_lost(UPPER) as u8,
        o.contact_lost(LOWER) as u8,
        o.brush_gap[UPPER],
        o.brush_gap[LOWER]
    )
}

/// What a single run reports at the end.
#[derive(Clone, Debug, Serialize, PartialEq)]
pub struct RunSummary {
    /// Steps taken.
    pub steps: u64,
    /// Simulated time, s.
    pub duration_s: f64,
    /// Spans entered.
    pub spans_entered: u64,
    /// Mean collector displacement, m.
    pub collector_dc_m: f64,
    /// Half peak-to-peak collector displacement, m.
    pub collector_osc_m: f64,
    /// Mean of the collector displacement relative to the midpoint between the rails under it, m.
    pub collector_rel_dc_m: f64,
    /// Mean rail displacement under the collector, m (upper, lower).
    pub rail_under_dc_m: [f64; 2],
    /// Upper brush contact pressure.
    pub brush_upper: ContactSummary,
    /// Lower brush contact pressure.
    pub brush_lower: ContactSummary,
    /// Steps with contact lost at either brush, %: the "either" figure every command
    /// gives beside the per-brush ones.
    pub contact_lost_either_percent: f64,
    /// Contact losses at either brush (runs of steps with either brush lost).
    pub losses_either: u64,
    /// The longest loss at either brush, s.
    pub longest_loss_either_s: f64,
}

/// The stepping loop shared by both models: `step(t, speed)` advances one plant step and
/// returns its outputs.
fn run_steps(
    integration: IntegrationParameters,
    profile: &SpeedProfile,
    duration: f64,
    mut sink: Option<&mut dyn Write>,
    first: &WindowOutputs,
    step: &mut dyn FnMut(f64, f64) -> WindowOutputs,
) -> std::io::Result<RunSummary> {
    let steps = (duration / integration.dt).round() as u64;
    let mut stats = [Running::default(); 2];
    let (mut yc, mut rel) = (Running::default(), Running::default());
    let mut under = [Running::default(); 2];
    // -1 while either brush has lost contact, +1 otherwise: its runs are the losses.
    let mut either = Running::default();
    let mut spans = 0;
    if let Some(w) = sink.as_deref_mut() {
        write!(w, "{TIME_SERIES_HEADER}")?;
        if first.trailing.is_some() {
            write!(w, "{TRAILING_HEADER}")?;
        }
        writeln!(w)?;
        write_outputs(w, first)?;
    }
    for k in 0..steps {
        let t = k as f64 * integration.dt;
        // The step's mean speed: position follows the profile's exact integral.
        let speed = profile.mean_speed(t, t + integration.dt);
        let all = step(t, speed);
        let o = &all.lead;
        stats[UPPER].push(o.brush_pressure[UPPER]);
        stats[LOWER].push(o.brush_pressure[LOWER]);
        either.push(if o.contact_lost(UPPER) || o.contact_lost(LOWER) {
            -1.0
        } else {
            1.0
        });
        spans += o.span_entered as u64;
        yc.push(o.collector_disp);
        rel.push(o.collector_disp - 0.5 * (o.rail_under[UPPER] + o.rail_under[LOWER]));
        under[UPPER].push(o.rail_under[UPPER]);
        under[LOWER].push(o.rail_under[LOWER]);
        if let Some(w) = sink.as_deref_mut() {
            write_outputs(w, &all)?;
        }
    }
    Ok(RunSummary {
        steps,
        duration_s: steps as f64 * integration.dt,
        spans_entered: spans,
        collector_dc_m: yc.mean(),
        collector_osc_m: yc.half_range(),
        collector_rel_dc_m: rel.mean(),
        rail_under_dc_m: [under[UPPER].mean(), under[LOWER].mean()],
        brush_upper: stats[UPPER].contact_summary(),
        brush_lower: stats[LOWER].contact_summary(),
        contact_lost_either_percent: either.percent_non_positive(),
        losses_either: either.losses(),
        longest_loss_either_s: either.longest_loss() as f64 * integration.dt,
    })
}

fn simulate_n<const N: usize>(
    params: &ModelParams,
    integration: IntegrationParameters,
    profile: &SpeedProfile,
    duration: f64,
    sink: Option<&mut dyn Write>,
) -> std::io::Result<RunSummary> {
    let mut model = Model::<N>::new(params.clone(), integration);
    let first = WindowOutputs {
        lead: *model.outputs(),
        trailing: None,
    };
    run_steps(
        integration,
        profile,
        duration,
        sink,
        &first,
        &mut |_, speed| {
            model.step(&StepInputs::passive(speed));
            WindowOutputs {
                lead: *model.outputs(),
                trailing: None,
            }
        },
    )
}

/// A window-model run failed: its parameters, or writing the time series.
#[derive(Debug, thiserror::Error)]
pub enum WindowRunError {
    /// The window, irregularity or heave parameters.
    #[error(transparent)]
    Rail(#[from] RailError),
    /// Writing the time series.
    #[error(transparent)]
    Io(#[from] std::io::Error),
}

/// As [`simulate`], with the window model of `setup` (spans, support kind, second
/// collector, irregularity, heave). With a second collector the CSV gets its columns
/// ([`TRAILING_HEADER`]) after the report's.
pub fn simulate_window(
    params: &ModelParams,
    integration: IntegrationParameters,
    setup: &RailSetup,
    profile: &SpeedProfile,
    duration: f64,
    sink: Option<&mut dyn Write>,
) -> Result<RunSummary, WindowRunError> {
    let length = setup.run_length(params.span, profile, duration);
    let profiles = setup.irregularity.profiles(params.span, length)?;
    let mut model = WindowModel::new(params.clone(), setup.window.clone(), integration, profiles)?;
    let first = *model.outputs();
    let dt = integration.dt;
    Ok(run_steps(
        integration,
        profile,
        duration,
        sink,
        &first,
        &mut |t, speed| {
            model.step(&StepInputs::passive(speed), setup.heave_over(t, t + dt));
            *model.outputs()
        },
    )?)
}

/// Run one simulation through `profile` for `duration` s, writing every step to `sink` as CSV.
pub fn simulate(
    params: &ModelParams,
    integration: IntegrationParameters,
    profile: &SpeedProfile,
    duration: f64,
    sink: Option<&mut dyn Write>,
) -> std::io::Result<RunSummary> {
    crate::dispatch_modes!(
        params.modes,
        simulate_n(params, integration, profile, duration, sink)
    )
}
