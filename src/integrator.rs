//! Fixed-step classical Runge–Kutta (RK4), generic over a copyable state.

/// A state the integrator can combine: `self + h * rate`, elementwise.
pub trait OdeState: Copy {
    /// `self + h * rate`.
    fn add_scaled(&self, rate: &Self, h: f64) -> Self;
}

/// Step sizes for the fixed-step integrator, in one place.
#[derive(Clone, Copy, Debug, PartialEq)]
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

/// One RK4 step of length `h` from `y`, given `k1 = f(0, y)` already evaluated.
///
/// `f(tau, y)` is the rate at time `tau` into the step.
#[inline]
pub fn rk4_step<S: OdeState>(y: &S, k1: &S, h: f64, mut f: impl FnMut(f64, &S) -> S) -> S {
    let k2 = f(0.5 * h, &y.add_scaled(k1, 0.5 * h));
    let k3 = f(0.5 * h, &y.add_scaled(&k2, 0.5 * h));
    let k4 = f(h, &y.add_scaled(&k3, h));
    // y + h/6 (k1 + 2k2 + 2k3 + k4), written as chained axpys so no temporaries escape.
    y.add_scaled(k1, h / 6.0)
        .add_scaled(&k2, h / 3.0)
        .add_scaled(&k3, h / 3.0)
        .add_scaled(&k4, h / 6.0)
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
        fn add_scaled(&self, r: &Self, h: f64) -> Self {
            Osc([self.0[0] + h * r.0[0], self.0[1] + h * r.0[1]])
        }
    }

    fn run(h: f64, t_end: f64) -> f64 {
        let f = |_t: f64, y: &Osc| Osc([y.0[1], -y.0[0]]);
        let mut y = Osc([1.0, 0.0]);
        let n = (t_end / h).round() as usize;
        for _ in 0..n {
            let k1 = f(0.0, &y);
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
