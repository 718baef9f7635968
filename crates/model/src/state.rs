//! The integrated state and the outputs reported after a step.

use nalgebra::{SVector, Vector2};

use super::integrator::OdeState;
use super::lanes::Real;

/// The integrated state: collector (eq 20) and rail modes (eq 18) of the current span.
///
/// `T` is `f64`, or [`Lanes`](crate::Lanes) for several independent runs at once.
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
    /// Brush-to-rail contact pressure, N; positive while pressing (eqs 4/17). With
    /// one-sided contact, exactly zero while the brush is off its rail.
    pub brush_pressure: [f64; 2],
    /// How far each brush is off its rail, m (one-sided contact; zero while on, and always
    /// zero for the report's linear contact, whose brushes never leave).
    pub brush_gap: [f64; 2],
    /// The collector entered at least one new span during the last step.
    pub span_entered: bool,
}

/// Contact lost at a brush with contact pressure `pressure` (N): at or below zero. The one
/// definition, for either contact model (a brush off its rail has pressure exactly zero);
/// [`Outputs::contact_lost`] and the offline statistics' counts, scalar and over lanes,
/// all call it.
#[inline(always)]
pub fn contact_lost(pressure: f64) -> bool {
    pressure <= 0.0
}

impl Outputs {
    /// Contact lost at brush `i`: [`contact_lost`] of its pressure.
    pub fn contact_lost(&self, i: usize) -> bool {
        contact_lost(self.brush_pressure[i])
    }
}
