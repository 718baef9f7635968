//! The window model: one or two collectors (eq 8 each) on two rails whose motion is kept
//! over a window of spans around the first collector, each span's modal state persisting
//! while the span is in the window (eq 18 generalised; no reset on entry).
//!
//! Window modes per rail: `modes` per span. Simply supported spans use the report's
//! `sin(nπx/ℓ)` per span (uncoupled); continuous rail uses the lowest `spans × modes`
//! modes of a Hermite beam over the window ([`super::beam`]). When the first collector
//! crosses a support the window shifts by one span: simply supported span states move
//! over exactly; beam states are re-projected through a precomputed matrix. The span
//! entering the window starts from its static state at rest.

mod basis;
mod diagnostics;
mod outputs;
mod params;
mod stepping;

pub use outputs::{CollectorOutputs, ReprojectionCheck, VehicleHeave, WindowOutputs};
pub use params::{SupportKind, WindowParams};

use std::sync::Arc;

use super::beam::BeamBasis;
use super::irregularity::RailProfile;
use crate::model::IntegrationParameters;
use crate::model::ModelParams;
use crate::model::RailDefect;

/// One window phase of a beam basis: what the hot path reads.
#[derive(Clone, Debug)]
struct BeamPhase {
    basis: BeamBasis,
    /// Mode values per element, `[(e·M + m)·4 + k]`.
    table: Vec<f64>,
    /// Re-projection on a forward shift into the next phase: `q' = T q + s`.
    forward: (Vec<f64>, Vec<f64>),
    /// Re-projection on a backward shift into the previous phase.
    backward: (Vec<f64>, Vec<f64>),
}

/// The window's modes: analytic per-span sines or beam modes (one basis per joint phase).
#[derive(Clone, Debug)]
enum Basis {
    Spans,
    Beam(Vec<BeamPhase>),
}

/// Per-rail coefficients for one window phase.
#[derive(Clone, Debug)]
struct RailCoef {
    omega_sq: Vec<f64>,
    damp: Vec<f64>,
    gravity: Vec<f64>,
    /// Static modal state (the window at rest under its own weight, or flat).
    rest: Vec<f64>,
    /// Force gain `1/(μ̂ ρa ℓ)`.
    gain: f64,
    /// `μ̂ ρa ℓ`, for the energy.
    modal_mass: f64,
    /// Static deflection scale `g π⁴/ω_11²` (beam) for the entering span.
    static_scale: f64,
}

/// Scratch buffers for the right-hand side (allocated once).
#[derive(Clone, Debug)]
struct Work {
    k: [Vec<f64>; 4],
    tmp: Vec<f64>,
    shape: Vec<f64>,
    slope: Vec<f64>,
    shifted: Vec<f64>,
}

/// Evaluation quantities at one collector (for outputs).
#[derive(Clone, Copy, Debug, Default)]
struct AtCollector {
    y_under: [f64; 2],
    acc_under: [f64; 2],
    force: [f64; 2],
}

/// The window simulator.
#[derive(Clone, Debug)]
pub struct WindowModel {
    params: ModelParams,
    window: WindowParams,
    integration: IntegrationParameters,
    basis: Basis,
    /// `coef[phase][rail]`.
    coef: Vec<[RailCoef; 2]>,
    profiles: [Option<Arc<RailProfile>>; 2],
    /// A rail defect (fault insertion) on top of the profiles.
    defect: Option<RailDefect>,
    /// Modes per rail in the window.
    m: usize,
    /// Collectors (1 or 2).
    c: usize,
    /// `[Y_c, dY_c] × c`, then `q` upper, `q` lower, `q̇` upper, `q̇` lower.
    y: Vec<f64>,
    /// Global span index of each collector and its position in that span, m.
    span_index: [i64; 2],
    span_pos: [f64; 2],
    /// Global index of the window's first span.
    first_span: i64,
    time: f64,
    y_eq: f64,
    work: Work,
    outputs: WindowOutputs,
}

impl WindowModel {
    /// The model parameters.
    pub fn params(&self) -> &ModelParams {
        &self.params
    }

    /// The window parameters.
    pub fn window(&self) -> &WindowParams {
        &self.window
    }

    /// The step sizes.
    pub fn integration(&self) -> IntegrationParameters {
        self.integration
    }

    /// Change the step sizes (e.g. after walking the collector into place).
    pub fn set_integration(&mut self, integration: IntegrationParameters) {
        self.integration = integration;
    }

    /// Outputs after the last step.
    pub fn outputs(&self) -> &WindowOutputs {
        &self.outputs
    }

    /// Window modes per rail.
    pub fn modes_per_rail(&self) -> usize {
        self.m
    }

    /// Global index of the window's first span.
    pub fn first_span(&self) -> i64 {
        self.first_span
    }

    /// Modal amplitudes of rail `i` over the window, m.
    pub fn rail_modes(&self, i: usize) -> &[f64] {
        let off = self.q_offset(i);
        &self.y[off..off + self.m]
    }

    /// Modal velocities of rail `i` over the window, m/s.
    pub fn rail_mode_rates(&self, i: usize) -> &[f64] {
        let off = self.q_offset(i) + 2 * self.m;
        &self.y[off..off + self.m]
    }

    /// Collector `k` displacement and velocity.
    pub fn collector(&self, k: usize) -> (f64, f64) {
        (self.y[2 * k], self.y[2 * k + 1])
    }

    /// Set collector `k`'s displacement and velocity (tests, initial perturbations).
    pub fn set_collector(&mut self, k: usize, disp: f64, vel: f64) {
        self.y[2 * k] = disp;
        self.y[2 * k + 1] = vel;
    }

    /// Set rail `i`'s modal amplitudes and velocities (tests, initial perturbations).
    pub fn set_rail_modes(&mut self, i: usize, amp: &[f64], vel: &[f64]) {
        let off = self.q_offset(i);
        let m = self.m;
        self.y[off..off + m].copy_from_slice(amp);
        self.y[off + 2 * m..off + 3 * m].copy_from_slice(vel);
    }

    /// Replace the rails' irregularity profiles (a model built once and cloned per run:
    /// `new` solves the beam's eigenproblem, the profiles change with the run).
    pub fn set_profiles(&mut self, profiles: [Option<Arc<RailProfile>>; 2]) {
        self.profiles = profiles;
        self.update_outputs(
            &crate::model::StepInputs::passive(0.0),
            VehicleHeave::default(),
            false,
        );
    }

    fn q_offset(&self, i: usize) -> usize {
        2 * self.c + i * self.m
    }

    /// Joint phase of the current window.
    fn phase(&self) -> usize {
        self.first_span.rem_euclid(self.coef.len() as i64) as usize
    }
}
