//! The collector–rail model of the 1972 report, as a pure fixed-step simulator.
//!
//! State: collector displacement and velocity (eq 8/20) and, for each rail, `N`
//! modal amplitudes and velocities of the span that holds the collector (eq 18;
//! `N = 1` gives eqs 19 and 21 term by term). All quantities SI, displacements
//! positive downward. `step` does no I/O, reads no clock and does not allocate.

use nalgebra::{SVector, Vector2};

use crate::integrator::{IntegrationParameters, OdeState, Stage, rk4_step};
use crate::lanes::Real;
use crate::units::G;

/// Index of the upper rail (rail 1 in the report).
pub const UPPER: usize = 0;
/// Index of the lower rail (rail 2 in the report).
pub const LOWER: usize = 1;

/// One rail's first-mode properties; higher modes follow from the beam theory.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RailParams {
    /// First-mode natural frequency `ω_i1`, rad/s (mode n has `n² ω_i1`).
    pub omega1: f64,
    /// Mass per unit length `ρ_i a_i`, kg/m.
    pub mass_per_length: f64,
    /// Modal damping ratio `ξ_i`, the same for every mode.
    pub damping_ratio: f64,
}

/// The spring and damper between the collector body and one brush.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BrushParams {
    /// Spring rate `K_i`, N/m.
    pub spring_rate: f64,
    /// Passive damping coefficient `C_i`, N·s/m.
    pub damping: f64,
}

/// How the brush preload acts on the rails (report section 3).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BrushArrangement {
    /// French Aerotrain: the preload pushes the rails apart (eqs 19/21 `∓P0` terms).
    SingleSided,
    /// TACRV: opposed brushes, the preload puts no net force on the rails.
    DualFacing,
}

/// What the rail modes are set to when the collector enters a span.
#[derive(Clone, Debug, PartialEq)]
pub enum RailInitial {
    /// Static sag under the rail's own weight (eq 11 projected on the modes).
    StaticSag,
    /// Straight, at rest.
    Flat,
    /// Given modal amplitudes (m) per rail, at rest; missing modes are zero.
    Given([Vec<f64>; 2]),
}

/// Where the collector body starts.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum CollectorInitial {
    /// Static equilibrium of eq 8 with the rails undeflected (span start).
    Static,
    /// A given displacement, m, at rest.
    Displacement(f64),
}

/// Physical parameters of the collector and the two rails, SI.
#[derive(Clone, Debug, PartialEq)]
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
#[derive(Clone, Copy, Debug, PartialEq)]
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

/// The integrated state: collector (eq 20) and rail modes (eq 18) of the current span.
///
/// `T` is `f64`, or [`Lanes`](crate::lanes::Lanes) for several independent runs at once.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct State<const N: usize, T: Real = f64> {
    /// Collector displacement `Y_c` and velocity, m and m/s.
    pub collector: Vector2<T>,
    /// Modal amplitudes `A_in` of the upper and lower rail, m.
    pub rail_amp: [SVector<T, N>; 2],
    /// Modal velocities `dA_in/dt`, m/s.
    pub rail_vel: [SVector<T, N>; 2],
}

impl<const N: usize, T: Real> State<N, T> {
    /// All states zero.
    pub fn zeros() -> State<N, T> {
        State {
            collector: Vector2::zeros(),
            rail_amp: [SVector::zeros(); 2],
            rail_vel: [SVector::zeros(); 2],
        }
    }
}

impl<const N: usize> State<N> {
    /// Number of scalar states, `2 + 4N`.
    pub const DIM: usize = 2 + 4 * N;

    /// Scalar state `k` in the order `[Y_c, dY_c, A_1·, A_2·, dA_1·, dA_2·]`.
    pub fn component(&self, k: usize) -> f64 {
        match k {
            0 | 1 => self.collector[k],
            k if k < 2 + 2 * N => self.rail_amp[(k - 2) / N][(k - 2) % N],
            k => self.rail_vel[(k - 2 - 2 * N) / N][(k - 2 - 2 * N) % N],
        }
    }

    /// Mutable scalar state `k`, same order as [`State::component`].
    pub fn component_mut(&mut self, k: usize) -> &mut f64 {
        match k {
            0 | 1 => &mut self.collector[k],
            k if k < 2 + 2 * N => &mut self.rail_amp[(k - 2) / N][(k - 2) % N],
            k => &mut self.rail_vel[(k - 2 - 2 * N) / N][(k - 2 - 2 * N) % N],
        }
    }
}

impl<const N: usize, T: Real> OdeState for State<N, T> {
    type Step = T;
    #[inline(always)]
    fn add_scaled(&self, r: &Self, h: T) -> Self {
        State {
            collector: self.collector + r.collector * h,
            rail_amp: [
                self.rail_amp[0] + r.rail_amp[0] * h,
                self.rail_amp[1] + r.rail_amp[1] * h,
            ],
            rail_vel: [
                self.rail_vel[0] + r.rail_vel[0] * h,
                self.rail_vel[1] + r.rail_vel[1] * h,
            ],
        }
    }
}

/// Everything the model reports after a step, SI.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Outputs {
    /// Simulated time, s.
    pub time: f64,
    /// Vehicle position from the start, m.
    pub position: f64,
    /// Vehicle speed during the last step, m/s.
    pub speed: f64,
    /// Index of the span holding the collector (0 at the start).
    pub span_index: i64,
    /// Position within the span, 0..1.
    pub span_phase: f64,
    /// Collector displacement `Y_c`, m.
    pub collector_disp: f64,
    /// Collector velocity, m/s.
    pub collector_vel: f64,
    /// Collector acceleration, m/s².
    pub collector_acc: f64,
    /// Rail displacement under the collector `Y_ic` (eq 22), m.
    pub rail_under: [f64; 2],
    /// Rail displacement at midspan, m.
    pub rail_midspan: [f64; 2],
    /// Brush-to-rail contact pressure, N; positive while pressing (eqs 4/17).
    pub brush_pressure: [f64; 2],
    /// The collector entered at least one new span during the last step.
    pub span_entered: bool,
}

impl Outputs {
    /// Contact lost at brush `i` (pressure at or below zero).
    pub fn contact_lost(&self, i: usize) -> bool {
        self.brush_pressure[i] <= 0.0
    }
}

/// Coefficients of eqs 8 and 18, precomputed from the parameters.
#[derive(Clone, Copy, Debug)]
pub struct Coefficients<const N: usize, T: Real = f64> {
    /// `ω_in²`.
    omega_sq: [SVector<T, N>; 2],
    /// `2 ξ_i ω_in`.
    rail_damp: [SVector<T, N>; 2],
    /// `2/(ρ_i a_i ℓ)`.
    force_gain: [T; 2],
    /// Gravity forcing `4g/(nπ)` for odd n.
    gravity: SVector<T, N>,
    /// Rail-force preload: `-P0` upper, `+P0` lower (single-sided brushes only).
    rail_preload: [T; 2],
    /// Single-sided brushes: the preload loads the rails.
    single_sided: bool,
    /// `nπ/ℓ` per mode.
    wavenumber: SVector<T, N>,
    /// Brush spring rates `K_i`.
    spring_rate: [T; 2],
    /// `1/M_c`: a multiply, because a vector divide sits on the RK4 stage chain.
    inv_collector_mass: T,
    /// `α g`.
    collector_gravity: T,
    /// Collector–vehicle passive damper.
    vehicle_damping: T,
    /// Include `v ∂Y/∂x` in the brush velocity.
    convective_term: bool,
}

impl<const N: usize, T: Real> Coefficients<N, T> {
    /// Coefficients for `params`, every lane alike.
    pub fn new(params: &ModelParams) -> Coefficients<N, T> {
        let pi = std::f64::consts::PI;
        let t = |x: f64| T::from(x);
        let mut c = Coefficients {
            omega_sq: [SVector::zeros(); 2],
            rail_damp: [SVector::zeros(); 2],
            force_gain: [T::zero(); 2],
            gravity: SVector::zeros(),
            rail_preload: [T::zero(); 2],
            single_sided: params.arrangement == BrushArrangement::SingleSided,
            wavenumber: SVector::zeros(),
            spring_rate: [
                t(params.brushes[0].spring_rate),
                t(params.brushes[1].spring_rate),
            ],
            inv_collector_mass: t(1.0 / params.collector_mass),
            collector_gravity: t(params.weight_fraction * G),
            vehicle_damping: t(params.vehicle_damping),
            convective_term: params.convective_term,
        };
        for n in 1..=N {
            let nf = n as f64;
            c.wavenumber[n - 1] = t(nf * pi / params.span);
            if params.rail_gravity && n % 2 == 1 {
                c.gravity[n - 1] = t(4.0 * G / (nf * pi));
            }
        }
        for i in 0..2 {
            let r = params.rails[i];
            for n in 1..=N {
                let w = (n * n) as f64 * r.omega1;
                c.omega_sq[i][n - 1] = t(w * w);
                c.rail_damp[i][n - 1] = t(2.0 * r.damping_ratio * w);
            }
            c.force_gain[i] = t(2.0 / (r.mass_per_length * params.span));
        }
        if params.arrangement == BrushArrangement::SingleSided {
            c.rail_preload = [t(-params.preload), t(params.preload)];
        }
        c
    }

    /// `π/ℓ`, the first-mode wavenumber.
    pub fn wavenumber1(&self) -> T {
        self.wavenumber[0]
    }
}

/// What drives the equations during a step, in the model's number type.
#[derive(Clone, Copy, Debug)]
pub struct Drive<T: Real = f64> {
    /// Vehicle speed, m/s.
    pub speed: T,
    /// Collector–vehicle actuator force, N.
    pub damper_force: T,
    /// Brush damping coefficients `C_1`, `C_2`, N·s/m.
    pub brush_damping: [T; 2],
}

/// Rates plus the quantities the outputs need, from one evaluation of eqs 8 and 18.
#[derive(Clone, Copy, Debug)]
pub struct Evaluation<const N: usize, T: Real = f64> {
    /// `d state / dt`.
    pub rate: State<N, T>,
    /// Rail displacement under the collector.
    pub rail_under: [T; 2],
    /// Rail acceleration under the collector (modal accelerations only).
    pub rail_acc_under: [T; 2],
    /// Brush spring and damper force `K_i(Y_c − Y_ic) + C_i(Ẏ_c − Ẏ_ic)`.
    pub spring_force: [T; 2],
}

/// `(sin θ, cos θ)` of the first-mode phase `θ = π·pos/ℓ`.
pub type Phase<T = f64> = (T, T);

/// Rotate a phase by an angle given as its `(sin, cos)`.
#[inline(always)]
pub fn rotate<T: Real>((s, c): Phase<T>, (sd, cd): Phase<T>) -> Phase<T> {
    (s * cd + c * sd, c * cd - s * sd)
}

/// Eqs 8 and 18 at first-mode phase `(sin θ, cos θ)`: the one place the physics is written.
#[inline(always)]
pub fn evaluate<const N: usize, T: Real>(
    c: &Coefficients<N, T>,
    s: &State<N, T>,
    (s1, c1): Phase<T>,
    d: &Drive<T>,
) -> Evaluation<N, T> {
    let mut shape = SVector::<T, N>::zeros();
    let mut slope = SVector::<T, N>::zeros();
    // Higher harmonics by the angle-addition recurrence: no trig call here.
    let (mut sn, mut cn) = (s1, c1);
    for n in 0..N {
        shape[n] = sn;
        if c.convective_term {
            slope[n] = cn * c.wavenumber[n];
        }
        if n + 1 < N {
            (sn, cn) = (sn * c1 + cn * s1, cn * c1 - sn * s1);
        }
    }
    let yc = s.collector[0];
    let vc = s.collector[1];
    let mut rate = State {
        collector: Vector2::zeros(),
        rail_amp: s.rail_vel,
        rail_vel: [SVector::zeros(); 2],
    };
    let mut rail_under = [T::zero(); 2];
    let mut rail_acc_under = [T::zero(); 2];
    let mut spring_force = [T::zero(); 2];
    // The parts of each rate that do not depend on the brush forces are summed first, and
    // the phase products are formed before the state is read, so each RK4 stage's
    // state-to-rate dependency chain is as short as the equations allow (a sweep is bound
    // by that chain's latency, not by the count of operations).
    for i in 0..2 {
        let gain_shape = shape * c.force_gain[i];
        let y_under = modal_sum(&s.rail_amp[i], &shape);
        let mut v_under = modal_sum(&s.rail_vel[i], &shape);
        if c.convective_term {
            v_under += d.speed * modal_sum(&s.rail_amp[i], &slope);
        }
        // eq 17 without the preload: the brush spring and damper.
        let f = c.spring_rate[i] * (yc - y_under) + d.brush_damping[i] * (vc - v_under);
        // eq 18: modal damping, stiffness, gravity and the preload, then the brush force.
        let mut free = c.gravity
            - (c.rail_damp[i].component_mul(&s.rail_vel[i])
                + c.omega_sq[i].component_mul(&s.rail_amp[i]));
        if c.single_sided {
            free += gain_shape * c.rail_preload[i];
        }
        let acc = free + gain_shape * f;
        rail_under[i] = y_under;
        rail_acc_under[i] = modal_sum(&acc, &shape);
        spring_force[i] = f;
        rate.rail_vel[i] = acc;
    }
    // eq 8 solved for the collector acceleration, plus the collector–vehicle damper.
    let free_c =
        c.collector_gravity + (d.damper_force - c.vehicle_damping * vc) * c.inv_collector_mass;
    let acc_c = free_c - (spring_force[UPPER] + spring_force[LOWER]) * c.inv_collector_mass;
    rate.collector = Vector2::new(vc, acc_c);
    Evaluation {
        rate,
        rail_under,
        rail_acc_under,
        spring_force,
    }
}

/// Rail modal state at span entry, and at `t = 0`.
pub fn span_entry_state<const N: usize>(params: &ModelParams) -> [SVector<f64, N>; 2] {
    let mut a = [SVector::zeros(); 2];
    for (i, rail) in a.iter_mut().enumerate() {
        for n in 1..=N {
            rail[n - 1] = params.initial_modes(i, n);
        }
    }
    a
}

/// Collector displacement at `t = 0`.
pub fn initial_collector_disp(params: &ModelParams) -> f64 {
    match params.collector_initial {
        CollectorInitial::Static => {
            params.weight_fraction * params.collector_mass * G
                / (params.brushes[0].spring_rate + params.brushes[1].spring_rate)
        }
        CollectorInitial::Displacement(y) => y,
    }
}

/// `Σ a_n b_n`, starting from the first product (nalgebra's `dot` adds it to a zero,
/// one more operation on the stage chain).
#[inline(always)]
fn modal_sum<const N: usize, T: Real>(a: &SVector<T, N>, b: &SVector<T, N>) -> T {
    let mut sum = a[0] * b[0];
    for n in 1..N {
        sum += a[n] * b[n];
    }
    sum
}

/// Rail displacement at midspan from modal amplitudes: `Σ A_n sin(nπ/2)`.
#[inline(always)]
pub fn midspan<const N: usize, T: Real>(amp: &SVector<T, N>) -> T {
    let mut m = T::zero();
    for n in (0..N).step_by(2) {
        // sin((n+1)π/2) = ±1 for odd mode numbers, 0 for even.
        if (n / 2) % 2 == 0 {
            m += amp[n];
        } else {
            m -= amp[n];
        }
    }
    m
}

/// The simulator: parameters, state, and span tracking.
#[derive(Clone, Debug)]
pub struct Model<const N: usize> {
    params: ModelParams,
    integration: IntegrationParameters,
    coef: Coefficients<N>,
    initial: [SVector<f64, N>; 2],
    state: State<N>,
    time: f64,
    span_index: i64,
    /// Position within the current span, m, in `[0, ℓ]`.
    span_pos: f64,
    /// Phase at `span_pos`, carried by rotation from the span entry (exact there).
    phase: Phase,
    /// Evaluation at the current state and `span_pos` for `here_inputs`: the next
    /// step's first RK4 stage and this step's outputs (first same as last).
    here: Evaluation<N>,
    here_inputs: StepInputs,
    /// Half-step phase advance for `advance_key = (speed, h)`: one `sin_cos` per change.
    advance: Phase,
    advance_key: (f64, f64),
    outputs: Outputs,
}

impl<const N: usize> Model<N> {
    /// Build the model at `t = 0`, collector at the start of span 0.
    ///
    /// Panics if `params.modes != N`; callers dispatch on `modes` (see [`crate::dispatch_modes`]).
    pub fn new(params: ModelParams, integration: IntegrationParameters) -> Model<N> {
        assert_eq!(
            params.modes, N,
            "model built for {N} modes, params ask for {}",
            params.modes
        );
        let coef = Coefficients::new(&params);
        let initial = span_entry_state::<N>(&params);
        let state = State {
            collector: Vector2::new(initial_collector_disp(&params), 0.0),
            rail_amp: initial,
            rail_vel: [SVector::zeros(); 2],
        };
        let rest = StepInputs::passive(0.0);
        let phase = (0.0, 1.0);
        let here = evaluate(&coef, &state, phase, &drive(&params, &rest));
        let mut model = Model {
            params,
            integration,
            coef,
            initial,
            state,
            time: 0.0,
            span_index: 0,
            span_pos: 0.0,
            phase,
            here,
            here_inputs: rest,
            advance: (0.0, 1.0),
            advance_key: (0.0, 0.0),
            outputs: Outputs::default(),
        };
        model.update_outputs(&rest, false);
        model
    }

    /// The parameters this model was built from.
    pub fn params(&self) -> &ModelParams {
        &self.params
    }

    /// The step sizes.
    pub fn integration(&self) -> IntegrationParameters {
        self.integration
    }

    /// The current integrated state.
    pub fn state(&self) -> &State<N> {
        &self.state
    }

    /// Outputs after the last step (or at `t = 0`).
    pub fn outputs(&self) -> &Outputs {
        &self.outputs
    }

    #[inline]
    fn eval(&self, s: &State<N>, phase: Phase, inputs: &StepInputs) -> Evaluation<N> {
        evaluate(&self.coef, s, phase, &drive(&self.params, inputs))
    }

    /// Advance one plant step `dt` with inputs held constant.
    pub fn step(&mut self, inputs: &StepInputs) {
        let h = self.integration.h();
        let mut entered = false;
        for _ in 0..self.integration.substeps {
            entered |= self.advance(h, inputs);
        }
        self.time += self.integration.dt;
        self.update_outputs(inputs, entered);
    }

    /// Integrate `h` seconds, splitting the step where the collector crosses a support.
    fn advance(&mut self, mut h: f64, inputs: &StepInputs) -> bool {
        let v = inputs.speed;
        let span = self.params.span;
        let mut entered = false;
        loop {
            let end = self.span_pos + v * h;
            let crossing = if end >= span {
                Some(((span - self.span_pos) / v, 1))
            } else if end < 0.0 {
                Some((-self.span_pos / v, -1))
            } else {
                None
            };
            match crossing {
                None => {
                    self.integrate(h, end, inputs);
                    return entered;
                }
                Some((tau, dir)) => {
                    let tau = tau.clamp(0.0, h);
                    let at_support = if dir > 0 { span } else { 0.0 };
                    self.integrate(tau, at_support, inputs);
                    self.enter_span(dir, inputs);
                    entered = true;
                    h -= tau;
                    if h <= 0.0 {
                        return entered;
                    }
                }
            }
        }
    }

    /// One RK4 step of `h` s ending at span position `end`.
    fn integrate(&mut self, h: f64, end: f64, inputs: &StepInputs) {
        if h <= 0.0 {
            return;
        }
        let k1 = if self.here_inputs == *inputs {
            self.here.rate
        } else {
            self.eval(&self.state, self.phase, inputs).rate
        };
        if self.advance_key != (inputs.speed, h) {
            self.advance_key = (inputs.speed, h);
            self.advance = half_step_advance(self.coef.wavenumber1(), inputs.speed, h);
        }
        let advance = self.advance;
        let half = rotate(self.phase, advance);
        let full = rotate(half, advance);
        self.state = rk4_step(&self.state, &k1, h, |stage: Stage, y: &State<N>| {
            let phase = if stage == Stage::Half { half } else { full };
            self.eval(y, phase, inputs).rate
        });
        self.span_pos = end;
        self.phase = full;
        self.here = self.eval(&self.state, self.phase, inputs);
        self.here_inputs = *inputs;
    }

    /// The collector passes a support: the rail modes restart from the span's initial condition.
    fn enter_span(&mut self, dir: i64, inputs: &StepInputs) {
        self.span_index += dir;
        self.span_pos = if dir > 0 { 0.0 } else { self.params.span };
        self.phase = if dir > 0 { (0.0, 1.0) } else { (0.0, -1.0) };
        self.state.rail_amp = self.initial;
        self.state.rail_vel = [SVector::zeros(); 2];
        self.here = self.eval(&self.state, self.phase, inputs);
        self.here_inputs = *inputs;
    }

    fn update_outputs(&mut self, inputs: &StepInputs, entered: bool) {
        if self.here_inputs != *inputs {
            self.here = self.eval(&self.state, self.phase, inputs);
            self.here_inputs = *inputs;
        }
        let e = self.here;
        let p = &self.params;
        self.outputs = Outputs {
            time: self.time,
            position: self.span_index as f64 * p.span + self.span_pos,
            speed: inputs.speed,
            span_index: self.span_index,
            span_phase: self.span_pos / p.span,
            collector_disp: self.state.collector[0],
            collector_vel: self.state.collector[1],
            collector_acc: e.rate.collector[1],
            rail_under: e.rail_under,
            rail_midspan: [
                midspan(&self.state.rail_amp[UPPER]),
                midspan(&self.state.rail_amp[LOWER]),
            ],
            brush_pressure: [
                p.preload - e.spring_force[UPPER] + p.brush_mass * e.rail_acc_under[UPPER],
                p.preload + e.spring_force[LOWER] - p.brush_mass * e.rail_acc_under[LOWER],
            ],
            span_entered: entered,
        };
    }

    /// The rates `dstate/dt` at `state`, span phase (0..1) and inputs.
    pub fn rates(&self, state: &State<N>, span_phase: f64, inputs: &StepInputs) -> State<N> {
        let theta = span_phase * std::f64::consts::PI;
        self.eval(state, theta.sin_cos(), inputs).rate
    }
}

/// `(sin, cos)` of the first-mode phase advance over half a step: `π v h / 2ℓ`.
#[inline(always)]
pub fn half_step_advance(wavenumber1: f64, speed: f64, h: f64) -> Phase {
    (0.5 * speed * h * wavenumber1).sin_cos()
}

/// The model's drive for `inputs`: commanded brush damping or the passive `C_i`.
#[inline(always)]
fn drive(params: &ModelParams, inputs: &StepInputs) -> Drive {
    let c = |i: usize| inputs.brush_damping.unwrap_or(params.brushes[i].damping);
    Drive {
        speed: inputs.speed,
        damper_force: inputs.damper_force,
        brush_damping: [c(0), c(1)],
    }
}

/// Call a generic function with the model's mode count as a const parameter.
///
/// `dispatch_modes!(n, f, args…)` expands to `match n { 1 => f::<1>(args…), … }`
/// for 1..=8 modes; other values are refused earlier, by config validation.
#[macro_export]
macro_rules! dispatch_modes {
    ($n:expr, $f:ident ( $($arg:expr),* $(,)? )) => {
        match $n {
            1 => $f::<1>($($arg),*),
            2 => $f::<2>($($arg),*),
            3 => $f::<3>($($arg),*),
            4 => $f::<4>($($arg),*),
            5 => $f::<5>($($arg),*),
            6 => $f::<6>($($arg),*),
            7 => $f::<7>($($arg),*),
            8 => $f::<8>($($arg),*),
            n => unreachable!("{n} rail modes: validation allows 1..=8"),
        }
    };
}

/// Largest number of rail modes supported.
pub const MAX_MODES: usize = 8;
