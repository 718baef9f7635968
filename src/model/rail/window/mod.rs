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

use std::sync::Arc;

use nalgebra::DMatrix;

use super::beam::{BeamBasis, WindowGeometry, hermite, hermite_slope};
use super::irregularity::RailProfile;
use super::{MAX_ELEMENTS_PER_SPAN, MAX_JOINT_EVERY, MAX_SPANS, RailError};
use crate::model::IntegrationParameters;
use crate::model::RailDefect;
use crate::model::{
    BrushArrangement, LOWER, ModelParams, Outputs, RailInitial, StepInputs, UPPER,
    initial_collector_disp,
};
use crate::units::G;

/// How the rail is held between supports.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum SupportKind {
    /// Simply supported spans, uncoupled (the report's assumption, eq 10).
    SimplySupported,
    /// Continuous (welded) rail over the supports: slope and moment pass between spans.
    Continuous,
}

/// The window and the effects beyond the report.
#[derive(Clone, Debug, PartialEq)]
pub struct WindowParams {
    /// Simply supported or continuous rail.
    pub support: SupportKind,
    /// Spans kept behind the first collector's span.
    pub spans_behind: usize,
    /// Spans kept ahead of the first collector's span.
    pub spans_ahead: usize,
    /// Continuous rail: a rail joint (moment release) every `k` supports; `None` welded.
    pub joint_every: Option<usize>,
    /// Continuous rail: Hermite beam elements per span.
    pub elements_per_span: usize,
    /// A second collector this far behind the first, m (same rails, same parameters).
    pub second_collector: Option<f64>,
    /// Collector–vehicle suspension spring, N/m (0 in the report: no pantograph stiffness).
    pub suspension_stiffness: f64,
}

impl WindowParams {
    /// The report's arrangement: one simply supported span, one collector, no heave path.
    pub fn report() -> WindowParams {
        WindowParams {
            support: SupportKind::SimplySupported,
            spans_behind: 0,
            spans_ahead: 0,
            joint_every: None,
            elements_per_span: 8,
            second_collector: None,
            suspension_stiffness: 0.0,
        }
    }

    /// Spans in the window.
    pub fn spans(&self) -> usize {
        self.spans_behind + 1 + self.spans_ahead
    }

    /// Check every range against the model parameters.
    pub fn validate(&self, params: &ModelParams) -> Result<(), RailError> {
        if self.spans() > MAX_SPANS {
            return Err(RailError::TooManySpans {
                spans: self.spans(),
                max: MAX_SPANS,
            });
        }
        if !(1..=crate::model::MAX_MODES).contains(&params.modes) {
            return Err(RailError::Modes {
                modes: params.modes,
            });
        }
        if self.support == SupportKind::Continuous {
            let min = params.modes.max(2);
            if !(min..=MAX_ELEMENTS_PER_SPAN).contains(&self.elements_per_span) {
                return Err(RailError::ElementsPerSpan {
                    value: self.elements_per_span,
                    min,
                    max: MAX_ELEMENTS_PER_SPAN,
                });
            }
            if let Some(k) = self.joint_every
                && !(1..=MAX_JOINT_EVERY).contains(&k)
            {
                return Err(RailError::JointEvery {
                    value: k,
                    max: MAX_JOINT_EVERY,
                });
            }
            if matches!(params.rail_initial, RailInitial::Given(_)) {
                return Err(RailError::GivenInitialOnBeam);
            }
        } else if self.joint_every.is_some() {
            return Err(RailError::JointsOnSimpleSpans);
        }
        if let Some(d) = self.second_collector {
            let max = self.spans_behind as f64 * params.span;
            if !(d.is_finite() && d > 0.0 && d <= max) {
                return Err(RailError::SecondCollectorSpacing { spacing: d, max });
            }
        }
        let k = self.suspension_stiffness;
        if !(k.is_finite() && k >= 0.0) {
            return Err(RailError::SuspensionStiffness(k));
        }
        Ok(())
    }
}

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

/// What a window shift changed (see [`WindowModel::reprojection_check`]), m.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct ReprojectionCheck {
    /// Largest change of deflection over the spans that stay in the window.
    pub surviving_change: f64,
    /// Largest deflection there before the shift.
    pub surviving_max: f64,
    /// Largest difference between the entering span and its static deflection.
    pub entering_change: f64,
    /// Largest static deflection in the entering span.
    pub entering_max: f64,
}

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

fn dmat_to_vec(t: &DMatrix<f64>) -> Vec<f64> {
    let mut v = Vec::with_capacity(t.nrows() * t.ncols());
    for r in 0..t.nrows() {
        for c in 0..t.ncols() {
            v.push(t[(r, c)]);
        }
    }
    v
}

/// `q' = T q + s` for a shift of `dir` spans from basis `from` to basis `to` (unit load
/// static field for the entering span).
fn shift_matrix(from: &BeamBasis, to: &BeamBasis, dir: i64) -> (Vec<f64>, Vec<f64>) {
    let e_per = from.geometry.elements_per_span;
    let n_el = from.geometry.elements();
    let (mf, mt) = (from.len(), to.len());
    let mut t = DMatrix::<f64>::zeros(mt, mf);
    let mut s = vec![0.0; mt];
    // The entering span's elements take the new window's static field; the others are
    // the old window's elements moved by one span.
    let mut entering = vec![[0.0; 4]; n_el];
    let mut surviving = vec![false; n_el];
    for (e, slot) in entering.iter_mut().enumerate() {
        let old = e as i64 + dir * e_per as i64;
        if (0..n_el as i64).contains(&old) {
            surviving[e] = true;
        } else {
            *slot = to.static_field[e];
        }
    }
    for j in 0..mf {
        let moved: Vec<[f64; 4]> = (0..n_el)
            .map(|e| {
                if surviving[e] {
                    from.modes[j][(e as i64 + dir * e_per as i64) as usize]
                } else {
                    [0.0; 4]
                }
            })
            .collect();
        for i in 0..mt {
            t[(i, j)] = to.mass_product(&to.modes[i], &moved);
        }
    }
    for (i, si) in s.iter_mut().enumerate() {
        *si = to.mass_product(&to.modes[i], &entering);
    }
    (dmat_to_vec(&t), s)
}

impl WindowModel {
    /// Build the model at `t = 0`: first collector at the start of global span 0, the
    /// window at its static state, collectors at their static equilibrium.
    pub fn new(
        params: ModelParams,
        window: WindowParams,
        integration: IntegrationParameters,
        profiles: [Option<Arc<RailProfile>>; 2],
    ) -> Result<WindowModel, RailError> {
        window.validate(&params)?;
        let spans = window.spans();
        let n = params.modes;
        let m = spans * n;
        let first_span = -(window.spans_behind as i64);
        let pi = std::f64::consts::PI;
        let (basis, coef) = match window.support {
            SupportKind::SimplySupported => {
                let mut rails: Vec<RailCoef> = Vec::new();
                for i in 0..2 {
                    let r = params.rails[i];
                    let mut c = RailCoef {
                        omega_sq: vec![0.0; m],
                        damp: vec![0.0; m],
                        gravity: vec![0.0; m],
                        rest: vec![0.0; m],
                        gain: 2.0 / (r.mass_per_length * params.span),
                        modal_mass: 0.5 * r.mass_per_length * params.span,
                        static_scale: 0.0,
                    };
                    for s in 0..spans {
                        for k in 1..=n {
                            let idx = s * n + k - 1;
                            let w = (k * k) as f64 * r.omega1;
                            c.omega_sq[idx] = w * w;
                            c.damp[idx] = 2.0 * r.damping_ratio * w;
                            if params.rail_gravity && k % 2 == 1 {
                                c.gravity[idx] = 4.0 * G / (k as f64 * pi);
                            }
                            c.rest[idx] = params.initial_modes(i, k);
                        }
                    }
                    rails.push(c);
                }
                let lower = rails.pop().expect("two rails");
                let upper = rails.pop().expect("two rails");
                (Basis::Spans, vec![[upper, lower]])
            }
            SupportKind::Continuous => {
                let phases = window.joint_every.unwrap_or(1);
                let mut bases = Vec::with_capacity(phases);
                for p in 0..phases {
                    // Phase p: the window's first support is global support ≡ p (mod k).
                    let g = WindowGeometry::new(
                        spans,
                        window.elements_per_span,
                        window.joint_every,
                        p as i64,
                    );
                    bases.push(BeamBasis::new(g, m)?);
                }
                let mut beam = Vec::with_capacity(phases);
                let mut coef = Vec::with_capacity(phases);
                for p in 0..phases {
                    let b = &bases[p];
                    let next = &bases[(p + 1) % phases];
                    let prev = &bases[(p + phases - 1) % phases];
                    let mut table = vec![0.0; b.geometry.elements() * m * 4];
                    for (mi, mode) in b.modes.iter().enumerate() {
                        for (e, d) in mode.iter().enumerate() {
                            table[(e * m + mi) * 4..(e * m + mi) * 4 + 4].copy_from_slice(d);
                        }
                    }
                    beam.push(BeamPhase {
                        basis: b.clone(),
                        table,
                        forward: shift_matrix(b, next, 1),
                        backward: shift_matrix(b, prev, -1),
                    });
                    let rail = |i: usize| {
                        let r = params.rails[i];
                        // ω_m = ω̂_m ω_11 / π²: the beam's EI/ρa follows from ω_11.
                        let scale_w = r.omega1 / (pi * pi);
                        let static_scale = if params.rail_initial == RailInitial::StaticSag {
                            G / (scale_w * scale_w)
                        } else {
                            0.0
                        };
                        let mut c = RailCoef {
                            omega_sq: vec![0.0; m],
                            damp: vec![0.0; m],
                            gravity: vec![0.0; m],
                            rest: vec![0.0; m],
                            gain: 1.0 / (r.mass_per_length * params.span),
                            modal_mass: r.mass_per_length * params.span,
                            static_scale,
                        };
                        for k in 0..m {
                            let w = b.eigenvalues[k].sqrt() * scale_w;
                            c.omega_sq[k] = w * w;
                            c.damp[k] = 2.0 * r.damping_ratio * w;
                            if params.rail_gravity {
                                c.gravity[k] = G * b.load[k];
                            }
                            // Static modal state: q = g·load/ω² (zero for a flat start).
                            c.rest[k] = static_scale * b.load[k] / b.eigenvalues[k];
                        }
                        c
                    };
                    coef.push([rail(UPPER), rail(LOWER)]);
                }
                (Basis::Beam(beam), coef)
            }
        };
        let c = if window.second_collector.is_some() {
            2
        } else {
            1
        };
        let dim = 2 * c + 4 * m;
        let y_eq = initial_collector_disp(&params);
        let mut model = WindowModel {
            integration,
            basis,
            coef,
            profiles,
            defect: None,
            m,
            c,
            y: vec![0.0; dim],
            span_index: [0, 0],
            span_pos: [0.0, 0.0],
            first_span,
            time: 0.0,
            y_eq,
            work: Work {
                k: std::array::from_fn(|_| vec![0.0; dim]),
                tmp: vec![0.0; dim],
                shape: vec![0.0; 2 * m],
                slope: vec![0.0; 2 * m],
                shifted: vec![0.0; m],
            },
            outputs: WindowOutputs::default(),
            params,
            window,
        };
        for k in 0..c {
            model.y[2 * k] = y_eq;
        }
        if let Some(d) = model.window.second_collector {
            let l = model.params.span;
            let j = (-d / l).floor();
            model.span_index[1] = j as i64;
            model.span_pos[1] = (-d - j * l).clamp(0.0, l);
        }
        let phase = model.phase();
        for i in 0..2 {
            let off = model.q_offset(i);
            let rest = model.coef[phase][i].rest.clone();
            model.y[off..off + m].copy_from_slice(&rest);
        }
        model.update_outputs(&StepInputs::passive(0.0), VehicleHeave::default(), false);
        Ok(model)
    }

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

    fn q_offset(&self, i: usize) -> usize {
        2 * self.c + i * self.m
    }

    /// Joint phase of the current window.
    fn phase(&self) -> usize {
        self.first_span.rem_euclid(self.coef.len() as i64) as usize
    }

    /// Rail `i` deflection at window position `x` (m from the window's first support),
    /// from the current state (diagnostics; allocates nothing but is not on the hot path).
    pub fn rail_deflection(&self, i: usize, x: f64) -> f64 {
        let l = self.params.span;
        let q = self.rail_modes(i);
        match &self.basis {
            Basis::Spans => {
                let spans = self.window.spans();
                let s = ((x / l).floor().max(0.0) as usize).min(spans - 1);
                let xi = x / l - s as f64;
                let n = self.params.modes;
                (0..n)
                    .map(|k| q[s * n + k] * ((k + 1) as f64 * std::f64::consts::PI * xi).sin())
                    .sum()
            }
            Basis::Beam(phases) => {
                let b = &phases[self.phase()].basis;
                let (e, xi) = b.locate(x / l);
                let h = hermite(xi);
                (0..self.m)
                    .map(|k| q[k] * (0..4).map(|j| h[j] * b.modes[k][e][j]).sum::<f64>())
                    .sum()
            }
        }
    }

    /// Diagnostic (allocates): re-project the current state as if the window moved by
    /// `dir` spans, and measure what changed, sampling 16 points per element.
    pub fn reprojection_check(&self, dir: i64) -> ReprojectionCheck {
        let mut moved = self.clone();
        moved.shift_window(dir);
        let l = self.params.span;
        let spans = self.window.spans();
        let per_span = 16 * self.window.elements_per_span.max(self.params.modes);
        let mut check = ReprojectionCheck::default();
        for i in 0..2 {
            for s in 0..spans {
                for j in 0..=per_span {
                    let x_new = (s as f64 + j as f64 / per_span as f64) * l;
                    let x_old = x_new + dir as f64 * l;
                    let after = moved.rail_deflection(i, x_new);
                    let old_span = s as i64 + dir;
                    if (0..spans as i64).contains(&old_span) {
                        let before = self.rail_deflection(i, x_old);
                        check.surviving_change = check.surviving_change.max((after - before).abs());
                        check.surviving_max = check.surviving_max.max(before.abs());
                    } else {
                        let rest = moved.static_deflection(i, x_new);
                        check.entering_change = check.entering_change.max((after - rest).abs());
                        check.entering_max = check.entering_max.max(rest.abs());
                    }
                }
            }
        }
        check
    }

    /// Static deflection of rail `i` at window position `x` (m): the window at rest
    /// under its own weight (zero for a flat start). Diagnostic.
    pub fn static_deflection(&self, i: usize, x: f64) -> f64 {
        let l = self.params.span;
        match &self.basis {
            Basis::Spans => {
                let spans = self.window.spans();
                let s = ((x / l).floor().max(0.0) as usize).min(spans - 1);
                let xi = x / l - s as f64;
                let n = self.params.modes;
                let rest = &self.coef[0][i].rest;
                (0..n)
                    .map(|k| rest[s * n + k] * ((k + 1) as f64 * std::f64::consts::PI * xi).sin())
                    .sum()
            }
            Basis::Beam(phases) => {
                let b = &phases[self.phase()].basis;
                self.coef[self.phase()][i].static_scale * b.field_at(&b.static_field, x / l)
            }
        }
    }

    /// Total mechanical energy without gravity and preload potentials, J: collector
    /// kinetic, suspension and brush springs, and rail modal energy.
    pub fn energy(&self) -> f64 {
        let p = &self.params;
        let mut e = 0.0;
        for k in 0..self.c {
            let (yc, vc) = self.collector(k);
            e += 0.5 * p.collector_mass * vc * vc;
            e += 0.5 * self.window.suspension_stiffness * (yc - self.y_eq).powi(2);
            let x = self.window_x(k, 0.0);
            for i in 0..2 {
                let r = self.profile(i, k, 0.0).0;
                let d = yc - self.rail_deflection(i, x) - r;
                e += 0.5 * p.brushes[i].spring_rate * d * d;
            }
        }
        let phase = self.phase();
        for i in 0..2 {
            let c = &self.coef[phase][i];
            let q = self.rail_modes(i);
            let qd = self.rail_mode_rates(i);
            for k in 0..self.m {
                e += 0.5 * c.modal_mass * (qd[k] * qd[k] + c.omega_sq[k] * q[k] * q[k]);
            }
        }
        e
    }

    /// Window position of collector `k` moved on by `dx`, m from the window's first support.
    fn window_x(&self, k: usize, dx: f64) -> f64 {
        (self.span_index[k] - self.first_span) as f64 * self.params.span + self.span_pos[k] + dx
    }

    /// Track position of collector `k` moved on by `dx`, m.
    fn global_x(&self, k: usize, dx: f64) -> f64 {
        self.span_index[k] as f64 * self.params.span + self.span_pos[k] + dx
    }

    /// Rail `i`'s surface height and slope under collector `k` moved on by `dx`: the
    /// irregularity at its track position, and a defect found by the collector's own span
    /// index and position in it (as the report model does, so a stage on a support cannot
    /// fall into the neighbouring span by rounding).
    #[inline(always)]
    fn profile(&self, i: usize, k: usize, dx: f64) -> (f64, f64) {
        let (mut h, mut s) = match &self.profiles[i] {
            Some(p) => p.at(self.global_x(k, dx)),
            None => (0.0, 0.0),
        };
        if let Some(d) = &self.defect
            && d.rails[i]
        {
            let l = self.params.span;
            let (mut span, mut pos) = (self.span_index[k], self.span_pos[k] + dx);
            // A trailing collector may sit past its span's end between its own events.
            if pos > l {
                pos -= l;
                span += 1;
            }
            let (dh, ds) = d.profile(span, pos, l);
            h += dh;
            s += ds;
        }
        (h, s)
    }

    /// Put a rail defect on the track (or take it away) from the next step; the span
    /// index counts from the first collector's starting span, as in [`crate::model::Model`].
    pub fn set_rail_defect(&mut self, defect: Option<RailDefect>) {
        self.defect = defect;
    }

    /// Advance one plant step with inputs and heave held constant.
    pub fn step(&mut self, inputs: &StepInputs, heave: VehicleHeave) {
        let h = self.integration.h();
        let mut entered = false;
        for _ in 0..self.integration.substeps {
            entered |= self.advance(h, inputs, heave);
        }
        self.time += self.integration.dt;
        self.update_outputs(inputs, heave, entered);
    }

    /// Integrate `h` s, splitting where any collector crosses a support.
    fn advance(&mut self, mut h: f64, inputs: &StepInputs, heave: VehicleHeave) -> bool {
        let v = inputs.speed;
        let l = self.params.span;
        let mut entered = false;
        loop {
            let mut tau = h;
            let mut crossing = [0i64; 2];
            for k in 0..self.c {
                let end = self.span_pos[k] + v * h;
                let cand = if end >= l {
                    Some((((l - self.span_pos[k]) / v).clamp(0.0, h), 1))
                } else if end < 0.0 {
                    Some(((-self.span_pos[k] / v).clamp(0.0, h), -1))
                } else {
                    None
                };
                if let Some((t, dir)) = cand {
                    if t < tau {
                        crossing = [0, 0];
                        tau = t;
                    }
                    if t <= tau {
                        crossing[k] = dir;
                    }
                }
            }
            self.integrate(tau, inputs, heave);
            for k in 0..self.c {
                if crossing[k] == 0 {
                    self.span_pos[k] += v * tau;
                } else {
                    let dir = crossing[k];
                    self.span_index[k] += dir;
                    self.span_pos[k] = if dir > 0 { 0.0 } else { l };
                    if k == 0 {
                        self.shift_window(dir);
                        entered = true;
                    }
                }
            }
            if crossing == [0, 0] {
                return entered;
            }
            h -= tau;
            if h <= 0.0 {
                return entered;
            }
        }
    }

    /// Move the window by `dir` spans with the first collector; the entering span starts
    /// from its static state at rest.
    fn shift_window(&mut self, dir: i64) {
        let from = self.phase();
        self.first_span += dir;
        let to = self.phase();
        let m = self.m;
        match &self.basis {
            Basis::Spans => {
                let n = self.params.modes;
                for i in 0..2 {
                    let rest = &self.coef[to][i].rest;
                    for (off, is_rate) in
                        [(self.q_offset(i), false), (self.q_offset(i) + 2 * m, true)]
                    {
                        let q = &mut self.y[off..off + m];
                        if dir > 0 {
                            q.copy_within(n.., 0);
                            for k in m - n..m {
                                q[k] = if is_rate { 0.0 } else { rest[k] };
                            }
                        } else {
                            q.copy_within(..m - n, n);
                            for k in 0..n {
                                q[k] = if is_rate { 0.0 } else { rest[k] };
                            }
                        }
                    }
                }
            }
            Basis::Beam(phases) => {
                let (t, s) = if dir > 0 {
                    &phases[from].forward
                } else {
                    &phases[from].backward
                };
                for i in 0..2 {
                    let scale = self.coef[to][i].static_scale;
                    for (k, add) in [(0usize, true), (2usize, false)] {
                        let off = self.q_offset(i) + k * m;
                        let q = &self.y[off..off + m];
                        for r in 0..m {
                            let row = &t[r * m..r * m + m];
                            let mut acc = if add { scale * s[r] } else { 0.0 };
                            for j in 0..m {
                                acc += row[j] * q[j];
                            }
                            self.work.shifted[r] = acc;
                        }
                        self.y[off..off + m].copy_from_slice(&self.work.shifted);
                    }
                }
            }
        }
    }

    /// One RK4 step of `tau` s from the current positions (none crosses a support inside).
    fn integrate(&mut self, tau: f64, inputs: &StepInputs, heave: VehicleHeave) {
        if tau <= 0.0 {
            return;
        }
        let v = inputs.speed;
        let mut work = std::mem::replace(
            &mut self.work,
            Work {
                k: Default::default(),
                tmp: Vec::new(),
                shape: Vec::new(),
                slope: Vec::new(),
                shifted: Vec::new(),
            },
        );
        let dim = self.y.len();
        let half = 0.5 * tau;
        {
            let [k1, k2, k3, k4] = &mut work.k;
            self.rates(
                &self.y,
                0.0,
                inputs,
                heave,
                k1,
                &mut work.shape,
                &mut work.slope,
                None,
            );
            for j in 0..dim {
                work.tmp[j] = self.y[j] + k1[j] * half;
            }
            self.rates(
                &work.tmp,
                v * half,
                inputs,
                heave,
                k2,
                &mut work.shape,
                &mut work.slope,
                None,
            );
            for j in 0..dim {
                work.tmp[j] = self.y[j] + k2[j] * half;
            }
            self.rates(
                &work.tmp,
                v * half,
                inputs,
                heave,
                k3,
                &mut work.shape,
                &mut work.slope,
                None,
            );
            for j in 0..dim {
                work.tmp[j] = self.y[j] + k3[j] * tau;
            }
            self.rates(
                &work.tmp,
                v * tau,
                inputs,
                heave,
                k4,
                &mut work.shape,
                &mut work.slope,
                None,
            );
            // y + h/6 (k1 + 2(k2 + k3) + k4), the same association as `rk4_step`.
            let sixth = tau / 6.0;
            for j in 0..dim {
                let slope = (k1[j] + (k2[j] + k3[j]) * 2.0) + k4[j];
                self.y[j] += slope * sixth;
            }
        }
        self.work = work;
    }

    /// Mode shapes (and slopes per metre) at collector `k` displaced by `dx`; returns the
    /// range of modes that can be nonzero there.
    #[inline(always)]
    fn shapes(&self, k: usize, dx: f64, shape: &mut [f64], slope: &mut [f64]) -> (usize, usize) {
        let l = self.params.span;
        let pi = std::f64::consts::PI;
        match &self.basis {
            Basis::Spans => {
                let n = self.params.modes;
                let mut s = self.span_index[k] - self.first_span;
                let mut pos = self.span_pos[k] + dx;
                // The first collector stays in its span between events; a trailing one may
                // sit exactly on a support, where both neighbouring shapes are zero.
                if pos > l {
                    pos -= l;
                    s += 1;
                }
                let s = s.clamp(0, self.window.spans() as i64 - 1) as usize;
                let (s1, c1) = (pi * pos / l).sin_cos();
                let (mut sn, mut cn) = (s1, c1);
                for j in 0..n {
                    shape[s * n + j] = sn;
                    slope[s * n + j] = cn * (j + 1) as f64 * pi / l;
                    if j + 1 < n {
                        (sn, cn) = (sn * c1 + cn * s1, cn * c1 - sn * s1);
                    }
                }
                (s * n, s * n + n)
            }
            Basis::Beam(phases) => {
                let ph = &phases[self.phase()];
                let x = self.window_x(k, dx) / l;
                let (e, xi) = ph.basis.locate(x);
                let hn = hermite(xi);
                let hs = hermite_slope(xi);
                let per_m = ph.basis.geometry.elements_per_span as f64 / l;
                let m = self.m;
                let row = &ph.table[e * m * 4..(e + 1) * m * 4];
                for j in 0..m {
                    let d = &row[j * 4..j * 4 + 4];
                    shape[j] = hn[0] * d[0] + hn[1] * d[1] + hn[2] * d[2] + hn[3] * d[3];
                    slope[j] = (hs[0] * d[0] + hs[1] * d[1] + hs[2] * d[2] + hs[3] * d[3]) * per_m;
                }
                (0, m)
            }
        }
    }

    /// `dy/dt` at state `y`, every collector displaced by `dx` along the track.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn rates(
        &self,
        y: &[f64],
        dx: f64,
        inputs: &StepInputs,
        heave: VehicleHeave,
        out: &mut [f64],
        shape: &mut [f64],
        slope: &mut [f64],
        mut at: Option<&mut [AtCollector; 2]>,
    ) {
        let p = &self.params;
        let m = self.m;
        let phase = self.phase();
        let v = inputs.speed;
        let mut range = [(0usize, 0usize); 2];
        for k in 0..self.c {
            range[k] = self.shapes(
                k,
                dx,
                &mut shape[k * m..(k + 1) * m],
                &mut slope[k * m..(k + 1) * m],
            );
        }
        let single_sided = p.arrangement == BrushArrangement::SingleSided;
        let mut force = [[0.0f64; 2]; 2];
        for i in 0..2 {
            let coef = &self.coef[phase][i];
            let oq = self.q_offset(i);
            let od = oq + 2 * m;
            let preload = if i == UPPER { -p.preload } else { p.preload };
            for k in 0..self.c {
                let (lo, hi) = range[k];
                let sh = &shape[k * m..(k + 1) * m];
                let mut y_under = y[oq + lo] * sh[lo];
                let mut v_under = y[od + lo] * sh[lo];
                for j in lo + 1..hi {
                    y_under += y[oq + j] * sh[j];
                    v_under += y[od + j] * sh[j];
                }
                if p.convective_term {
                    let sl = &slope[k * m..(k + 1) * m];
                    let mut d = 0.0;
                    for j in lo..hi {
                        d += y[oq + j] * sl[j];
                    }
                    v_under += v * d;
                }
                let (r, dr) = self.profile(i, k, dx);
                let (yc, vc) = (y[2 * k], y[2 * k + 1]);
                let c_brush = match (k, inputs.brush_damping) {
                    (0, Some(c)) => c,
                    _ => p.brushes[i].damping,
                };
                // eq 17 without the preload, on the rail surface (deflection + irregularity).
                let f = p.brushes[i].spring_rate * (yc - (y_under + r))
                    + c_brush * (vc - (v_under + v * dr));
                force[i][k] = f;
                if let Some(at) = at.as_deref_mut() {
                    at[k].y_under[i] = y_under + r;
                    at[k].force[i] = f;
                }
            }
            // eq 18 per window mode: damping, stiffness, gravity, then each brush force.
            for j in 0..m {
                out[oq + j] = y[od + j];
                out[od + j] =
                    coef.gravity[j] - (coef.damp[j] * y[od + j] + coef.omega_sq[j] * y[oq + j]);
            }
            for k in 0..self.c {
                let (lo, hi) = range[k];
                let sh = &shape[k * m..(k + 1) * m];
                for j in lo..hi {
                    let gain_shape = sh[j] * coef.gain;
                    if single_sided {
                        out[od + j] += gain_shape * preload;
                    }
                    out[od + j] += gain_shape * force[i][k];
                }
            }
        }
        let inv_m = 1.0 / p.collector_mass;
        for k in 0..self.c {
            let (yc, vc) = (y[2 * k], y[2 * k + 1]);
            let actuator = if k == 0 { inputs.damper_force } else { 0.0 };
            // eq 8 plus the collector–vehicle suspension acting on the relative motion.
            let vehicle = actuator
                - p.vehicle_damping * (vc - heave.vel)
                - self.window.suspension_stiffness * (yc - self.y_eq - heave.disp);
            let free = p.weight_fraction * G + vehicle * inv_m;
            out[2 * k] = vc;
            out[2 * k + 1] = free - (force[UPPER][k] + force[LOWER][k]) * inv_m;
        }
        if let Some(at) = at {
            for (k, a) in at.iter_mut().enumerate().take(self.c) {
                let (lo, hi) = range[k];
                let sh = &shape[k * m..(k + 1) * m];
                for i in 0..2 {
                    let od = self.q_offset(i) + 2 * m;
                    a.acc_under[i] = (lo..hi).map(|j| out[od + j] * sh[j]).sum();
                }
            }
        }
    }

    fn update_outputs(&mut self, inputs: &StepInputs, heave: VehicleHeave, entered: bool) {
        let mut work = std::mem::take(&mut self.work.k[0]);
        let mut shape = std::mem::take(&mut self.work.shape);
        let mut slope = std::mem::take(&mut self.work.slope);
        let mut at = [AtCollector::default(); 2];
        self.rates(
            &self.y,
            0.0,
            inputs,
            heave,
            &mut work,
            &mut shape,
            &mut slope,
            Some(&mut at),
        );
        let p = &self.params;
        let l = p.span;
        let pressure = |a: &AtCollector| {
            [
                p.preload - a.force[UPPER] + p.brush_mass * a.acc_under[UPPER],
                p.preload + a.force[LOWER] - p.brush_mass * a.acc_under[LOWER],
            ]
        };
        let mid = (self.window.spans_behind as f64 + 0.5) * l;
        let lead = Outputs {
            time: self.time,
            position: self.global_x(0, 0.0),
            speed: inputs.speed,
            span_index: self.span_index[0],
            span_phase: self.span_pos[0] / l,
            collector_disp: self.y[0],
            collector_vel: self.y[1],
            collector_acc: work[1],
            rail_under: at[0].y_under,
            rail_midspan: [
                self.rail_deflection(UPPER, mid),
                self.rail_deflection(LOWER, mid),
            ],
            brush_pressure: pressure(&at[0]),
            span_entered: entered,
        };
        let trailing = (self.c == 2).then(|| CollectorOutputs {
            position: self.global_x(1, 0.0),
            disp: self.y[2],
            vel: self.y[3],
            acc: work[3],
            rail_under: at[1].y_under,
            brush_pressure: pressure(&at[1]),
        });
        self.outputs = WindowOutputs { lead, trailing };
        self.work.k[0] = work;
        self.work.shape = shape;
        self.work.slope = slope;
    }
}
