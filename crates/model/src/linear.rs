//! The model linearised column by column from its own rates: the system matrix,
//! frozen-span frequencies and the RK4 stability margin (used by config validation
//! and by the analysis, so neither can drift from the simulated equations).

use nalgebra::{Complex, DMatrix};

use super::integrator::{IntegrationParameters, rk4_amplification};
use super::params::{ModelParams, StepInputs};
use super::state::State;
use super::stepper::Model;

fn system_matrix_n<const N: usize>(params: &ModelParams, phase: f64, speed: f64) -> DMatrix<f64> {
    let mut p = params.clone();
    p.modes = N;
    let model = Model::<N>::new(
        p,
        IntegrationParameters {
            dt: 1e-3,
            substeps: 1,
        },
    );
    let inputs = StepInputs::passive(speed);
    let zero = State::<N>::zeros();
    let base = model.rates(&zero, phase, &inputs);
    let dim = State::<N>::DIM;
    let mut a = DMatrix::zeros(dim, dim);
    for j in 0..dim {
        let mut e = zero;
        *e.component_mut(j) = 1.0;
        let r = model.rates(&e, phase, &inputs);
        for i in 0..dim {
            a[(i, j)] = r.component(i) - base.component(i);
        }
    }
    a
}

/// The linear system matrix `d(rates)/d(state)` at span phase `phase` (0..1) and `speed`.
pub fn system_matrix(params: &ModelParams, phase: f64, speed: f64) -> DMatrix<f64> {
    crate::dispatch_modes!(params.modes, system_matrix_n(params, phase, speed))
}

/// Undamped natural frequencies (rad/s, ascending) of the first-mode model frozen at `phase`.
pub fn frozen_frequencies(params: &ModelParams, phase: f64) -> Vec<f64> {
    let mut p = params.clone();
    p.modes = 1;
    p.vehicle_damping = 0.0;
    p.convective_term = false;
    for b in &mut p.brushes {
        b.damping = 0.0;
    }
    for r in &mut p.rails {
        r.damping_ratio = 0.0;
    }
    let a = system_matrix(&p, phase, 0.0);
    let Some(eig) = eigenvalues(a) else {
        return Vec::new();
    };
    let mut f: Vec<f64> = eig.iter().filter(|z| z.im > 0.0).map(|z| z.im).collect();
    f.sort_by(f64::total_cmp);
    f
}

/// QR iterations allowed per Schur decomposition (a 2+2N square converges in a few dozen).
const MAX_SCHUR_ITERATIONS: usize = 10_000;

/// Eigenvalues by a Schur decomposition with a bounded number of iterations
/// (nalgebra's `complex_eigenvalues` iterates until convergence, which a matrix
/// with huge or non-finite entries never reaches); `None` if it did not converge.
fn eigenvalues(a: DMatrix<f64>) -> Option<Vec<Complex<f64>>> {
    if !a.iter().all(|x| x.is_finite()) {
        return None;
    }
    let schur = nalgebra::linalg::Schur::try_new(a, f64::EPSILON, MAX_SCHUR_ITERATIONS)?;
    Some(schur.complex_eigenvalues().iter().copied().collect())
}

/// Largest factor by which the RK4 step `h` could grow and stay stable (≥ 1 means stable).
///
/// Checks every eigenvalue of the linearised model at 17 span phases. Returns 0
/// (unstable) when the eigenvalues cannot be found (non-finite matrix, no
/// convergence within the iteration bound), so a caller never waits on it.
pub fn rk4_stability_margin(params: &ModelParams, h: f64) -> f64 {
    let mut eig: Vec<Complex<f64>> = Vec::new();
    for k in 0..=16 {
        let phase = k as f64 / 32.0;
        match eigenvalues(system_matrix(params, phase, 0.0)) {
            Some(e) => eig.extend(e),
            None => return 0.0,
        }
    }
    let stable = |s: f64| {
        eig.iter()
            .all(|&l| rk4_amplification(l * (s * h)) <= 1.0 + 1e-12)
    };
    let (mut lo, mut hi) = (0.0, 1.0);
    while stable(hi) && hi < 1e6 {
        lo = hi;
        hi *= 2.0;
    }
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if stable(mid) {
            lo = mid;
        } else {
            hi = mid;
        }
    }
    lo
}
