//! Fixed-step classical Runge–Kutta (RK4), generic over a copyable state.

use crate::Real;

/// A state the integrator can combine: `self + h * rate`, elementwise.
pub trait OdeState: Copy {
    /// The step length type: `f64`, or one step per lane for batched states.
    type Step: Real;
    /// `self + h * rate`.
    fn add_scaled(&self, rate: &Self, h: Self::Step) -> Self;
}

/// Which RK4 stage a rate is asked for: at mid-step (stages 2, 3) or at the end (stage 4).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Stage {
    /// `t + h/2`.
    Half,
    /// `t + h`.
    End,
}

/// Step sizes for the fixed-step integrator, in one place.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct IntegrationParameters {
    /// Plant step (one call of `step`), s.
    pub dt: f64,
    /// RK4 substeps per plant step.
    pub substeps: u32,
}

impl IntegrationParameters {
    /// The RK4 step actually taken, s.
    pub fn h(&self) -> f64 {
        self.dt / self.substeps as f64
    }
}

/// The right-hand side: the rate at a stage's time for state `y`.
pub trait Rates<S> {
    /// `dy/dt` at `stage`.
    fn rate(&mut self, stage: Stage, y: &S) -> S;
}

impl<S, F: FnMut(Stage, &S) -> S> Rates<S> for F {
    #[inline(always)]
    fn rate(&mut self, stage: Stage, y: &S) -> S {
        self(stage, y)
    }
}

/// One RK4 step of length `h` from `y`, given `k1` (the rate at `y`) already evaluated.
#[inline(always)]
pub fn rk4_step<S: OdeState>(y: &S, k1: &S, h: S::Step, mut f: impl Rates<S>) -> S {
    let half = h * S::Step::from(0.5);
    let k2 = f.rate(Stage::Half, &y.add_scaled(k1, half));
    let k3 = f.rate(Stage::Half, &y.add_scaled(&k2, half));
    let k4 = f.rate(Stage::End, &y.add_scaled(&k3, h));
    // y + h/6 (k1 + 2(k2 + k3) + k4): six operations per component, not eight.
    let one = S::Step::from(1.0);
    let slope = k1
        .add_scaled(&k2.add_scaled(&k3, one), S::Step::from(2.0))
        .add_scaled(&k4, one);
    y.add_scaled(&slope, h / S::Step::from(6.0))
}

/// The RK4 amplification factor `|R(z)|` for the test equation `y' = λy`, `z = λh`.
pub fn rk4_amplification(z: nalgebra::Complex<f64>) -> f64 {
    let one = nalgebra::Complex::new(1.0, 0.0);
    (one + z + z * z / 2.0 + z * z * z / 6.0 + z * z * z * z / 24.0).norm()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[derive(Clone, Copy)]
    struct Osc([f64; 2]);
    impl OdeState for Osc {
        type Step = f64;
        fn add_scaled(&self, r: &Self, h: f64) -> Self {
            Osc([self.0[0] + h * r.0[0], self.0[1] + h * r.0[1]])
        }
    }

    fn run(h: f64, t_end: f64) -> f64 {
        let f = |_s: Stage, y: &Osc| Osc([y.0[1], -y.0[0]]);
        let mut y = Osc([1.0, 0.0]);
        let n = (t_end / h).round() as usize;
        for _ in 0..n {
            let k1 = f(Stage::End, &y);
            y = rk4_step(&y, &k1, h, f);
        }
        (y.0[0] - t_end.cos()).abs()
    }

    #[test]
    fn rk4_is_fourth_order_on_harmonic_oscillator() {
        let ratio = run(0.02, 10.0) / run(0.01, 10.0);
        assert!((14.0..18.0).contains(&ratio), "error ratio {ratio}");
    }

    #[test]
    fn rk4_stability_boundary_on_imaginary_axis() {
        use nalgebra::Complex;
        assert!(rk4_amplification(Complex::new(0.0, 2.8)) <= 1.0);
        assert!(rk4_amplification(Complex::new(0.0, 2.9)) > 1.0);
        assert!(rk4_amplification(Complex::new(-2.7, 0.0)) <= 1.0);
        assert!(rk4_amplification(Complex::new(-2.8, 0.0)) > 1.0);
    }
}
