//! Physical parameters of the collector and the two rails, and the inputs of one step.

use crate::units::G;

/// Index of the upper rail (rail 1 in the report).
pub const UPPER: usize = 0;
/// Index of the lower rail (rail 2 in the report).
pub const LOWER: usize = 1;

/// One rail's first-mode properties; higher modes follow from the beam theory.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct RailParams {
    /// First-mode natural frequency `ω_i1`, rad/s (mode n has `n² ω_i1`).
    pub omega1: f64,
    /// Mass per unit length `ρ_i a_i`, kg/m.
    pub mass_per_length: f64,
    /// Modal damping ratio `ξ_i`, the same for every mode.
    pub damping_ratio: f64,
}

/// The spring and damper between the collector body and one brush.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct BrushParams {
    /// Spring rate `K_i`, N/m.
    pub spring_rate: f64,
    /// Passive damping coefficient `C_i`, N·s/m.
    pub damping: f64,
}

/// How the brush preload acts on the rails (report section 3).
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum BrushArrangement {
    /// French Aerotrain: the preload pushes the rails apart (eqs 19/21 `∓P0` terms).
    SingleSided,
    /// TACRV: opposed brushes, the preload puts no net force on the rails.
    DualFacing,
}

/// How a brush meets its rail: whether it can pull.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize)]
pub enum ContactModel {
    /// The report's: the brush force stays linear through zero pressure, so a brush in
    /// tension pulls the rail and the collector ("the brushes do not separate").
    Linear,
    /// A massless brush that cannot pull: while its linear pressure would be negative it
    /// is off the rail and transmits no force; it comes back when that pressure returns
    /// positive. Lift-off and re-contact are located inside the step.
    Unilateral,
}

/// What the rail modes are set to when the collector enters a span.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub enum RailInitial {
    /// Static sag under the rail's own weight (eq 11 projected on the modes).
    StaticSag,
    /// Straight, at rest.
    Flat,
    /// Given modal amplitudes (m) per rail, at rest; missing modes are zero.
    Given([Vec<f64>; 2]),
}

/// Where the collector body starts.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub enum CollectorInitial {
    /// Static equilibrium of eq 8 with the rails undeflected (span start).
    Static,
    /// A given displacement, m, at rest.
    Displacement(f64),
}

/// Physical parameters of the collector and the two rails, SI.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct ModelParams {
    /// Collector body mass `M_c`, kg.
    pub collector_mass: f64,
    /// Fraction `α` of the collector weight carried by the rails.
    pub weight_fraction: f64,
    /// Brush preload `P0`, N.
    pub preload: f64,
    /// Single-sided or dual-facing brushes.
    pub arrangement: BrushArrangement,
    /// Brush mass `m_b`, kg; enters the contact pressure only (eq 4). Zero in the report model.
    pub brush_mass: f64,
    /// Linear (the report's) or one-sided brush contact.
    pub contact: ContactModel,
    /// Passive collector–vehicle damper, N·s/m (the vehicle is the fixed reference).
    pub vehicle_damping: f64,
    /// Upper and lower brush spring/damper.
    pub brushes: [BrushParams; 2],
    /// Upper and lower rail.
    pub rails: [RailParams; 2],
    /// Span length `ℓ` between supports, m.
    pub span: f64,
    /// Rail modes per rail, `N`.
    pub modes: usize,
    /// Gravity on the rails (the `4g/(nπ)` terms of eq 14).
    pub rail_gravity: bool,
    /// Rail state at entry to each span.
    pub rail_initial: RailInitial,
    /// Collector state at the start of the run.
    pub collector_initial: CollectorInitial,
    /// Include the convective term `v ∂Y/∂x` in the brush velocity (the report drops it).
    pub convective_term: bool,
}

impl ModelParams {
    /// `ω_ci = sqrt(K_i / M_c)`, rad/s.
    pub fn omega_c(&self, i: usize) -> f64 {
        (self.brushes[i].spring_rate / self.collector_mass).sqrt()
    }

    /// The brush force `K_i(Y_c − Y_ic) + C_i(…)` at which brush `i`'s pressure is zero
    /// (upper `P0 − f`, lower `P0 + f`): what an off brush's force is held at.
    pub fn zero_pressure_force(&self, i: usize) -> f64 {
        if i == UPPER {
            self.preload
        } else {
            -self.preload
        }
    }

    /// `ξ_ci = C_i / (2 M_c ω_ci)`.
    pub fn xi_c(&self, i: usize) -> f64 {
        self.brushes[i].damping / (2.0 * self.collector_mass * self.omega_c(i))
    }

    /// Static sag amplitude of mode `n` of rail `i`, m: `4g/(nπ ω_in²)` for odd `n`.
    pub fn sag_amplitude(&self, rail: usize, n: usize) -> f64 {
        if n.is_multiple_of(2) {
            return 0.0;
        }
        let omega = (n * n) as f64 * self.rails[rail].omega1;
        4.0 * G / (n as f64 * std::f64::consts::PI * omega * omega)
    }

    /// Modal amplitudes of rail `rail` at span entry.
    pub fn initial_modes(&self, rail: usize, n: usize) -> f64 {
        match &self.rail_initial {
            RailInitial::StaticSag => self.sag_amplitude(rail, n),
            RailInitial::Flat => 0.0,
            RailInitial::Given(a) => a[rail].get(n - 1).copied().unwrap_or(0.0),
        }
    }
}

/// Inputs held constant over one plant step.
///
/// The caller (the plant) guarantees finite values; the model does not check.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct StepInputs {
    /// Vehicle speed, m/s (zero-order hold over the step).
    pub speed: f64,
    /// Collector–vehicle actuator force, N, positive pushes the collector down.
    pub damper_force: f64,
    /// Collector–brush damping coefficient for both brushes, N·s/m; `None` keeps the passive `C_i`.
    pub brush_damping: Option<f64>,
}

impl StepInputs {
    /// Constant speed, passive damping, no actuator force.
    pub fn passive(speed: f64) -> StepInputs {
        StepInputs {
            speed,
            damper_force: 0.0,
            brush_damping: None,
        }
    }
}
