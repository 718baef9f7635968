//! In-place radix-2 complex FFT (power-of-two lengths), for irregularity synthesis and
//! spectral estimates. Small on purpose: profiles are generated once per run.

use nalgebra::Complex;

/// Forward (`inverse = false`, `X_k = Σ x_j e^{-2πijk/n}`) or unscaled inverse transform.
///
/// Panics if the length is not a power of two (callers size their buffers).
pub fn fft(data: &mut [Complex<f64>], inverse: bool) {
    let n = data.len();
    assert!(n.is_power_of_two(), "FFT length {n} is not a power of two");
    let mut j = 0usize;
    for i in 1..n {
        let mut bit = n >> 1;
        while j & bit != 0 {
            j ^= bit;
            bit >>= 1;
        }
        j |= bit;
        if i < j {
            data.swap(i, j);
        }
    }
    let sign = if inverse { 1.0 } else { -1.0 };
    let mut len = 2;
    while len <= n {
        let ang = sign * 2.0 * std::f64::consts::PI / len as f64;
        for start in (0..n).step_by(len) {
            for k in 0..len / 2 {
                // Twiddles from the angle directly: no drift over long transforms.
                let (s, c) = (ang * k as f64).sin_cos();
                let w = Complex::new(c, s);
                let a = data[start + k];
                let b = data[start + k + len / 2] * w;
                data[start + k] = a + b;
                data[start + k + len / 2] = a - b;
            }
        }
        len <<= 1;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn matches_direct_dft() {
        let n = 64;
        let x: Vec<Complex<f64>> = (0..n)
            .map(|j| Complex::new((j as f64 * 0.37).sin() + 0.1 * j as f64, (j as f64).cos()))
            .collect();
        let mut y = x.clone();
        fft(&mut y, false);
        for k in 0..n {
            let mut s = Complex::new(0.0, 0.0);
            for (j, xj) in x.iter().enumerate() {
                let a = -2.0 * std::f64::consts::PI * (j * k) as f64 / n as f64;
                s += xj * Complex::new(a.cos(), a.sin());
            }
            assert!((s - y[k]).norm() < 1e-9, "bin {k}");
        }
        fft(&mut y, true);
        for j in 0..n {
            assert!((y[j] / n as f64 - x[j]).norm() < 1e-12);
        }
    }
}
