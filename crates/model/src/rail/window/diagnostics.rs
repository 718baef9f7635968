//! Off the hot path: deflection fields, the re-projection check and the energy.

use super::{Basis, ReprojectionCheck, WindowModel};
use crate::rail::beam::hermite;

impl WindowModel {
    /// Rail `i` deflection at window position `x` (m from the window's first support),
    /// from the current state (diagnostics; allocates nothing but is not on the hot path).
    pub fn rail_deflection(&self, i: usize, x: f64) -> f64 {
        let l = self.params.span;
        let q = self.rail_modes(i);
        match &self.basis {
            Basis::Spans => {
                let spans = self.window.spans();
                let s = ((x / l).floor().max(0.0) as usize).min(spans - 1);
                let xi = x / l - s as f64;
                let n = self.params.modes;
                (0..n)
                    .map(|k| q[s * n + k] * ((k + 1) as f64 * std::f64::consts::PI * xi).sin())
                    .sum()
            }
            Basis::Beam(phases) => {
                let b = &phases[self.phase(0)].basis;
                let (e, xi) = b.locate(x / l);
                let h = hermite(xi);
                (0..self.m)
                    .map(|k| q[k] * (0..4).map(|j| h[j] * b.modes[k][e][j]).sum::<f64>())
                    .sum()
            }
        }
    }

    /// Diagnostic (allocates): re-project the current state as if the window moved by
    /// `dir` spans, and measure what changed, sampling 16 points per element.
    pub fn reprojection_check(&self, dir: i64) -> ReprojectionCheck {
        let mut moved = self.clone();
        moved.shift_lanes(&[dir]);
        let l = self.params.span;
        let spans = self.window.spans();
        let per_span = 16 * self.window.elements_per_span.max(self.params.modes);
        let mut check = ReprojectionCheck::default();
        for i in 0..2 {
            for s in 0..spans {
                for j in 0..=per_span {
                    let x_new = (s as f64 + j as f64 / per_span as f64) * l;
                    let x_old = x_new + dir as f64 * l;
                    let after = moved.rail_deflection(i, x_new);
                    let old_span = s as i64 + dir;
                    if (0..spans as i64).contains(&old_span) {
                        let before = self.rail_deflection(i, x_old);
                        check.surviving_change = check.surviving_change.max((after - before).abs());
                        check.surviving_max = check.surviving_max.max(before.abs());
                        let dynamic = before - self.static_deflection(i, x_old);
                        check.surviving_dynamic_max =
                            check.surviving_dynamic_max.max(dynamic.abs());
                    } else {
                        let rest = moved.static_deflection(i, x_new);
                        check.entering_change = check.entering_change.max((after - rest).abs());
                        check.entering_max = check.entering_max.max(rest.abs());
                    }
                }
            }
        }
        check
    }

    /// Static deflection of rail `i` at window position `x` (m): the window at rest
    /// under its own weight (zero for a flat start). Diagnostic.
    pub fn static_deflection(&self, i: usize, x: f64) -> f64 {
        let l = self.params.span;
        match &self.basis {
            Basis::Spans => {
                let spans = self.window.spans();
                let s = ((x / l).floor().max(0.0) as usize).min(spans - 1);
                let xi = x / l - s as f64;
                let n = self.params.modes;
                let rest = &self.coef[0][i].rest;
                (0..n)
                    .map(|k| rest[s * n + k] * ((k + 1) as f64 * std::f64::consts::PI * xi).sin())
                    .sum()
            }
            Basis::Beam(phases) => {
                let b = &phases[self.phase(0)].basis;
                self.coef[self.phase(0)][i].static_scale * b.field_at(&b.static_field, x / l)
            }
        }
    }

    /// Total mechanical energy without gravity and preload potentials, J: collector
    /// kinetic, suspension and brush springs, and rail modal energy.
    pub fn energy(&self) -> f64 {
        let p = &self.params;
        let mut e = 0.0;
        for k in 0..self.c {
            let (yc, vc) = self.collector(k);
            e += 0.5 * p.collector_mass * vc * vc;
            e += 0.5 * self.window.suspension_stiffness * (yc - self.y_eq).powi(2);
            let x = self.window_x(0, k, 0.0);
            for i in 0..2 {
                let r = self.profile(0, i, k, 0.0).0;
                let d = yc - self.rail_deflection(i, x) - r;
                e += 0.5 * p.brushes[i].spring_rate * d * d;
            }
        }
        let phase = self.phase(0);
        for i in 0..2 {
            let c = &self.coef[phase][i];
            let q = self.rail_modes(i);
            let qd = self.rail_mode_rates(i);
            for k in 0..self.m {
                e += 0.5 * c.modal_mass * (qd[k] * qd[k] + c.omega_sq[k] * q[k] * q[k]);
            }
        }
        e
    }
}
