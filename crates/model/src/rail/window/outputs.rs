//! What the window model hands out: collector outputs, the heave input, shift checks.

use crate::Outputs;

/// The vehicle-side attachment of the collectors, positive downward.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct VehicleHeave {
    /// Displacement from the static attachment point, m.
    pub disp: f64,
    /// Velocity, m/s.
    pub vel: f64,
}

/// One collector's outputs after a step, SI.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct CollectorOutputs {
    /// Position along the track, m.
    pub position: f64,
    /// Collector displacement, m.
    pub disp: f64,
    /// Collector velocity, m/s.
    pub vel: f64,
    /// Collector acceleration, m/s².
    pub acc: f64,
    /// Rail surface under the brush (deflection plus irregularity), m.
    pub rail_under: [f64; 2],
    /// Brush contact pressure, N; positive while pressing.
    pub brush_pressure: [f64; 2],
}

/// Everything the window model reports after a step.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct WindowOutputs {
    /// The first collector in the report model's terms (so offline and plant code reuse it).
    pub lead: Outputs,
    /// The second collector, when there is one.
    pub trailing: Option<CollectorOutputs>,
}

/// The outputs that runs over lanes read every step, per collector `[lead, trailing]`
/// (the trailing entries stay zero with one collector).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct LaneOutputs<T> {
    /// Collector displacement, m.
    pub disp: [T; 2],
    /// Collector velocity, m/s.
    pub vel: [T; 2],
    /// Collector acceleration, m/s².
    pub acc: [T; 2],
    /// Rail surface under the brush (deflection plus irregularity), m, `[collector][rail]`.
    pub rail_under: [[T; 2]; 2],
    /// Brush contact pressure, N, `[collector][rail]`.
    pub brush_pressure: [[T; 2]; 2],
    /// Rail deflection at the midspan of the lead collector's span, m.
    pub rail_midspan: [T; 2],
    /// Whether a lane's lead collector entered a span in the step (bit per lane).
    pub span_entered: u32,
}

/// What a window shift changed (see [`WindowModel::reprojection_check`](super::WindowModel::reprojection_check)), m.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ReprojectionCheck {
    /// Largest change of deflection over the spans that stay in the window.
    pub surviving_change: f64,
    /// Largest deflection there before the shift.
    pub surviving_max: f64,
    /// Largest dynamic deflection there before the shift: the deflection minus the
    /// window's static state (what the shift error is a share of, the static sag aside).
    pub surviving_dynamic_max: f64,
    /// Largest difference between the entering span and its static deflection.
    pub entering_change: f64,
    /// Largest static deflection in the entering span.
    pub entering_max: f64,
}
