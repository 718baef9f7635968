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
    /// Brushes off their rail (one-sided contact only; always `[false; 2]` for linear).
    brush_off: [bool; 2],
    /// `brush_off` when `here` was evaluated.
    here_off: [bool; 2],
    /// Lift-offs and re-contacts since the start, per brush.
    contact_events: [u64; 2],
    /// Lift-offs since the start, per brush (located in a step or decided at a span entry).
    lift_offs: [u64; 2],
    /// The last contact change located inside a step.
    last_contact_change: Option<ContactChange>,
    /// Time integrated so far in the current step, s (for the time of a contact change).
    elapsed: f64,
    /// Substeps whose contact changes exceeded [`MAX_CONTACT_EVENTS_PER_SUBSTEP`]: the
    /// rest of such a substep was taken without further splits.
    unlocated_contact_events: u64,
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

/// Contact changes (lift-offs and re-contacts) located inside one RK4 substep; more are
/// left to the substep's end and counted (`Model::unlocated_contact_events`).
pub const MAX_CONTACT_EVENTS_PER_SUBSTEP: u32 = 8;

/// Root-finding iterations that locate one contact change (Illinois' method; it needs
/// about ten to reach the tolerance, the bound keeps the step finite for any input).
const MAX_LOCATE_ITERATIONS: u32 = 60;

/// Width of the bracket, as a share of the substep, at which a contact change is taken
/// as located: 1e-9 of 0.1 ms is 1e-13 s, where the pressure moves by about 1e-8 N on
/// Table 1, far below the step's own error. Much tighter and the bracket's ends differ
/// by less than the pressure's rounding, and the iterations stall on noise.
const LOCATE_TOLERANCE: f64 = 1e-9;

/// A brush leaving its rail or coming back, located inside a step.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactChange {
    /// When, s.
    pub time: f64,
    /// Which brush ([`UPPER`] or [`LOWER`]).
    pub brush: usize,
    /// `true` for a lift-off, `false` for a re-contact.
    pub lift_off: bool,
}

/// One RK4 substep computed but not yet taken: what `commit` stores.
#[derive(Clone, Copy, Debug)]
struct Substep<const N: usize> {
    state: State<N>,
    phase: Phase,
    here: Evaluation<N>,
    rail_height: Option<RailHeight>,
    advance: Phase,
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
        let here = evaluate(
            &base.coef,
            &state,
            phase,
            &drive(&params, &rest, None, [false; 2]),
        );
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
            brush_off: [false; 2],
            here_off: [false; 2],
            contact_events: [0; 2],
            lift_offs: [0; 2],
            last_contact_change: None,
            elapsed: 0.0,
            unlocated_contact_events: 0,
            advance: (0.0, 1.0),
            advance_key: (0.0, 0.0),
            outputs: Outputs::default(),
        };
        model.decide_contact(&rest);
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
        // A new preload or spring rate moves the zero of the pressure: no event to locate.
        let inputs = self.here_inputs;
        self.decide_contact(&inputs);
    }

    /// Whether each brush is on its rail (always both for the report's linear contact).
    pub fn in_contact(&self) -> [bool; 2] {
        [!self.brush_off[UPPER], !self.brush_off[LOWER]]
    }

    /// Lift-offs and re-contacts since the start, per brush (one-sided contact).
    pub fn contact_events(&self) -> [u64; 2] {
        self.contact_events
    }

    /// Lift-offs since the start, per brush: located inside a step, or decided where a
    /// span entry's rail reset leaves a brush without pressure.
    pub fn lift_offs(&self) -> [u64; 2] {
        self.lift_offs
    }

    /// The last lift-off or re-contact located inside a step (not those decided at a
    /// span entry, where the rails reset).
    pub fn last_contact_change(&self) -> Option<ContactChange> {
        self.last_contact_change
    }

    /// Substeps with more contact changes than [`MAX_CONTACT_EVENTS_PER_SUBSTEP`], whose
    /// rest was taken unsplit (zero for any validated input seen so far).
    pub fn unlocated_contact_events(&self) -> u64 {
        self.unlocated_contact_events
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
        self.eval_at(s, phase, inputs, self.rail_height)
    }

    #[inline(always)]
    fn eval_at(
        &self,
        s: &State<N>,
        phase: Phase,
        inputs: &StepInputs,
        height: Option<RailHeight>,
    ) -> Evaluation<N> {
        evaluate(
            &self.span_values.coef,
            s,
            phase,
            &drive(&self.params, inputs, height, self.brush_off),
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
        self.cached_for(inputs, self.rail_height)
    }

    /// Whether the cached evaluation is for these inputs, this rail height and the brushes
    /// on and off as they are now.
    #[inline(always)]
    fn cached_for(&self, inputs: &StepInputs, height: Option<RailHeight>) -> bool {
        self.here_inputs == *inputs && self.here_height == height && self.here_off == self.brush_off
    }

    /// Advance one plant step `dt` with inputs held constant.
    pub fn step(&mut self, inputs: &StepInputs) {
        let h = self.integration.h();
        let mut entered = false;
        self.elapsed = 0.0;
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

    /// One RK4 step of `h` s ending at span position `end`; with one-sided contact, split
    /// where a brush lifts off or comes back.
    fn integrate(&mut self, h: f64, end: f64, inputs: &StepInputs) {
        if h <= 0.0 {
            return;
        }
        let step = self.substep(h, end, inputs);
        if self.params.contact == ContactModel::Unilateral
            && self.switching(&step.here) != [false; 2]
        {
            self.split_at_contact(h, end, inputs, step);
            return;
        }
        self.commit(step, h, end, inputs);
    }

    /// The RK4 step of `h` s from here to span position `end`, not yet taken.
    #[inline(always)]
    fn substep(&self, h: f64, end: f64, inputs: &StepInputs) -> Substep<N> {
        let rail_height = match &self.track.defect {
            // Held over the substep at its midpoint, like the speed (zero-order hold).
            Some(d) => {
                let mid = 0.5 * (self.span_pos + end);
                d.height_at(self.span_index, mid, self.params.span, inputs.speed)
            }
            None => None,
        };
        let k1 = if self.cached_for(inputs, rail_height) {
            self.here.rate
        } else {
            self.eval_at(&self.state, self.phase, inputs, rail_height)
                .rate
        };
        let advance = if self.advance_key == (inputs.speed, h) {
            self.advance
        } else {
            half_step_advance(self.span_values.coef.wavenumber1(), inputs.speed, h)
        };
        let half = rotate(self.phase, advance);
        let full = rotate(half, advance);
        let state = rk4_step(&self.state, &k1, h, |stage: Stage, y: &State<N>| {
            let phase = if stage == Stage::Half { half } else { full };
            self.eval_at(y, phase, inputs, rail_height).rate
        });
        let here = self.eval_at(&state, full, inputs, rail_height);
        Substep {
            state,
            phase: full,
            here,
            rail_height,
            advance,
        }
    }

    /// Take a computed substep of `h` s, ending at span position `end`.
    #[inline(always)]
    fn commit(&mut self, step: Substep<N>, h: f64, end: f64, inputs: &StepInputs) {
        self.rail_height = step.rail_height;
        self.elapsed += h;
        self.advance_key = (inputs.speed, h);
        self.advance = step.advance;
        self.state = step.state;
        self.span_pos = end;
        self.phase = step.phase;
        self.here = step.here;
        self.here_inputs = *inputs;
        self.here_height = self.rail_height;
        self.here_off = self.brush_off;
    }

    /// The linear pressure of each brush, `P0 ∓ f` (no brush inertia: the one-sided brush
    /// is massless), from an evaluation: its zero is where a brush lifts off or returns.
    #[inline(always)]
    fn linear_pressure(&self, e: &Evaluation<N>) -> [f64; 2] {
        let p0 = self.params.preload;
        [p0 - e.spring_force[UPPER], p0 + e.spring_force[LOWER]]
    }

    /// Which brushes change contact at evaluation `e`: on with pressure at or below zero
    /// (lift-off), off with pressure above zero (re-contact).
    #[inline(always)]
    fn switching(&self, e: &Evaluation<N>) -> [bool; 2] {
        let p = self.linear_pressure(e);
        [0, 1].map(|i| {
            if self.brush_off[i] {
                p[i] > 0.0
            } else {
                p[i] <= 0.0
            }
        })
    }

    /// Set each brush on or off by the sign of its linear pressure, without locating
    /// anything: at the start, on a span entry (the rails reset) and on new parameters.
    fn decide_contact(&mut self, inputs: &StepInputs) {
        if self.params.contact != ContactModel::Unilateral {
            return;
        }
        let p = self.linear_pressure(&self.here);
        let off = [p[UPPER] <= 0.0, p[LOWER] <= 0.0];
        for i in [UPPER, LOWER] {
            self.lift_offs[i] += (off[i] && !self.brush_off[i]) as u64;
        }
        if off != self.brush_off {
            self.brush_off = off;
            self.here = self.eval(&self.state, self.phase, inputs);
            self.here_off = off;
        }
    }

    /// Integrate `h` s to `end` in pieces that end where a brush's contact changes:
    /// each change located by Illinois' method on the RK4 step's length, so the step's
    /// order holds through it. `first` is the unsplit attempt, which showed a change.
    fn split_at_contact(&mut self, mut h: f64, end: f64, inputs: &StepInputs, first: Substep<N>) {
        let mut step = first;
        for _ in 0..MAX_CONTACT_EVENTS_PER_SUBSTEP {
            let switching = self.switching(&step.here);
            if switching == [false; 2] {
                self.commit(step, h, end, inputs);
                return;
            }
            let start = self.span_pos;
            let at = |tau: f64| start + (end - start) * (tau / h);
            // Here, for this piece's inputs and rail height (the cached evaluation may be
            // for the last tick's inputs): which side of each zero the piece starts on.
            let here = if self.cached_for(inputs, step.rail_height) {
                self.here
            } else {
                self.eval_at(&self.state, self.phase, inputs, step.rail_height)
            };
            // The earliest change among the brushes that change over the piece.
            let mut first_change: Option<(f64, Substep<N>)> = None;
            for i in (0..2).filter(|&i| switching[i]) {
                let (tau, sub) = self.locate(i, h, &here, &step, &at, inputs);
                if first_change.as_ref().is_none_or(|(t, _)| tau < *t) {
                    first_change = Some((tau, sub));
                }
            }
            let Some((tau, sub)) = first_change else {
                unreachable!("a brush switches, so one change is located")
            };
            let rest = h - tau;
            let last = rest <= 0.0;
            let now = if tau > 0.0 {
                self.commit(sub, tau, if last { end } else { at(tau) }, inputs);
                self.switching(&self.here)
            } else {
                self.switching(&here)
            };
            // Every brush whose pressure has crossed here changes (both, at a shared zero).
            for i in (0..2).filter(|&i| now[i]) {
                self.brush_off[i] = !self.brush_off[i];
                self.contact_events[i] += 1;
                self.lift_offs[i] += self.brush_off[i] as u64;
                self.last_contact_change = Some(ContactChange {
                    time: self.time + self.elapsed,
                    brush: i,
                    lift_off: self.brush_off[i],
                });
            }
            self.here = self.eval(&self.state, self.phase, inputs);
            self.here_off = self.brush_off;
            if last {
                return;
            }
            h = rest;
            step = self.substep(h, end, inputs);
        }
        self.unlocated_contact_events += 1;
        self.commit(step, h, end, inputs);
    }

    /// Where in the piece of `h` s brush `i`'s pressure crosses zero (from `here`, the
    /// piece's start, to `whole`, its end): the shortest step found on the far side of the
    /// zero, within [`LOCATE_TOLERANCE`], and that step.
    fn locate(
        &self,
        i: usize,
        h: f64,
        here: &Evaluation<N>,
        whole: &Substep<N>,
        at: &impl Fn(f64) -> f64,
        inputs: &StepInputs,
    ) -> (f64, Substep<N>) {
        // Whether the change is behind at `e`, and a value that falls through zero there
        // (an on brush lifts off at pressure <= 0, an off one returns at pressure > 0).
        let side = |e: &Evaluation<N>| {
            let p = self.linear_pressure(e)[i];
            if self.brush_off[i] {
                (p > 0.0, -p)
            } else {
                (p <= 0.0, p)
            }
        };
        let (past, g0) = side(here);
        if past {
            // Already past it here (a reset or new parameters put it there): change now.
            return (0.0, *whole);
        }
        let (mut a, mut ga) = (0.0, g0);
        let (mut b, mut gb, mut at_b) = (h, side(&whole.here).1, *whole);
        let mut last_kept = 0i8;
        for _ in 0..MAX_LOCATE_ITERATIONS {
            if b - a <= LOCATE_TOLERANCE * h {
                break;
            }
            let mut t = b - gb * (b - a) / (gb - ga);
            if !(t > a && t < b) {
                t = 0.5 * (a + b);
            }
            let sub = self.substep(t, at(t), inputs);
            let (past, g) = side(&sub.here);
            if past {
                (b, gb, at_b) = (t, g, sub);
                // Illinois: the end kept twice running has its value halved.
                if last_kept == 1 {
                    ga *= 0.5;
                }
                last_kept = 1;
            } else {
                (a, ga) = (t, g);
                if last_kept == -1 {
                    gb *= 0.5;
                }
                last_kept = -1;
            }
        }
        (b, at_b)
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
        self.here_off = self.brush_off;
        self.decide_contact(inputs);
    }

    fn update_outputs(&mut self, inputs: &StepInputs, entered: bool) {
        if !self.cached(inputs) {
            self.here = self.eval(&self.state, self.phase, inputs);
            self.here_inputs = *inputs;
            self.here_height = self.rail_height;
            self.here_off = self.brush_off;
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
                if self.brush_off[UPPER] {
                    0.0
                } else {
                    p.preload - e.spring_force[UPPER] + p.brush_mass * e.rail_acc_under[UPPER]
                },
                if self.brush_off[LOWER] {
                    0.0
                } else {
                    p.preload + e.spring_force[LOWER] - p.brush_mass * e.rail_acc_under[LOWER]
                },
            ],
            brush_gap: self.gaps(&e),
            span_entered: entered,
        };
    }

    /// How far each off brush is from touching, m: its negative pressure over its spring
    /// rate (the brush-to-rail distance for undamped brushes); zero while on.
    fn gaps(&self, e: &Evaluation<N>) -> [f64; 2] {
        let p = self.linear_pressure(e);
        [0, 1].map(|i| {
            if self.brush_off[i] {
                (-p[i]).max(0.0) / self.params.brushes[i].spring_rate
            } else {
                0.0
            }
        })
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
fn drive(
    params: &ModelParams,
    inputs: &StepInputs,
    rail_height: Option<RailHeight>,
    brush_off: [bool; 2],
) -> Drive {
    let c = |i: usize| inputs.brush_damping.unwrap_or(params.brushes[i].damping);
    Drive {
        speed: inputs.speed,
        damper_force: inputs.damper_force,
        brush_damping: [c(0), c(1)],
        rail_height,
        brush_off,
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
