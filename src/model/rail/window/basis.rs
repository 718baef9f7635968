//! Building the model: the window's modal basis, its coefficients per joint phase and
//! the re-projection matrices for a window shift.

use std::sync::Arc;

use nalgebra::DMatrix;

use super::{
    Basis, BeamPhase, RailCoef, SupportKind, VehicleHeave, WindowModel, WindowOutputs,
    WindowParams, Work,
};
use crate::model::IntegrationParameters;
use crate::model::rail::RailError;
use crate::model::rail::beam::{BeamBasis, WindowGeometry};
use crate::model::rail::irregularity::RailProfile;
use crate::model::{LOWER, ModelParams, RailInitial, StepInputs, UPPER, initial_collector_disp};
use crate::units::G;

fn dmat_to_vec(t: &DMatrix<f64>) -> Vec<f64> {
    let mut v = Vec::with_capacity(t.nrows() * t.ncols());
    for r in 0..t.nrows() {
        for c in 0..t.ncols() {
            v.push(t[(r, c)]);
        }
    }
    v
}

/// `q' = T q + s` for a shift of `dir` spans from basis `from` to basis `to` (unit load
/// static field for the entering span).
fn shift_matrix(from: &BeamBasis, to: &BeamBasis, dir: i64) -> (Vec<f64>, Vec<f64>) {
    let e_per = from.geometry.elements_per_span;
    let n_el = from.geometry.elements();
    let (mf, mt) = (from.len(), to.len());
    let mut t = DMatrix::<f64>::zeros(mt, mf);
    let mut s = vec![0.0; mt];
    // The entering span's elements take the new window's static field; the others are
    // the old window's elements moved by one span.
    let mut entering = vec![[0.0; 4]; n_el];
    let mut surviving = vec![false; n_el];
    for (e, slot) in entering.iter_mut().enumerate() {
        let old = e as i64 + dir * e_per as i64;
        if (0..n_el as i64).contains(&old) {
            surviving[e] = true;
        } else {
            *slot = to.static_field[e];
        }
    }
    for j in 0..mf {
        let moved: Vec<[f64; 4]> = (0..n_el)
            .map(|e| {
                if surviving[e] {
                    from.modes[j][(e as i64 + dir * e_per as i64) as usize]
                } else {
                    [0.0; 4]
                }
            })
            .collect();
        for i in 0..mt {
            t[(i, j)] = to.mass_product(&to.modes[i], &moved);
        }
    }
    for (i, si) in s.iter_mut().enumerate() {
        *si = to.mass_product(&to.modes[i], &entering);
    }
    (dmat_to_vec(&t), s)
}

impl WindowModel {
    /// Build the model at `t = 0`: first collector at the start of global span 0, the
    /// window at its static state, collectors at their static equilibrium.
    pub fn new(
        params: ModelParams,
        window: WindowParams,
        integration: IntegrationParameters,
        profiles: [Option<Arc<RailProfile>>; 2],
    ) -> Result<WindowModel, RailError> {
        window.validate(&params)?;
        let spans = window.spans();
        let n = params.modes;
        let m = spans * n;
        let first_span = -(window.spans_behind as i64);
        let pi = std::f64::consts::PI;
        let (basis, coef) = match window.support {
            SupportKind::SimplySupported => {
                let mut rails: Vec<RailCoef> = Vec::new();
                for i in 0..2 {
                    let r = params.rails[i];
                    let mut c = RailCoef {
                        omega_sq: vec![0.0; m],
                        damp: vec![0.0; m],
                        gravity: vec![0.0; m],
                        rest: vec![0.0; m],
                        gain: 2.0 / (r.mass_per_length * params.span),
                        modal_mass: 0.5 * r.mass_per_length * params.span,
                        static_scale: 0.0,
                    };
                    for s in 0..spans {
                        for k in 1..=n {
                            let idx = s * n + k - 1;
                            let w = (k * k) as f64 * r.omega1;
                            c.omega_sq[idx] = w * w;
                            c.damp[idx] = 2.0 * r.damping_ratio * w;
                            if params.rail_gravity && k % 2 == 1 {
                                c.gravity[idx] = 4.0 * G / (k as f64 * pi);
                            }
                            c.rest[idx] = params.initial_modes(i, k);
                        }
                    }
                    rails.push(c);
                }
                let lower = rails.pop().expect("two rails");
                let upper = rails.pop().expect("two rails");
                (Basis::Spans, vec![[upper, lower]])
            }
            SupportKind::Continuous => {
                let phases = window.joint_every.unwrap_or(1);
                let mut bases = Vec::with_capacity(phases);
                for p in 0..phases {
                    // Phase p: the window's first support is global support ≡ p (mod k).
                    let g = WindowGeometry::new(
                        spans,
                        window.elements_per_span,
                        window.joint_every,
                        p as i64,
                    );
                    bases.push(BeamBasis::new(g, m)?);
                }
                let mut beam = Vec::with_capacity(phases);
                let mut coef = Vec::with_capacity(phases);
                for p in 0..phases {
                    let b = &bases[p];
                    let next = &bases[(p + 1) % phases];
                    let prev = &bases[(p + phases - 1) % phases];
                    let mut table = vec![0.0; b.geometry.elements() * m * 4];
                    for (mi, mode) in b.modes.iter().enumerate() {
                        for (e, d) in mode.iter().enumerate() {
                            table[(e * m + mi) * 4..(e * m + mi) * 4 + 4].copy_from_slice(d);
                        }
                    }
                    beam.push(BeamPhase {
                        basis: b.clone(),
                        table,
                        forward: shift_matrix(b, next, 1),
                        backward: shift_matrix(b, prev, -1),
                    });
                    let rail = |i: usize| {
                        let r = params.rails[i];
                        // ω_m = ω̂_m ω_11 / π²: the beam's EI/ρa follows from ω_11.
                        let scale_w = r.omega1 / (pi * pi);
                        let static_scale = if params.rail_initial == RailInitial::StaticSag {
                            G / (scale_w * scale_w)
                        } else {
                            0.0
                        };
                        let mut c = RailCoef {
                            omega_sq: vec![0.0; m],
                            damp: vec![0.0; m],
                            gravity: vec![0.0; m],
                            rest: vec![0.0; m],
                            gain: 1.0 / (r.mass_per_length * params.span),
                            modal_mass: r.mass_per_length * params.span,
                            static_scale,
                        };
                        for k in 0..m {
                            let w = b.eigenvalues[k].sqrt() * scale_w;
                            c.omega_sq[k] = w * w;
                            c.damp[k] = 2.0 * r.damping_ratio * w;
                            if params.rail_gravity {
                                c.gravity[k] = G * b.load[k];
                            }
                            // Static modal state: q = g·load/ω² (zero for a flat start).
                            c.rest[k] = static_scale * b.load[k] / b.eigenvalues[k];
                        }
                        c
                    };
                    coef.push([rail(UPPER), rail(LOWER)]);
                }
                (Basis::Beam(beam), coef)
            }
        };
        let c = if window.second_collector.is_some() {
            2
        } else {
            1
        };
        let dim = 2 * c + 4 * m;
        let y_eq = initial_collector_disp(&params);
        let mut model = WindowModel {
            integration,
            basis,
            coef,
            profiles,
            defect: None,
            m,
            c,
            y: vec![0.0; dim],
            span_index: [0, 0],
            span_pos: [0.0, 0.0],
            first_span,
            time: 0.0,
            y_eq,
            work: Work {
                k: std::array::from_fn(|_| vec![0.0; dim]),
                tmp: vec![0.0; dim],
                shape: vec![0.0; 2 * m],
                slope: vec![0.0; 2 * m],
                shifted: vec![0.0; m],
            },
            outputs: WindowOutputs::default(),
            params,
            window,
        };
        for k in 0..c {
            model.y[2 * k] = y_eq;
        }
        if let Some(d) = model.window.second_collector {
            let l = model.params.span;
            let j = (-d / l).floor();
            model.span_index[1] = j as i64;
            model.span_pos[1] = (-d - j * l).clamp(0.0, l);
        }
        let phase = model.phase();
        for i in 0..2 {
            let off = model.q_offset(i);
            let rest = model.coef[phase][i].rest.clone();
            model.y[off..off + m].copy_from_slice(&rest);
        }
        model.update_outputs(&StepInputs::passive(0.0), VehicleHeave::default(), false);
        Ok(model)
    }
}
