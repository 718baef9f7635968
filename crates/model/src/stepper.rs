//! The stepper: span tracking, the support split, the span reset and RK4 substeps.

use nalgebra::{SVector, Vector2};

use super::equations::*;
use super::integrator::{IntegrationParameters, Stage, rk4_step};
use super::params::*;
use super::state::{Outputs, State};
use super::track::{RailDefect, SpanChange, Track};

/// The simulator: parameters, state, and span tracking.
#[derive(Clone, Debug)]
pub struct Model<const N: usize> {
    params: ModelParams,
    integration: IntegrationParameters,
    /// What the parameters give: one value, replaced whole when the parameters change, so
    /// nothing can restore values of older parameters.
    base: Derived<N>,
    /// What is in force on the current span: `base` on the span change factors
    /// `(sag, stiffness)` taken when the span was entered.
    span_values: Derived<N>,
    span_factors: (f64, f64),
    /// Rail defects and span changes (faults); empty for the report's rail.
    track: Track,
    /// Rail height under the brushes during the current substep (`None`: no defect here).
    rail_height: Option<RailHeight>,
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
    here_height: Option<RailHeight>,
    /// Half-step phase advance for `advance_key = (speed, h)`: one `sin_cos` per change.
    advance: Phase,
    advance_key: (f64, f64),
    outputs: Outputs,
}

/// What the model derives from its parameters: the equations' coefficients and the rail
/// modes' state at a span entry.
#[derive(Clone, Copy, Debug)]
struct Derived<const N: usize> {
    coef: Coefficients<N>,
    initial: [SVector<f64, N>; 2],
}

impl<const N: usize> Derived<N> {
    fn of(params: &ModelParams) -> Derived<N> {
        Derived {
            coef: Coefficients::new(params),
            initial: span_entry_state::<N>(params),
        }
    }

    /// On a changed span: stiffness scales ω², and the static state it is entered with
    /// follows 1/stiffness (eq 11) times the sag factor.
    fn on_span(&self, (sag, stiffness): (f64, f64)) -> Derived<N> {
        let coef = if stiffness == 1.0 {
            self.coef
        } else {
            self.coef.with_rail_stiffness(stiffness)
        };
        let k = sag / stiffness;
        let initial = if k == 1.0 {
            self.initial
        } else {
            [self.initial[0] * k, self.initial[1] * k]
        };
        Derived { coef, initial }
    }
}

/// Support crossings one RK4 substep may take. Validated speeds (at most
/// [`crate::units::MAX_SPEED`]) cross a support a few times per substep at most;
/// the bound makes the step loop finite for any input, even NaN or 1e30 m/s.
pub const MAX_CROSSINGS_PER_SUBSTEP: u32 = 1024;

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
        let base = Derived::<N>::of(&params);
        let state = State {
            collector: Vector2::new(initial_collector_disp(&params), 0.0),
            rail_amp: base.initial,
            rail_vel: [SVector::zeros(); 2],
        };
        let rest = StepInputs::passive(0.0);
        let phase = (0.0, 1.0);
        let here = evaluate(&base.coef, &state, phase, &drive(&params, &rest, None));
        let mut model = Model {
            params,
            integration,
            base,
            span_values: base,
            span_factors: (1.0, 1.0),
            track: Track::default(),
            rail_height: None,
            state,
            time: 0.0,
            span_index: 0,
            span_pos: 0.0,
            phase,
            here,
            here_inputs: rest,
            here_height: None,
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

    /// Swap in new parameters (same mode count; the span should not change) from the next
    /// step on; `p` gets the old ones. The state carries on; what the parameters give is
    /// replaced whole (it holds on every span from now on), the cached evaluation is
    /// recomputed (no allocation).
    pub fn swap_params(&mut self, p: &mut ModelParams) {
        std::mem::swap(&mut self.params, p);
        self.base = Derived::of(&self.params);
        self.span_values = self.base.on_span(self.span_factors);
        self.here = self.eval(&self.state, self.phase, &self.here_inputs);
        // The phase advance depends on the span (wavenumber): recompute on the next step.
        self.advance_key = (f64::NAN, f64::NAN);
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
        evaluate(
            &self.span_values.coef,
            s,
            phase,
            &drive(&self.params, inputs, self.rail_height),
        )
    }

    /// Set the rail defect (a fault), from the next step; `None` restores the rail.
    pub fn set_rail_defect(&mut self, defect: Option<RailDefect>) {
        self.track.defect = defect;
    }

    /// Set the span changes (faults): they apply to spans entered from now on.
    /// At most [`MAX_SPAN_CHANGES`](super::track::MAX_SPAN_CHANGES); the rest are ignored.
    pub fn set_span_changes(&mut self, changes: &[SpanChange]) {
        self.track.set_changes(changes);
    }

    /// Whether the model evaluates with its cached evaluation for these inputs here.
    fn cached(&self, inputs: &StepInputs) -> bool {
        self.here_inputs == *inputs && self.here_height == self.rail_height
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
        // Bounded: a speed far beyond the validated range makes `tau` round to
        // nothing, and `h -= tau` would then never reach zero.
        for _ in 0..MAX_CROSSINGS_PER_SUBSTEP {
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
        // Only reached with an unvalidated speed: the rest of the substep stays on this span.
        let end = (self.span_pos + v * h).clamp(0.0, span);
        self.integrate(h, end, inputs);
        entered
    }

    /// One RK4 step of `h` s ending at span position `end`.
    fn integrate(&mut self, h: f64, end: f64, inputs: &StepInputs) {
        if h <= 0.0 {
            return;
        }
        if let Some(d) = &self.track.defect {
            // Held over the substep at its midpoint, like the speed (zero-order hold).
            let mid = 0.5 * (self.span_pos + end);
            self.rail_height = d.height_at(self.span_index, mid, self.params.span, inputs.speed);
        } else {
            self.rail_height = None;
        }
        let k1 = if self.cached(inputs) {
            self.here.rate
        } else {
            self.eval(&self.state, self.phase, inputs).rate
        };
        if self.advance_key != (inputs.speed, h) {
            self.advance_key = (inputs.speed, h);
            self.advance = half_step_advance(self.span_values.coef.wavenumber1(), inputs.speed, h);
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
        self.here_height = self.rail_height;
    }

    /// The collector passes a support: the rail modes restart from the span's initial condition.
    fn enter_span(&mut self, dir: i64, inputs: &StepInputs) {
        self.span_index += dir;
        self.span_pos = if dir > 0 { 0.0 } else { self.params.span };
        self.phase = if dir > 0 { (0.0, 1.0) } else { (0.0, -1.0) };
        self.span_factors = if self.track.is_empty() {
            (1.0, 1.0)
        } else {
            self.track.factors(self.span_index)
        };
        self.span_values = self.base.on_span(self.span_factors);
        self.state.rail_amp = self.span_values.initial;
        self.state.rail_vel = [SVector::zeros(); 2];
        self.here = self.eval(&self.state, self.phase, inputs);
        self.here_inputs = *inputs;
        self.here_height = self.rail_height;
    }

    fn update_outputs(&mut self, inputs: &StepInputs, entered: bool) {
        if !self.cached(inputs) {
            self.here = self.eval(&self.state, self.phase, inputs);
            self.here_inputs = *inputs;
            self.here_height = self.rail_height;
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
fn drive(params: &ModelParams, inputs: &StepInputs, rail_height: Option<RailHeight>) -> Drive {
    let c = |i: usize| inputs.brush_damping.unwrap_or(params.brushes[i].damping);
    Drive {
        speed: inputs.speed,
        damper_force: inputs.damper_force,
        brush_damping: [c(0), c(1)],
        rail_height,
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
