//! Building the model: the window's modal basis, its coefficients per joint phase and
//! the re-projection matrices for a window shift.

use std::sync::Arc;

use nalgebra::DMatrix;

use super::lanes::MAX_LANES;
use super::stepping::Drive;
use super::{
    Basis, BeamPhase, LaneCoef, LaneCtl, LaneOutputs, LaneSet, RailCoef, Scratch, SupportKind,
    WindowCore, WindowModel, WindowOutputs, WindowParams, Work,
};
use crate::IntegrationParameters;
use crate::rail::RailError;
use crate::rail::beam::hermite;
use crate::rail::beam::{BeamBasis, WindowGeometry};
use crate::rail::irregularity::RailProfile;
use crate::units::G;
use crate::{LOWER, ModelParams, RailInitial, UPPER, initial_collector_disp};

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

/// Rail profiles of one run.
pub type Profiles = [Option<Arc<RailProfile>>; 2];

impl WindowModel {
    /// Build the model at `t = 0`: first collector at the start of global span 0, the
    /// window at its static state, collectors at their static equilibrium.
    pub fn new(
        params: ModelParams,
        window: WindowParams,
        integration: IntegrationParameters,
        profiles: Profiles,
    ) -> Result<WindowModel, RailError> {
        WindowCore::new_lanes(params, window, integration, &[profiles])
    }
}

impl<T: LaneSet> WindowCore<T> {
    /// [`WindowModel::new`] for every lane at once; `profiles[l]` are lane `l`'s rail
    /// profiles (one entry: the same for every lane).
    pub fn new_lanes(
        params: ModelParams,
        window: WindowParams,
        integration: IntegrationParameters,
        profiles: &[Profiles],
    ) -> Result<WindowCore<T>, RailError> {
        assert!(T::LANES <= MAX_LANES, "at most {MAX_LANES} lanes");
        assert!(
            profiles.len() == 1 || profiles.len() == T::LANES,
            "one set of profiles, or one per lane"
        );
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
                        midspan: spans_midspan(&params, &window),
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
                            midspan: beam_midspan(b, &params, &window),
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
        let mut span_index = [0i64, 0];
        let mut span_pos = [0.0, 0.0];
        if let Some(d) = window.second_collector {
            let l = params.span;
            let j = (-d / l).floor();
            span_index[1] = j as i64;
            span_pos[1] = (-d - j * l).clamp(0.0, l);
        }
        let ctl = (0..T::LANES)
            .map(|l| LaneCtl {
                span_index,
                span_pos,
                first_span,
                phase: first_span.rem_euclid(coef.len() as i64) as usize,
                profiles: profiles[if profiles.len() == 1 { 0 } else { l }].clone(),
            })
            .collect();
        let lane_coef = || LaneCoef {
            omega_sq: vec![T::zero(); m],
            damp: vec![T::zero(); m],
            gravity: vec![T::zero(); m],
            gain: T::zero(),
            midspan: vec![T::zero(); m],
        };
        let mut model = WindowCore {
            integration,
            basis,
            coef,
            lane_coef: [lane_coef(), lane_coef()],
            defect: None,
            m,
            c,
            y: vec![T::zero(); dim],
            ctl,
            has_profiles: profiles.iter().flatten().any(Option::is_some),
            time: 0.0,
            y_eq,
            work: Work {
                k: std::array::from_fn(|_| vec![T::zero(); dim]),
                tmp: vec![T::zero(); dim],
                shifted: vec![T::zero(); m],
                scratch: Scratch {
                    shape: vec![T::zero(); 2 * m],
                    slope: vec![T::zero(); 2 * m],
                    rows: vec![[T::zero(); 4]; 2 * m],
                    row_key: [[(usize::MAX, 0); MAX_LANES]; 2],
                },
            },
            k1_ready: false,
            last_drive: Drive::default(),
            hot: LaneOutputs::default(),
            outputs: WindowOutputs::default(),
            params,
            window,
        };
        for k in 0..c {
            model.y[2 * k] = T::from(y_eq);
        }
        for l in 0..T::LANES {
            model.load_lane_coef(l);
        }
        let phase = model.phase(0);
        for i in 0..2 {
            let off = model.q_offset(i);
            for j in 0..m {
                model.y[off + j] = T::from(model.coef[phase][i].rest[j]);
            }
        }
        let p = &model.params;
        let drive = Drive {
            speed: T::zero(),
            damper_force: T::zero(),
            lead_damping: [T::from(p.brushes[0].damping), T::from(p.brushes[1].damping)],
            heave_disp: T::zero(),
            heave_vel: T::zero(),
        };
        model.update_outputs(&drive, 0);
        Ok(model)
    }
}

/// Simply supported spans: mode values at the midspan of the first collector's span
/// (the same arithmetic as [`WindowModel::rail_deflection`] there).
fn spans_midspan(params: &ModelParams, window: &WindowParams) -> (Vec<f64>, usize, usize) {
    let l = params.span;
    let n = params.modes;
    let spans = window.spans();
    let m = spans * n;
    let x = (window.spans_behind as f64 + 0.5) * l;
    let s = ((x / l).floor().max(0.0) as usize).min(spans - 1);
    let xi = x / l - s as f64;
    let mut v = vec![0.0; m];
    for k in 0..n {
        v[s * n + k] = ((k + 1) as f64 * std::f64::consts::PI * xi).sin();
    }
    (v, s * n, s * n + n)
}

/// Beam modes: values at the midspan of the first collector's span.
fn beam_midspan(
    b: &BeamBasis,
    params: &ModelParams,
    window: &WindowParams,
) -> (Vec<f64>, usize, usize) {
    let l = params.span;
    let x = (window.spans_behind as f64 + 0.5) * l;
    let (e, xi) = b.locate(x / l);
    let h = hermite(xi);
    let v = b
        .modes
        .iter()
        .map(|mode| (0..4).map(|j| h[j] * mode[e][j]).sum::<f64>())
        .collect();
    (v, 0, b.len())
}
