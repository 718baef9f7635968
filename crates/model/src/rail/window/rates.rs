//! The right-hand side over lanes: mode shapes under the brushes, the brush forces,
//! eq 18 per window mode and eq 8 per collector; and the outputs after a step.
//!
//! The modal equations are diagonal, so everything but the brush coupling is one pass
//! over the modes; the brushes couple through one row of shape values per collector.
//! A beam's shape row is a cubic in the element coordinate: the element's mode values
//! are cached per lane and refreshed only when the lane's collector enters another
//! element, so a stage costs `O(modes)` with no gather.

use super::lanes::{MAX_LANES, Mask};
use super::stepping::Drive;
use super::{AtCollector, Basis, CollectorOutputs, LaneSet, Scratch, WindowCore, WindowOutputs};
use crate::rail::beam::{hermite, hermite_slope};
use crate::units::G;
use crate::{BrushArrangement, LOWER, Outputs, UPPER};

impl<T: LaneSet> WindowCore<T> {
    /// Window position of lane `l`'s collector `k` moved on by `dx`, m from the window's
    /// first support.
    #[inline(always)]
    pub(super) fn window_x(&self, l: usize, k: usize, dx: f64) -> f64 {
        let c = &self.ctl[l];
        (c.span_index[k] - c.first_span) as f64 * self.params.span + c.span_pos[k] + dx
    }

    /// Track position of lane `l`'s collector `k` moved on by `dx`, m.
    #[inline(always)]
    pub(super) fn global_x(&self, l: usize, k: usize, dx: f64) -> f64 {
        let c = &self.ctl[l];
        c.span_index[k] as f64 * self.params.span + c.span_pos[k] + dx
    }

    /// Rail `i`'s surface height and slope under lane `l`'s collector `k` moved on by
    /// `dx`: the irregularity at its track position, and a defect found by the
    /// collector's own span index and position in it (as the report model does, so a
    /// stage on a support cannot fall into the neighbouring span by rounding).
    #[inline(always)]
    pub(super) fn profile(&self, l: usize, i: usize, k: usize, dx: f64) -> (f64, f64) {
        let c = &self.ctl[l];
        let (mut h, mut s) = match &c.profiles[i] {
            Some(p) => p.at(self.global_x(l, k, dx)),
            None => (0.0, 0.0),
        };
        if let Some(d) = &self.defect
            && d.rails[i]
        {
            let span_l = self.params.span;
            let (mut span, mut pos) = (c.span_index[k], c.span_pos[k] + dx);
            // A trailing collector may sit past its span's end between its own events.
            if pos > span_l {
                pos -= span_l;
                span += 1;
            }
            let (dh, ds) = d.profile(span, pos, span_l);
            h += dh;
            s += ds;
        }
        (h, s)
    }

    /// Mode shapes (and, with the convective term, slopes per metre) of every lane at
    /// collector `k` displaced by `dx`, into `s.shape[k·M..]`; returns each lane's range
    /// of modes that can be nonzero there and whether all lanes share it.
    #[inline(always)]
    fn shapes(&self, k: usize, dx: T, s: &mut Scratch<T>) -> ([(usize, usize); MAX_LANES], bool) {
        let span_l = self.params.span;
        let pi = std::f64::consts::PI;
        let m = self.m;
        let slopes = self.params.convective_term;
        let mut range = [(0usize, 0usize); MAX_LANES];
        match &self.basis {
            Basis::Spans => {
                let n = self.params.modes;
                let shape = &mut s.shape[k * m..(k + 1) * m];
                let slope = &mut s.slope[k * m..(k + 1) * m];
                for l in 0..T::LANES {
                    let c = &self.ctl[l];
                    let mut sp = c.span_index[k] - c.first_span;
                    let mut pos = c.span_pos[k] + dx.lane(l);
                    // The first collector stays in its span between events; a trailing one
                    // may sit exactly on a support, where both neighbouring shapes are zero.
                    if pos > span_l {
                        pos -= span_l;
                        sp += 1;
                    }
                    let sp = sp.clamp(0, self.window.spans() as i64 - 1) as usize;
                    let (s1, c1) = (pi * pos / span_l).sin_cos();
                    let (mut sn, mut cn) = (s1, c1);
                    for j in 0..n {
                        shape[sp * n + j].set_lane(l, sn);
                        if slopes {
                            slope[sp * n + j].set_lane(l, cn * (j + 1) as f64 * pi / span_l);
                        }
                        if j + 1 < n {
                            (sn, cn) = (sn * c1 + cn * s1, cn * c1 - sn * s1);
                        }
                    }
                    range[l] = (sp * n, sp * n + n);
                }
            }
            Basis::Beam(phases) => {
                let e_per = phases[0].basis.geometry.elements_per_span;
                let mut xi = [0.0; MAX_LANES];
                for l in 0..T::LANES {
                    let x = self.window_x(l, k, dx.lane(l)) / span_l;
                    let (e, x_e) = phases[0].basis.locate(x);
                    xi[l] = x_e;
                    let key = (self.phase(l), e);
                    if s.row_key[k][l] != key {
                        s.row_key[k][l] = key;
                        let t = &phases[key.0].table[e * m * 4..(e + 1) * m * 4];
                        for j in 0..m {
                            for q in 0..4 {
                                s.rows[k * m + j][q].set_lane(l, t[j * 4 + q]);
                            }
                        }
                    }
                    range[l] = (0, m);
                }
                let xi = T::from_lanes(|l| xi[l]);
                let hn = hermite(xi);
                let rows = &s.rows[k * m..(k + 1) * m];
                let shape = &mut s.shape[k * m..(k + 1) * m];
                for j in 0..m {
                    let d = &rows[j];
                    shape[j] = hn[0] * d[0] + hn[1] * d[1] + hn[2] * d[2] + hn[3] * d[3];
                }
                if slopes {
                    let hs = hermite_slope(xi);
                    let per_m = T::from(e_per as f64 / span_l);
                    let slope = &mut s.slope[k * m..(k + 1) * m];
                    for j in 0..m {
                        let d = &rows[j];
                        slope[j] =
                            (hs[0] * d[0] + hs[1] * d[1] + hs[2] * d[2] + hs[3] * d[3]) * per_m;
                    }
                }
                return (range, true);
            }
        }
        let same = range[..T::LANES].iter().all(|&r| r == range[0]);
        (range, same)
    }

    /// `dy/dt` at state `y`, every lane's collectors displaced by its `dx` along the track.
    #[inline(always)]
    pub(super) fn rates(
        &self,
        y: &[T],
        dx: T,
        d: &Drive<T>,
        out: &mut [T],
        s: &mut Scratch<T>,
        mut at: Option<&mut [AtCollector<T>; 2]>,
    ) {
        let p = &self.params;
        let m = self.m;
        let v = d.speed;
        let mut range = [[(0usize, 0usize); MAX_LANES]; 2];
        let mut same = [true; 2];
        for k in 0..self.c {
            (range[k], same[k]) = self.shapes(k, dx, s);
        }
        let single_sided = p.arrangement == BrushArrangement::SingleSided;
        let plain = self.defect.is_none() && !self.has_profiles;
        let mut force = [[T::zero(); 2]; 2];
        for i in 0..2 {
            let coef = &self.lane_coef[i];
            let oq = 2 * self.c + i * m;
            let od = oq + 2 * m;
            let preload = if i == UPPER { -p.preload } else { p.preload };
            for k in 0..self.c {
                let sh = &s.shape[k * m..(k + 1) * m];
                let sl = &s.slope[k * m..(k + 1) * m];
                let (y_under, v_under) = if same[k] {
                    let (lo, hi) = range[k][0];
                    under(y, oq, od, lo, hi, sh, sl, v, p.convective_term)
                } else {
                    let mut yu = T::zero();
                    let mut vu = T::zero();
                    for l in 0..T::LANES {
                        let (lo, hi) = range[k][l];
                        let (a, b) =
                            under_lane(y, oq, od, lo, hi, sh, sl, v.lane(l), l, p.convective_term);
                        yu.set_lane(l, a);
                        vu.set_lane(l, b);
                    }
                    (yu, vu)
                };
                let (r, dr) = if plain {
                    (T::zero(), T::zero())
                } else {
                    let mut r = T::zero();
                    let mut dr = T::zero();
                    for l in 0..T::LANES {
                        let (a, b) = self.profile(l, i, k, dx.lane(l));
                        r.set_lane(l, a);
                        dr.set_lane(l, b);
                    }
                    (r, dr)
                };
                let (yc, vc) = (y[2 * k], y[2 * k + 1]);
                let c_brush = if k == 0 {
                    d.lead_damping[i]
                } else {
                    T::from(p.brushes[i].damping)
                };
                // eq 17 without the preload, on the rail surface (deflection + irregularity).
                let f = T::from(p.brushes[i].spring_rate) * (yc - (y_under + r))
                    + c_brush * (vc - (v_under + v * dr));
                force[i][k] = f;
                if let Some(at) = at.as_deref_mut() {
                    at[k].y_under[i] = y_under + r;
                    at[k].force[i] = f;
                }
            }
            // eq 18 per window mode: damping, stiffness, gravity, then each brush force.
            for j in 0..m {
                out[oq + j] = y[od + j];
                out[od + j] =
                    coef.gravity[j] - (coef.damp[j] * y[od + j] + coef.omega_sq[j] * y[oq + j]);
            }
            let pre = T::from(preload);
            for k in 0..self.c {
                let sh = &s.shape[k * m..(k + 1) * m];
                if same[k] {
                    let (lo, hi) = range[k][0];
                    for j in lo..hi {
                        let gain_shape = sh[j] * coef.gain;
                        if single_sided {
                            out[od + j] += gain_shape * pre;
                        }
                        out[od + j] += gain_shape * force[i][k];
                    }
                } else {
                    for l in 0..T::LANES {
                        let (lo, hi) = range[k][l];
                        let (g, f) = (coef.gain.lane(l), force[i][k].lane(l));
                        for j in lo..hi {
                            let gain_shape = sh[j].lane(l) * g;
                            let mut o = out[od + j].lane(l);
                            if single_sided {
                                o += gain_shape * preload;
                            }
                            o += gain_shape * f;
                            out[od + j].set_lane(l, o);
                        }
                    }
                }
            }
        }
        let inv_m = T::from(1.0 / p.collector_mass);
        for k in 0..self.c {
            let (yc, vc) = (y[2 * k], y[2 * k + 1]);
            let actuator = if k == 0 { d.damper_force } else { T::zero() };
            // eq 8 plus the collector–vehicle suspension acting on the relative motion.
            let vehicle = actuator
                - T::from(p.vehicle_damping) * (vc - d.heave_vel)
                - T::from(self.window.suspension_stiffness)
                    * (yc - T::from(self.y_eq) - d.heave_disp);
            let free = T::from(p.weight_fraction * G) + vehicle * inv_m;
            out[2 * k] = vc;
            out[2 * k + 1] = free - (force[UPPER][k] + force[LOWER][k]) * inv_m;
        }
        if let Some(at) = at {
            for (k, a) in at.iter_mut().enumerate().take(self.c) {
                let sh = &s.shape[k * m..(k + 1) * m];
                for i in 0..2 {
                    let od = 2 * self.c + i * m + 2 * m;
                    if same[k] {
                        let (lo, hi) = range[k][0];
                        let mut sum = T::from(-0.0);
                        for j in lo..hi {
                            sum += out[od + j] * sh[j];
                        }
                        a.acc_under[i] = sum;
                        continue;
                    }
                    let mut acc = T::zero();
                    for l in 0..T::LANES {
                        let (lo, hi) = range[k][l];
                        let mut sum = -0.0;
                        for j in lo..hi {
                            sum += out[od + j].lane(l) * sh[j].lane(l);
                        }
                        acc.set_lane(l, sum);
                    }
                    a.acc_under[i] = acc;
                }
            }
        }
    }

    /// Evaluate the outputs of every lane at the current state.
    #[inline(always)]
    pub(super) fn update_outputs(&mut self, d: &Drive<T>, entered: Mask) {
        let mut work = std::mem::take(&mut self.work);
        let mut at = [AtCollector::<T>::default(); 2];
        self.rates(
            &self.y,
            T::zero(),
            d,
            &mut work.k[0],
            &mut work.scratch,
            Some(&mut at),
        );
        let rate = &work.k[0];
        let p = &self.params;
        let pressure = |a: &AtCollector<T>| {
            let (pre, mb) = (T::from(p.preload), T::from(p.brush_mass));
            [
                pre - a.force[UPPER] + mb * a.acc_under[UPPER],
                pre + a.force[LOWER] - mb * a.acc_under[LOWER],
            ]
        };
        let mut mid = [T::zero(); 2];
        for i in 0..2 {
            let oq = self.q_offset(i);
            let (_, lo, hi) = self.coef[0][i].midspan;
            let ms = &self.lane_coef[i].midspan;
            let mut sum = T::from(-0.0);
            for k in lo..hi {
                sum += self.y[oq + k] * ms[k];
            }
            mid[i] = sum;
        }
        let hot = &mut self.hot;
        for k in 0..self.c {
            hot.disp[k] = self.y[2 * k];
            hot.vel[k] = self.y[2 * k + 1];
            hot.acc[k] = rate[2 * k + 1];
            hot.rail_under[k] = at[k].y_under;
            hot.brush_pressure[k] = pressure(&at[k]);
        }
        hot.rail_midspan = mid;
        hot.span_entered = entered;
        self.work = work;
        self.k1_ready = true;
        self.last_drive = *d;
        if T::LANES == 1 {
            self.outputs = self.scalar_outputs(d.speed.lane(0));
        }
    }

    /// Lane `l`'s outputs in the report model's terms.
    pub fn lane_window_outputs(&self, l: usize, speed: f64) -> WindowOutputs {
        let h = &self.hot;
        let span_l = self.params.span;
        let ctl = &self.ctl[l];
        let lane2 = |x: [T; 2]| [x[0].lane(l), x[1].lane(l)];
        let lead = Outputs {
            time: self.time,
            position: self.global_x(l, 0, 0.0),
            speed,
            span_index: ctl.span_index[0],
            span_phase: ctl.span_pos[0] / span_l,
            collector_disp: h.disp[0].lane(l),
            collector_vel: h.vel[0].lane(l),
            collector_acc: h.acc[0].lane(l),
            rail_under: lane2(h.rail_under[0]),
            rail_midspan: lane2(h.rail_midspan),
            brush_pressure: lane2(h.brush_pressure[0]),
            // The window model keeps the report's linear contact (config refuses one-sided).
            brush_gap: [0.0; 2],
            span_entered: h.span_entered & (1 << l) != 0,
        };
        let trailing = (self.c == 2).then(|| CollectorOutputs {
            position: self.global_x(l, 1, 0.0),
            disp: h.disp[1].lane(l),
            vel: h.vel[1].lane(l),
            acc: h.acc[1].lane(l),
            rail_under: lane2(h.rail_under[1]),
            brush_pressure: lane2(h.brush_pressure[1]),
        });
        WindowOutputs { lead, trailing }
    }

    fn scalar_outputs(&self, speed: f64) -> WindowOutputs {
        self.lane_window_outputs(0, speed)
    }
}

/// Deflection and velocity of the rail surface under a brush over modes `lo..hi`, every
/// lane alike.
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn under<T: LaneSet>(
    y: &[T],
    oq: usize,
    od: usize,
    lo: usize,
    hi: usize,
    sh: &[T],
    sl: &[T],
    v: T,
    convective: bool,
) -> (T, T) {
    let mut y_under = y[oq + lo] * sh[lo];
    let mut v_under = y[od + lo] * sh[lo];
    for j in lo + 1..hi {
        y_under += y[oq + j] * sh[j];
        v_under += y[od + j] * sh[j];
    }
    if convective {
        let mut d = T::zero();
        for j in lo..hi {
            d += y[oq + j] * sl[j];
        }
        v_under += v * d;
    }
    (y_under, v_under)
}

/// [`under`] for lane `l` alone (lanes whose ranges differ).
#[allow(clippy::too_many_arguments)]
#[inline(always)]
fn under_lane<T: LaneSet>(
    y: &[T],
    oq: usize,
    od: usize,
    lo: usize,
    hi: usize,
    sh: &[T],
    sl: &[T],
    v: f64,
    l: usize,
    convective: bool,
) -> (f64, f64) {
    let mut y_under = y[oq + lo].lane(l) * sh[lo].lane(l);
    let mut v_under = y[od + lo].lane(l) * sh[lo].lane(l);
    for j in lo + 1..hi {
        y_under += y[oq + j].lane(l) * sh[j].lane(l);
        v_under += y[od + j].lane(l) * sh[j].lane(l);
    }
    if convective {
        let mut d = 0.0;
        for j in lo..hi {
            d += y[oq + j].lane(l) * sl[j].lane(l);
        }
        v_under += v * d;
    }
    (y_under, v_under)
}
