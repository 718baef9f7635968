//! Batched sweep: `LANES` constant-speed runs advanced together through the
//! model's own [`evaluate`], one speed per lane.
//!
//! Each lane does the same IEEE operations in the same order as
//! [`Model`](crate::model::Model) does for that speed (the split at a support, the
//! reset, the phase rotation, the first-same-as-last stage), so a lane's result
//! equals the scalar `collector_hil::offline::sweep::sweep_point` bit for bit; a
//! test holds it to that. Only the layout differs: lanes let the compiler use
//! vector registers; on x86-64 the kernel is compiled for AVX-512F and for AVX2 and
//! picked at run time (a CPU with neither takes the scalar path).

use nalgebra::{SVector, Vector2};

use crate::isa;
use crate::model::{
    Coefficients, ContactModel, Drive, Evaluation, LOWER, ModelParams, Phase, State, UPPER,
    evaluate, half_step_advance, initial_collector_disp, midspan, rotate, span_entry_state,
};
use crate::model::{IntegrationParameters, Rates, Stage, rk4_step};
use crate::model::{Lanes, Real};
use crate::window::{SweepPoint, SweepWindow, sweep_steps};

/// Speeds per batch.
pub const LANES: usize = 8;

type L = Lanes<LANES>;

/// Whether the batched kernel applies: a kernel for this CPU, every speed positive and
/// below one span per substep. It integrates the report's linear contact; for one-sided
/// contact [`sweep_chunk`] says which lanes never reached zero pressure, whose points
/// the one-sided model would give bit for bit.
pub fn fits(params: &ModelParams, integration: IntegrationParameters, speeds: &[f64]) -> bool {
    let h = integration.h();
    (1..=8).contains(&params.modes)
        && isa().is_some()
        && speeds.iter().all(|&v| v > 0.0 && v * h < params.span)
}

/// Sweep points for up to `LANES` speeds (a short chunk is padded by repeating its last
/// speed) with the report's linear contact, and for each whether its linear pressure
/// (`P0 ∓ f`, no brush inertia) was at or below zero at any point where the one-sided
/// model checks it (the start, every substep's end, every span entry). Where it never
/// was, a one-sided run never leaves the rail and does these operations: the point is
/// its point too. Call only where [`fits`] holds.
pub fn sweep_chunk(
    params: &ModelParams,
    integration: IntegrationParameters,
    speeds: &[f64],
    duration: f64,
    window: f64,
) -> Vec<(SweepPoint, bool)> {
    assert!(!speeds.is_empty() && speeds.len() <= LANES);
    let lanes: [f64; LANES] = std::array::from_fn(|i| speeds[i.min(speeds.len() - 1)]);
    let isa = isa().expect("sweep_chunk is called only where batch::fits holds");
    let linear = ModelParams {
        contact: ContactModel::Linear,
        ..params.clone()
    };
    let (points, touched) = per_mode_count::run(isa, &linear, integration, lanes, duration, window);
    (0..speeds.len()).map(|l| (points[l], touched[l])).collect()
}

/// One module per mode count, each with its kernels compiled for each instruction set: the
/// code generator compiles modules apart, so the eight mode counts' kernels (the largest
/// code in the crate, every step inlined) build in parallel instead of as one unit.
macro_rules! per_mode_count {
    ($($module:ident = $n:literal),*) => {
        mod per_mode_count {
            use super::{LANES, SweepPoint, IntegrationParameters, ModelParams};

            $(
            mod $module {
                use super::{LANES, SweepPoint, IntegrationParameters, ModelParams};

                #[cfg(target_arch = "x86_64")]
                #[target_feature(enable = "avx512f")]
                pub(super) fn avx512(
                    params: &ModelParams,
                    integration: IntegrationParameters,
                    speeds: [f64; LANES],
                    duration: f64,
                    window: f64,
                ) -> ([SweepPoint; LANES], [bool; LANES]) {
                    super::super::kernel::<$n>(params, integration, speeds, duration, window)
                }

                #[cfg(target_arch = "x86_64")]
                #[target_feature(enable = "avx2")]
                pub(super) fn avx2(
                    params: &ModelParams,
                    integration: IntegrationParameters,
                    speeds: [f64; LANES],
                    duration: f64,
                    window: f64,
                ) -> ([SweepPoint; LANES], [bool; LANES]) {
                    super::super::kernel::<$n>(params, integration, speeds, duration, window)
                }

                #[cfg(not(target_arch = "x86_64"))]
                pub(super) fn baseline(
                    params: &ModelParams,
                    integration: IntegrationParameters,
                    speeds: [f64; LANES],
                    duration: f64,
                    window: f64,
                ) -> ([SweepPoint; LANES], [bool; LANES]) {
                    super::super::kernel::<$n>(params, integration, speeds, duration, window)
                }
            }
            )*

            /// The kernel for `params.modes` (1..=8) compiled for `isa`.
            pub(super) fn run(
                isa: crate::Isa,
                params: &ModelParams,
                integration: IntegrationParameters,
                speeds: [f64; LANES],
                duration: f64,
                window: f64,
            ) -> ([SweepPoint; LANES], [bool; LANES]) {
                let a = (params, integration, speeds, duration, window);
                match (params.modes, isa) {
                    $(
                    // SAFETY: `isa` says the CPU has the instruction set (see `isa()`).
                    #[cfg(target_arch = "x86_64")]
                    ($n, crate::Isa::Avx512) => unsafe { $module::avx512(a.0, a.1, a.2, a.3, a.4) },
                    // SAFETY: as above.
                    #[cfg(target_arch = "x86_64")]
                    ($n, crate::Isa::Avx2) => unsafe { $module::avx2(a.0, a.1, a.2, a.3, a.4) },
                    #[cfg(not(target_arch = "x86_64"))]
                    ($n, crate::Isa::Baseline) => $module::baseline(a.0, a.1, a.2, a.3, a.4),
                    )*
                    (n, _) => unreachable!("{n} rail modes: batch::fits allows 1..=8"),
                }
            }
        }
    };
}

per_mode_count!(
    n1 = 1,
    n2 = 2,
    n3 = 3,
    n4 = 4,
    n5 = 5,
    n6 = 6,
    n7 = 7,
    n8 = 8
);

/// The RK4 stage rates of one step; a named type (not a closure) so the whole
/// step inlines into the target-feature kernels.
struct StageRates<'a, const N: usize> {
    coef: &'a Coefficients<N, L>,
    drive: &'a Drive<L>,
    half: Phase<L>,
    full: Phase<L>,
}

impl<const N: usize> Rates<State<N, L>> for StageRates<'_, N> {
    #[inline(always)]
    fn rate(&mut self, stage: Stage, y: &State<N, L>) -> State<N, L> {
        let phase = if stage == Stage::Half {
            self.half
        } else {
            self.full
        };
        evaluate(self.coef, y, phase, self.drive).rate
    }
}

/// Lane states that are not `(sin, cos)` pairs or modal vectors.
struct Batch<const N: usize> {
    coef: Coefficients<N, L>,
    drive: Drive<L>,
    initial: [SVector<f64, N>; 2],
    state: State<N, L>,
    pos: L,
    phase: Phase<L>,
    here: Evaluation<N, L>,
    /// The smallest linear brush pressure `P0 ∓ f` over every `here` so far.
    lowest: [L; 2],
    p0: L,
}

impl<const N: usize> Batch<N> {
    #[inline(always)]
    fn integrate(&mut self, h: L, advance: Phase<L>) {
        let k1 = self.here.rate;
        let half = rotate(self.phase, advance);
        let full = rotate(half, advance);
        let rates = StageRates {
            coef: &self.coef,
            drive: &self.drive,
            half,
            full,
        };
        self.state = rk4_step(&self.state, &k1, h, rates);
        self.phase = full;
        self.here = evaluate(&self.coef, &self.state, self.phase, &self.drive);
        self.note_pressure();
    }

    /// Keep the smallest linear pressure of `here` (after every step and span entry, where
    /// the one-sided model looks at it).
    #[inline(always)]
    fn note_pressure(&mut self) {
        let f = &self.here.spring_force;
        let p = [self.p0 - f[UPPER], self.p0 + f[LOWER]];
        for (lowest, p) in self.lowest.iter_mut().zip(p) {
            *lowest = lowest.zip_with(p, f64::min);
        }
    }

    /// Reset the rails of the lanes in `mask` to the span-entry state, at span position 0.
    ///
    /// Lane selects, not stores to a lane index: a dynamic index would keep the whole
    /// batch in memory instead of registers for every step.
    #[inline(always)]
    fn enter_span(&mut self, mask: [bool; LANES]) {
        for i in 0..2 {
            for n in 0..N {
                let amp = &mut self.state.rail_amp[i][n];
                *amp = Lanes::select(mask, L::splat(self.initial[i][n]), *amp);
                let vel = &mut self.state.rail_vel[i][n];
                *vel = Lanes::select(mask, L::splat(0.0), *vel);
            }
        }
        self.pos = Lanes::select(mask, L::splat(0.0), self.pos);
        self.phase = select_phase(mask, zero_phase(), self.phase);
        self.here = evaluate(&self.coef, &self.state, self.phase, &self.drive);
        self.note_pressure();
    }
}

#[inline(always)]
fn kernel<const N: usize>(
    params: &ModelParams,
    integration: IntegrationParameters,
    speeds: [f64; LANES],
    duration: f64,
    window: f64,
) -> ([SweepPoint; LANES], [bool; LANES]) {
    let coef = Coefficients::<N, L>::new(params);
    let w1 = Coefficients::<N, f64>::new(params).wavenumber1();
    let initial = span_entry_state::<N>(params);
    let lanes_of = |a: &SVector<f64, N>| SVector::<L, N>::from_fn(|n, _| L::splat(a[n]));
    let state = State {
        collector: Vector2::new(L::splat(initial_collector_disp(params)), L::splat(0.0)),
        rail_amp: [lanes_of(&initial[0]), lanes_of(&initial[1])],
        rail_vel: [SVector::zeros(); 2],
    };
    let v = Lanes(speeds);
    let drive = Drive {
        speed: v,
        damper_force: L::splat(0.0),
        brush_damping: [
            L::splat(params.brushes[0].damping),
            L::splat(params.brushes[1].damping),
        ],
        // The sweep runs the report's rail: no defect term.
        rail_height: None,
        // The batch kernel runs the report's linear contact only (`fits`).
        brush_off: [false; 2],
    };
    let phase = zero_phase();
    let here = evaluate(&coef, &state, phase, &drive);
    let p0 = L::splat(params.preload);
    let mut b = Batch {
        coef,
        drive,
        initial,
        state,
        pos: L::splat(0.0),
        phase,
        here,
        lowest: [L::splat(f64::INFINITY); 2],
        p0,
    };
    b.note_pressure();

    let span = params.span;
    let h = integration.h();
    let hl = L::splat(h);
    let adv_full = half_step_advances([true; LANES], w1, &speeds, [h; LANES], zero_phase());
    let (steps, first_measured) = sweep_steps(integration, duration, window);
    let mut window_stats = SweepWindow::<L>::default();
    // Whole steps that no lane can finish at or past a support: they skip the per-lane test.
    let mut clear = 0u64;
    for k in 0..steps {
        for _ in 0..integration.substeps {
            let end = b.pos + v * hl;
            if clear > 0 {
                clear -= 1;
                b.integrate(hl, adv_full);
                b.pos = end;
                continue;
            }
            let cross: [bool; LANES] = std::array::from_fn(|l| end.0[l] >= span);
            if !cross.contains(&true) {
                b.integrate(hl, adv_full);
                b.pos = end;
                clear = steps_clear(&b.pos, &speeds, h, span);
                continue;
            }
            // Up to the support for crossing lanes, the whole step for the others.
            let tau: [f64; LANES] = std::array::from_fn(|l| {
                if cross[l] {
                    ((span - b.pos.0[l]) / speeds[l]).clamp(0.0, h)
                } else {
                    h
                }
            });
            let adv = half_step_advances(cross, w1, &speeds, tau, adv_full);
            b.integrate(Lanes(tau), adv);
            b.pos = Lanes::select(cross, L::splat(span), end);
            b.enter_span(cross);
            // The rest of the step in the new span; zero length (identity) for the others.
            let rest: [f64; LANES] =
                std::array::from_fn(|l| if cross[l] { h - tau[l] } else { 0.0 });
            let adv = half_step_advances(cross, w1, &speeds, rest, zero_phase());
            let before = (b.state, b.phase, b.here);
            b.integrate(Lanes(rest), adv);
            // Lanes that did not cross keep their bits exactly (a zero step could turn -0 into +0).
            b.state = select_state(cross, b.state, before.0);
            b.phase = select_phase(cross, b.phase, before.1);
            b.here = select_eval(cross, b.here, before.2);
            b.pos = Lanes::select(
                cross,
                Lanes(std::array::from_fn(|l| b.pos.0[l] + speeds[l] * rest[l])),
                b.pos,
            );
            clear = steps_clear(&b.pos, &speeds, h, span);
        }
        if k >= first_measured {
            let e = &b.here;
            let p0 = L::splat(params.preload);
            let mb = L::splat(params.brush_mass);
            let upper = p0 - e.spring_force[UPPER] + mb * e.rail_acc_under[UPPER];
            let lower = p0 + e.spring_force[LOWER] - mb * e.rail_acc_under[LOWER];
            let mid = [
                midspan(&b.state.rail_amp[UPPER]),
                midspan(&b.state.rail_amp[LOWER]),
            ];
            window_stats.push(
                b.state.collector[0],
                e.rate.collector[1],
                mid,
                [upper, lower],
            );
        }
    }
    let touched =
        std::array::from_fn(|l| b.lowest[UPPER].0[l] <= 0.0 || b.lowest[LOWER].0[l] <= 0.0);
    (
        std::array::from_fn(|l| window_stats.lane(l).point(speeds[l])),
        touched,
    )
}

/// Phase 0 in every lane: `(sin, cos) = (0, 1)`, also the advance of a zero-length step.
fn zero_phase() -> Phase<L> {
    (L::splat(0.0), L::splat(1.0))
}

/// Steps of length `h` that every lane can take from `pos` without reaching `span`.
///
/// Two steps short of the estimate: the estimate's rounding, and that of the
/// positions summed step by step, are far below one step.
fn steps_clear(pos: &L, speeds: &[f64; LANES], h: f64, span: f64) -> u64 {
    (0..LANES)
        .map(|l| ((span - pos.0[l]) / (speeds[l] * h)) as u64)
        .min()
        .unwrap_or(0)
        .saturating_sub(2)
}

/// Phase advance over half of `h` for the lanes in `mask` (one `sin_cos` each), `other` elsewhere.
fn half_step_advances(
    mask: [bool; LANES],
    w1: f64,
    speeds: &[f64; LANES],
    h: [f64; LANES],
    other: Phase<L>,
) -> Phase<L> {
    let mut adv = other;
    for l in (0..LANES).filter(|&l| mask[l]) {
        (adv.0.0[l], adv.1.0[l]) = half_step_advance(w1, speeds[l], h[l]);
    }
    adv
}

fn select_phase(mask: [bool; LANES], a: Phase<L>, b: Phase<L>) -> Phase<L> {
    (Lanes::select(mask, a.0, b.0), Lanes::select(mask, a.1, b.1))
}

fn select_vec<const N: usize>(
    mask: [bool; LANES],
    a: SVector<L, N>,
    b: SVector<L, N>,
) -> SVector<L, N> {
    SVector::from_fn(|n, _| Lanes::select(mask, a[n], b[n]))
}

fn select_state<const N: usize>(
    mask: [bool; LANES],
    a: State<N, L>,
    b: State<N, L>,
) -> State<N, L> {
    State {
        collector: Vector2::new(
            Lanes::select(mask, a.collector[0], b.collector[0]),
            Lanes::select(mask, a.collector[1], b.collector[1]),
        ),
        rail_amp: [
            select_vec(mask, a.rail_amp[0], b.rail_amp[0]),
            select_vec(mask, a.rail_amp[1], b.rail_amp[1]),
        ],
        rail_vel: [
            select_vec(mask, a.rail_vel[0], b.rail_vel[0]),
            select_vec(mask, a.rail_vel[1], b.rail_vel[1]),
        ],
    }
}

fn select_eval<const N: usize>(
    mask: [bool; LANES],
    a: Evaluation<N, L>,
    b: Evaluation<N, L>,
) -> Evaluation<N, L> {
    let pair = |x: [L; 2], y: [L; 2]| {
        [
            Lanes::select(mask, x[0], y[0]),
            Lanes::select(mask, x[1], y[1]),
        ]
    };
    Evaluation {
        rate: select_state(mask, a.rate, b.rate),
        rail_under: pair(a.rail_under, b.rail_under),
        rail_acc_under: pair(a.rail_acc_under, b.rail_acc_under),
        spring_force: pair(a.spring_force, b.spring_force),
    }
}
