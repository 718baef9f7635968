//! The collector–rail model of the 1972 report, as a pure fixed-step simulator.
//!
//! State: collector displacement and velocity (eq 8/20) and, for each rail, `N`
//! modal amplitudes and velocities of the span that holds the collector (eq 18;
//! `N = 1` gives eqs 19 and 21 term by term). All quantities SI, displacements
//! positive downward. `step` does no I/O, reads no clock and does not allocate.
//!
//! Pure: nothing here does I/O, reads a clock, or allocates in a step. A crate of its own
//! (`collector_hil::model` re-exports it), so Cargo holds the rule that it imports only its
//! `units` and no layer above, and so the kernels crate and the rest of the library compile
//! beside each other on it.

pub mod units;

pub mod equations;
pub mod integrator;
pub mod lanes;
mod linear;
mod params;
pub mod profile;
pub mod rail;
mod state;
pub mod stats;
mod stepper;
mod track;

pub use equations::{
    Coefficients, Drive, Evaluation, Phase, RailHeight, evaluate, initial_collector_disp, midspan,
    rotate, span_entry_state,
};
pub use integrator::{IntegrationParameters, OdeState, Rates, Stage, rk4_amplification, rk4_step};
pub use lanes::{Lanes, Real};
pub use linear::{frozen_frequencies, rk4_stability_margin, system_matrix};
pub use params::{
    BrushArrangement, BrushParams, CollectorInitial, ContactModel, LOWER, ModelParams, RailInitial,
    RailParams, StepInputs, UPPER,
};
pub use profile::SpeedProfile;
pub use state::{Outputs, State, contact_lost};
pub use stats::{ContactSummary, EitherLost, Running};
pub use stepper::{
    ContactChange, MAX_CONTACT_EVENTS_PER_SUBSTEP, MAX_CROSSINGS_PER_SUBSTEP, MAX_MODES, Model,
    half_step_advance,
};
pub use track::{DefectShape, MAX_SPAN_CHANGES, RailDefect, SpanChange, Track};
