//! Continuous (welded) rail over a window of spans: Hermite cubic Bernoulli–Euler beam
//! elements, supports as displacement constraints, rail joints as moment releases, and
//! the window's lowest modes from the generalised eigenproblem `K φ = ω² M φ`.
//!
//! Everything here is nondimensional: span `ℓ = 1`, `EI = 1`, `ρa = 1`. A physical rail
//! scales frequencies by `ω_11/π²` (the first simply supported mode is `π²` here) and
//! static deflections by `g π⁴/ω_11²` (see `docs/continuous-rail.md`).

use nalgebra::{DMatrix, DVector};

use super::RailError;
use crate::Real;

/// Largest number of beam elements in a window (eigenproblem size stays below ~1200:
/// the convergence check's 72 spans of 8 elements).
pub const MAX_ELEMENTS: usize = 576;

/// Which supports of the window are rail joints (hinges: no moment passes).
#[derive(Clone, Debug, PartialEq)]
pub struct WindowGeometry {
    /// Spans in the window.
    pub spans: usize,
    /// Beam elements per span.
    pub elements_per_span: usize,
    /// `joint[s]` for supports `s = 0..=spans`; the end supports are pinned when they
    /// are joints and clamped (zero slope) otherwise.
    pub joint: Vec<bool>,
}

impl WindowGeometry {
    /// Window whose first support is global support `first`, with a joint every
    /// `joint_every` supports (`None`: fully welded).
    pub fn new(
        spans: usize,
        elements_per_span: usize,
        joint_every: Option<usize>,
        first: i64,
    ) -> WindowGeometry {
        let joint = (0..=spans)
            .map(|s| match joint_every {
                Some(k) => (first + s as i64).rem_euclid(k as i64) == 0,
                None => false,
            })
            .collect();
        WindowGeometry {
            spans,
            elements_per_span,
            joint,
        }
    }

    /// Elements in the window.
    pub fn elements(&self) -> usize {
        self.spans * self.elements_per_span
    }

    /// Element length (span = 1).
    pub fn element_length(&self) -> f64 {
        1.0 / self.elements_per_span as f64
    }
}

/// Element stiffness and consistent mass for length `h`, DOFs `(w_a, h θ_a, w_b, h θ_b)`.
///
/// Rotations are stored times `h` so the Hermite functions are the plain polynomials.
fn element_matrices(h: f64) -> ([[f64; 4]; 4], [[f64; 4]; 4]) {
    let k = 1.0 / (h * h * h);
    let stiffness = [
        [12.0 * k, 6.0 * k, -12.0 * k, 6.0 * k],
        [6.0 * k, 4.0 * k, -6.0 * k, 2.0 * k],
        [-12.0 * k, -6.0 * k, 12.0 * k, -6.0 * k],
        [6.0 * k, 2.0 * k, -6.0 * k, 4.0 * k],
    ];
    let m = h / 420.0;
    let mass = [
        [156.0 * m, 22.0 * m, 54.0 * m, -13.0 * m],
        [22.0 * m, 4.0 * m, 13.0 * m, -3.0 * m],
        [54.0 * m, 13.0 * m, 156.0 * m, -22.0 * m],
        [-13.0 * m, -3.0 * m, -22.0 * m, 4.0 * m],
    ];
    (stiffness, mass)
}

/// Consistent element load vector for a unit distributed load.
fn element_load(h: f64) -> [f64; 4] {
    [h / 2.0, h / 12.0, h / 2.0, -h / 12.0]
}

/// Hermite cubic functions at `ξ ∈ [0, 1]` for DOFs `(w_a, h θ_a, w_b, h θ_b)`
/// (per lane for lane vectors: the same operations as for `f64`).
#[inline(always)]
pub fn hermite<T: Real>(xi: T) -> [T; 4] {
    let c = |x: f64| T::from(x);
    let x2 = xi * xi;
    let x3 = x2 * xi;
    [
        c(1.0) - c(3.0) * x2 + c(2.0) * x3,
        xi - c(2.0) * x2 + x3,
        c(3.0) * x2 - c(2.0) * x3,
        x3 - x2,
    ]
}

/// `d/dξ` of [`hermite`].
#[inline(always)]
pub fn hermite_slope<T: Real>(xi: T) -> [T; 4] {
    let c = |x: f64| T::from(x);
    let x2 = xi * xi;
    [
        c(-6.0) * xi + c(6.0) * x2,
        c(1.0) - c(4.0) * xi + c(3.0) * x2,
        c(6.0) * xi - c(6.0) * x2,
        c(3.0) * x2 - c(2.0) * xi,
    ]
}

/// A field over the window as per-element DOFs `(w_a, h θ_a, w_b, h θ_b)`.
///
/// Per element, so a joint's two rotations need no special case.
pub type ElementField = Vec<[f64; 4]>;

/// The window's assembled beam: DOF map, matrices, and its lowest modes.
#[derive(Clone, Debug)]
pub struct BeamBasis {
    /// The geometry this basis was built for.
    pub geometry: WindowGeometry,
    /// `ω̂_m²` of the kept modes, ascending.
    pub eigenvalues: Vec<f64>,
    /// Mass-normalised mode shapes, `modes[m][e]` = element DOFs of mode `m`.
    pub modes: Vec<ElementField>,
    /// `∫ φ̂_m dx̂` (gravity's modal load for a unit distributed load).
    pub load: Vec<f64>,
    /// Static deflection of the window under a unit distributed load (direct solve).
    pub static_field: ElementField,
}

/// Free-DOF index of each element's local DOFs (`None`: constrained to zero).
fn dof_map(g: &WindowGeometry) -> (Vec<[Option<usize>; 4]>, usize) {
    let e_per = g.elements_per_span;
    let nodes = g.elements() + 1;
    let mut next = 0usize;
    let mut take = || {
        next += 1;
        Some(next - 1)
    };
    // Per node: displacement, rotation seen from the left element, from the right one.
    let mut w = vec![None; nodes];
    let mut rot_left = vec![None; nodes];
    let mut rot_right = vec![None; nodes];
    for j in 0..nodes {
        let support = j % e_per == 0;
        if !support {
            w[j] = take();
        }
        let s = j / e_per;
        let end = j == 0 || j == nodes - 1;
        if support && end {
            // Window end: pinned at a joint (nothing outside is attached), else clamped
            // (the image of the static periodic rail, whose slope is zero at supports).
            if g.joint[s] {
                let r = take();
                rot_left[j] = r;
                rot_right[j] = r;
            }
        } else if support && g.joint[s] {
            rot_left[j] = take();
            rot_right[j] = take();
        } else {
            let r = take();
            rot_left[j] = r;
            rot_right[j] = r;
        }
    }
    let map = (0..g.elements())
        .map(|e| [w[e], rot_right[e], w[e + 1], rot_left[e + 1]])
        .collect();
    (map, next)
}

impl BeamBasis {
    /// Assemble the window and keep its `keep` lowest modes.
    pub fn new(geometry: WindowGeometry, keep: usize) -> Result<BeamBasis, RailError> {
        let elements = geometry.elements();
        if elements == 0 || elements > MAX_ELEMENTS {
            return Err(RailError::TooManyElements {
                elements,
                max: MAX_ELEMENTS,
            });
        }
        let h = geometry.element_length();
        let (map, n) = dof_map(&geometry);
        if keep == 0 || keep > n {
            return Err(RailError::TooFewDofs {
                modes: keep,
                dofs: n,
            });
        }
        let (ke, me) = element_matrices(h);
        let fe = element_load(h);
        let mut k = DMatrix::<f64>::zeros(n, n);
        let mut m = DMatrix::<f64>::zeros(n, n);
        let mut f = DVector::<f64>::zeros(n);
        for dofs in &map {
            for a in 0..4 {
                let Some(i) = dofs[a] else { continue };
                f[i] += fe[a];
                for b in 0..4 {
                    if let Some(j) = dofs[b] {
                        k[(i, j)] += ke[a][b];
                        m[(i, j)] += me[a][b];
                    }
                }
            }
        }
        let gather = |u: &DVector<f64>| -> ElementField {
            map.iter()
                .map(|d| d.map(|i| i.map_or(0.0, |i| u[i])))
                .collect()
        };
        let static_u = k
            .clone()
            .cholesky()
            .ok_or(RailError::Eigen(
                "stiffness matrix is not positive definite",
            ))?
            .solve(&f);
        // K φ = λ M φ  →  A = L⁻¹ K L⁻ᵀ with M = L Lᵀ; φ = L⁻ᵀ v is then mass-normalised.
        let l = m
            .cholesky()
            .ok_or(RailError::Eigen("mass matrix is not positive definite"))?
            .l();
        let x = l
            .solve_lower_triangular(&k)
            .ok_or(RailError::Eigen("singular mass factor"))?;
        let a = l
            .solve_lower_triangular(&x.transpose())
            .ok_or(RailError::Eigen("singular mass factor"))?;
        let a = (&a + a.transpose()) * 0.5;
        let eig = a.symmetric_eigen();
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by(|&i, &j| eig.eigenvalues[i].total_cmp(&eig.eigenvalues[j]));
        let lt = l.transpose();
        let mut eigenvalues = Vec::with_capacity(keep);
        let mut modes = Vec::with_capacity(keep);
        let mut load = Vec::with_capacity(keep);
        for &i in order.iter().take(keep) {
            let v = eig.eigenvectors.column(i).into_owned();
            let mut phi = lt
                .solve_upper_triangular(&v)
                .ok_or(RailError::Eigen("singular mass factor"))?;
            // A fixed sign (largest component positive) makes the basis reproducible.
            let imax = phi.iamax();
            if phi[imax] < 0.0 {
                phi = -phi;
            }
            load.push(phi.dot(&f));
            eigenvalues.push(eig.eigenvalues[i]);
            modes.push(gather(&phi));
        }
        Ok(BeamBasis {
            static_field: gather(&static_u),
            geometry,
            eigenvalues,
            modes,
            load,
        })
    }

    /// Number of kept modes.
    pub fn len(&self) -> usize {
        self.modes.len()
    }

    /// No modes kept (never, after `new`).
    pub fn is_empty(&self) -> bool {
        self.modes.is_empty()
    }

    /// Element index and local coordinate of window position `x̂` (spans), clamped.
    #[inline(always)]
    pub fn locate(&self, x: f64) -> (usize, f64) {
        let e_count = self.geometry.elements();
        let t = x * self.geometry.elements_per_span as f64;
        let e = (t.floor().max(0.0) as usize).min(e_count - 1);
        (e, t - e as f64)
    }

    /// Value of an element field at `x̂`.
    pub fn field_at(&self, field: &[[f64; 4]], x: f64) -> f64 {
        let (e, xi) = self.locate(x);
        let n = hermite(xi);
        (0..4).map(|k| n[k] * field[e][k]).sum()
    }

    /// `∫ a b dx̂` of two element fields with the consistent mass (exact for cubics).
    pub fn mass_product(&self, a: &[[f64; 4]], b: &[[f64; 4]]) -> f64 {
        let (_, me) = element_matrices(self.geometry.element_length());
        let mut sum = 0.0;
        for (ae, be) in a.iter().zip(b) {
            for i in 0..4 {
                for j in 0..4 {
                    sum += ae[i] * me[i][j] * be[j];
                }
            }
        }
        sum
    }

    /// The field `Σ q_m φ̂_m`.
    pub fn synthesize(&self, q: &[f64]) -> ElementField {
        let mut u = vec![[0.0; 4]; self.geometry.elements()];
        for (qm, mode) in q.iter().zip(&self.modes) {
            for (ue, me) in u.iter_mut().zip(mode) {
                for k in 0..4 {
                    ue[k] += qm * me[k];
                }
            }
        }
        u
    }

    /// Modal coordinates of a field: its mass projection on the kept modes.
    pub fn project(&self, u: &[[f64; 4]]) -> Vec<f64> {
        self.modes.iter().map(|m| self.mass_product(m, u)).collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn simply_supported_spans_give_n_squared_pi_squared() {
        // A joint at every support: each span is the report's simply supported beam.
        // Hermite elements overestimate ω by O((nπ/E)⁴): with 16 elements, 2.6e-4 at n = 4.
        let g = WindowGeometry::new(1, 16, Some(1), 0);
        let b = BeamBasis::new(g, 4).unwrap();
        for (n, lam) in b.eigenvalues.iter().enumerate() {
            let exact = ((n + 1) as f64 * std::f64::consts::PI).powi(2);
            let rel = (lam.sqrt() - exact) / exact;
            assert!(
                (0.0..5e-4).contains(&rel),
                "mode {} ω̂ {} vs {exact}: {rel:e}",
                n + 1,
                lam.sqrt()
            );
        }
    }

    #[test]
    fn clamped_span_first_mode_matches_beam_theory() {
        // (β ℓ)² = 22.3733 for a clamped–clamped beam.
        let b = BeamBasis::new(WindowGeometry::new(1, 16, None, 0), 1).unwrap();
        let rel = (b.eigenvalues[0].sqrt() - 22.3733).abs() / 22.3733;
        assert!(rel < 1e-4, "{}", b.eigenvalues[0].sqrt());
    }

    #[test]
    fn modes_are_mass_orthonormal() {
        let b = BeamBasis::new(WindowGeometry::new(4, 6, Some(3), 1), 12).unwrap();
        for i in 0..b.len() {
            for j in 0..b.len() {
                let p = b.mass_product(&b.modes[i], &b.modes[j]);
                let want = if i == j { 1.0 } else { 0.0 };
                assert!((p - want).abs() < 1e-9, "({i},{j}) {p}");
            }
        }
    }

    #[test]
    fn joint_every_third_support_in_window_follows_global_index() {
        let g = WindowGeometry::new(4, 2, Some(3), 2);
        assert_eq!(g.joint, vec![false, true, false, false, true]);
    }
}
