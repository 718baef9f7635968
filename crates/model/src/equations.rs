//! Eqs 8, 17 and 18: the rates of the collector and rail-mode states, written once
//! over [`Real`] so the scalar model and the batch kernel share them.

use nalgebra::{SVector, Vector2};

use super::lanes::Real;
use super::params::*;
use super::state::State;
use crate::units::G;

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
    /// The brush force at zero pressure, `+P0` upper and `−P0` lower: an off brush's.
    zero_pressure_force: [T; 2],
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
            zero_pressure_force: [
                t(params.zero_pressure_force(UPPER)),
                t(params.zero_pressure_force(LOWER)),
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

    /// The same coefficients with every rail's modal stiffness `ω_in²` times `factor`
    /// (frequencies `√factor ×`, the modal damping ratio kept).
    pub fn with_rail_stiffness(&self, factor: f64) -> Coefficients<N, T> {
        let mut c = *self;
        let (k, r) = (T::from(factor), T::from(factor.sqrt()));
        for i in 0..2 {
            c.omega_sq[i] *= k;
            c.rail_damp[i] *= r;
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
    /// Rail height change under each brush (a defect), or `None`: the report's rail.
    pub rail_height: Option<RailHeight<T>>,
    /// Brushes off their rail (one-sided contact): each transmits no force, its force held
    /// at the zero-pressure value. Always `[false; 2]` for the report's linear contact.
    pub brush_off: [bool; 2],
}

/// A change of rail height under the brushes, beyond the modal displacement: it enters
/// the brush spring (`height`) and damper (`rate`). Positive downward.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RailHeight<T: Real = f64> {
    /// Height under the upper and lower brush, m.
    pub height: [T; 2],
    /// Its rate of change as the collector moves (`v · dh/dx`), m/s.
    pub rate: [T; 2],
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
    /// Brush spring and damper force `K_i(Y_c − Y_ic) + C_i(Ẏ_c − Ẏ_ic)`, linear: for an
    /// off brush, the force it would have (its pressure's sign says when it comes back).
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
    // What each brush transmits: its linear force, or for a brush off the rail the force
    // at which its pressure is zero (so the rail and the collector feel no pull; a branch,
    // not a multiply, so a brush in contact does the report's operations bit for bit).
    let mut transmitted = [T::zero(); 2];
    // A term whose coefficient is exactly zero is left out, not multiplied by zero (`0·x`
    // is ±0 and adds nothing; only the sign of a zero force could differ): the report's
    // undamped brushes and a passive collector skip a fifth of the operations. The scalar
    // model and the batch kernel make the same choice, so they stay equal bit for bit.
    let brush_damped = [!d.brush_damping[0].is_zero(), !d.brush_damping[1].is_zero()];
    // The parts of each rate that do not depend on the brush forces are summed first, and
    // the phase products are formed before the state is read, so each RK4 stage's
    // state-to-rate dependency chain is as short as the equations allow (a sweep is bound
    // by that chain's latency, not by the count of operations).
    for i in 0..2 {
        let gain_shape = shape * c.force_gain[i];
        let y_under = modal_sum(&s.rail_amp[i], &shape);
        // eq 17 without the preload: the brush spring and damper. A rail height change
        // (a fault) is one more term; without one the operations are the report's.
        let dy = match &d.rail_height {
            None => yc - y_under,
            Some(r) => (yc - y_under) - r.height[i],
        };
        let mut f = c.spring_rate[i] * dy;
        if brush_damped[i] {
            let mut v_under = modal_sum(&s.rail_vel[i], &shape);
            if c.convective_term {
                v_under += d.speed * modal_sum(&s.rail_amp[i], &slope);
            }
            let dv = match &d.rail_height {
                None => vc - v_under,
                Some(r) => (vc - v_under) - r.rate[i],
            };
            f += d.brush_damping[i] * dv;
        }
        // eq 18: modal damping, stiffness, gravity and the preload, then the brush force.
        let mut free = c.gravity
            - (c.rail_damp[i].component_mul(&s.rail_vel[i])
                + c.omega_sq[i].component_mul(&s.rail_amp[i]));
        if c.single_sided {
            free += gain_shape * c.rail_preload[i];
        }
        let f_rail = if d.brush_off[i] {
            c.zero_pressure_force[i]
        } else {
            f
        };
        let acc = free + gain_shape * f_rail;
        rail_under[i] = y_under;
        rail_acc_under[i] = modal_sum(&acc, &shape);
        spring_force[i] = f;
        transmitted[i] = f_rail;
        rate.rail_vel[i] = acc;
    }
    // eq 8 solved for the collector acceleration, plus the collector–vehicle damper.
    let free_c = if c.vehicle_damping.is_zero() && d.damper_force.is_zero() {
        // `(0 − 0·v)/M_c` is a zero for any finite v: the sum is the same, and loop-invariant.
        c.collector_gravity + T::zero()
    } else {
        c.collector_gravity + (d.damper_force - c.vehicle_damping * vc) * c.inv_collector_mass
    };
    let acc_c = free_c - (transmitted[UPPER] + transmitted[LOWER]) * c.inv_collector_mass;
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
