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
mod lanes;
mod outputs;
mod params;
mod rates;
mod stepping;

pub use lanes::{LANES, LaneSet, WindowLanes};
pub use outputs::{CollectorOutputs, LaneOutputs, ReprojectionCheck, VehicleHeave, WindowOutputs};
pub use params::{SupportKind, WindowParams};

use std::sync::Arc;

use super::beam::BeamBasis;
use super::irregularity::RailProfile;
use crate::IntegrationParameters;
use crate::ModelParams;
use crate::RailDefect;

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
    /// Mode values at the midspan of the first collector's span, and the modes they cover.
    midspan: (Vec<f64>, usize, usize),
}

/// Per-rail coefficients of each lane's current phase, as lane vectors.
#[derive(Clone, Debug, Default)]
struct LaneCoef<T> {
    omega_sq: Vec<T>,
    damp: Vec<T>,
    gravity: Vec<T>,
    gain: T,
    midspan: Vec<T>,
}

/// Scratch buffers of the RK4 step (allocated once).
#[derive(Clone, Debug, Default)]
struct Work<T> {
    k: [Vec<T>; 4],
    tmp: Vec<T>,
    shifted: Vec<T>,
    scratch: Scratch<T>,
}

/// Scratch buffers of the right-hand side (allocated once).
#[derive(Clone, Debug, Default)]
struct Scratch<T> {
    shape: Vec<T>,
    slope: Vec<T>,
    /// Beam: each collector's element row of mode values, `[k·M + m]`, per lane.
    rows: Vec<[T; 4]>,
    /// The `(phase, element)` each lane's row holds, per collector (`usize::MAX`: none).
    row_key: [[(usize, usize); lanes::MAX_LANES]; 2],
}

/// What differs between lanes besides their state: where the collectors and the window are.
#[derive(Clone, Debug)]
struct LaneCtl {
    /// Global span index of each collector and its position in that span, m.
    span_index: [i64; 2],
    span_pos: [f64; 2],
    /// Global index of the window's first span.
    first_span: i64,
    /// Its joint phase, `first_span mod coef.len()`.
    phase: usize,
    profiles: [Option<Arc<RailProfile>>; 2],
}

/// Evaluation quantities at one collector (for outputs).
#[derive(Clone, Copy, Debug, Default)]
struct AtCollector<T> {
    y_under: [T; 2],
    acc_under: [T; 2],
    force: [T; 2],
}

/// The window simulator over the lanes of `T` (one run for `f64`: [`WindowModel`]).
#[derive(Clone, Debug)]
pub struct WindowCore<T: LaneSet> {
    params: ModelParams,
    window: WindowParams,
    integration: IntegrationParameters,
    basis: Basis,
    /// `coef[phase][rail]`.
    coef: Vec<[RailCoef; 2]>,
    /// `coef` of each lane's phase.
    lane_coef: [LaneCoef<T>; 2],
    /// A rail defect (fault insertion) on top of the profiles.
    defect: Option<RailDefect>,
    /// Modes per rail in the window.
    m: usize,
    /// Collectors (1 or 2).
    c: usize,
    /// `[Y_c, dY_c] × c`, then `q` upper, `q` lower, `q̇` upper, `q̇` lower.
    y: Vec<T>,
    ctl: Vec<LaneCtl>,
    /// Some lane has a rail profile.
    has_profiles: bool,
    time: f64,
    y_eq: f64,
    work: Work<T>,
    /// `work.k[0]` holds the rate at `y` for `last_drive` (the outputs' evaluation), so
    /// the next step's first stage can reuse it.
    k1_ready: bool,
    last_drive: stepping::Drive<T>,
    hot: LaneOutputs<T>,
    /// The scalar model's outputs (one lane; left at default for more lanes).
    outputs: WindowOutputs,
}

/// The window simulator: one run.
pub type WindowModel = WindowCore<f64>;

impl<T: LaneSet> WindowCore<T> {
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

    /// Window modes per rail.
    pub fn modes_per_rail(&self) -> usize {
        self.m
    }

    /// The hot outputs of every lane after the last step.
    pub fn lane_outputs(&self) -> &LaneOutputs<T> {
        &self.hot
    }

    fn q_offset(&self, i: usize) -> usize {
        2 * self.c + i * self.m
    }

    /// Joint phase of lane `l`'s window.
    #[inline(always)]
    fn phase(&self, l: usize) -> usize {
        self.ctl[l].phase
    }

    /// Copy lane `l`'s phase coefficients into the lane vectors.
    fn load_lane_coef(&mut self, l: usize) {
        let ph = self.phase(l);
        for i in 0..2 {
            let (c, lc) = (&self.coef[ph][i], &mut self.lane_coef[i]);
            for j in 0..self.m {
                lc.omega_sq[j].set_lane(l, c.omega_sq[j]);
                lc.damp[j].set_lane(l, c.damp[j]);
                lc.gravity[j].set_lane(l, c.gravity[j]);
                lc.midspan[j].set_lane(l, c.midspan.0[j]);
            }
            lc.gain.set_lane(l, c.gain);
        }
    }
}

impl WindowModel {
    /// Outputs after the last step.
    pub fn outputs(&self) -> &WindowOutputs {
        &self.outputs
    }

    /// Global index of the window's first span.
    pub fn first_span(&self) -> i64 {
        self.ctl[0].first_span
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
        self.k1_ready = false;
        self.y[2 * k] = disp;
        self.y[2 * k + 1] = vel;
    }

    /// Set rail `i`'s modal amplitudes and velocities (tests, initial perturbations).
    pub fn set_rail_modes(&mut self, i: usize, amp: &[f64], vel: &[f64]) {
        self.k1_ready = false;
        let off = self.q_offset(i);
        let m = self.m;
        self.y[off..off + m].copy_from_slice(amp);
        self.y[off + 2 * m..off + 3 * m].copy_from_slice(vel);
    }

    /// Replace the rails' irregularity profiles (a model built once and cloned per run:
    /// `new` solves the beam's eigenproblem, the profiles change with the run).
    pub fn set_profiles(&mut self, profiles: [Option<Arc<RailProfile>>; 2]) {
        self.has_profiles = profiles.iter().any(Option::is_some);
        self.ctl[0].profiles = profiles;
        self.k1_ready = false;
        let p = &self.params;
        let drive = stepping::Drive {
            speed: 0.0,
            damper_force: 0.0,
            lead_damping: [p.brushes[0].damping, p.brushes[1].damping],
            heave_disp: 0.0,
            heave_vel: 0.0,
        };
        self.update_outputs(&drive, 0);
    }
}
