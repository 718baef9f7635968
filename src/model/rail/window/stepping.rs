//! The hot path: RK4 stages, window shifts and the outputs after a step.

use super::{AtCollector, Basis, CollectorOutputs, VehicleHeave, WindowModel, WindowOutputs, Work};
use crate::model::RailDefect;
use crate::model::rail::beam::{hermite, hermite_slope};
use crate::model::{BrushArrangement, LOWER, Outputs, StepInputs, UPPER};
use crate::units::G;

impl WindowModel {
    /// Window position of collector `k` moved on by `dx`, m from the window's first support.
    pub(super) fn window_x(&self, k: usize, dx: f64) -> f64 {
        (self.span_index[k] - self.first_span) as f64 * self.params.span + self.span_pos[k] + dx
    }

    /// Track position of collector `k` moved on by `dx`, m.
    fn global_x(&self, k: usize, dx: f64) -> f64 {
        self.span_index[k] as f64 * self.params.span + self.span_pos[k] + dx
    }

    /// Rail `i`'s surface height and slope under collector `k` moved on by `dx`: the
    /// irregularity at its track position, and a defect found by the collector's own span
    /// index and position in it (as the report model does, so a stage on a support cannot
    /// fall into the neighbouring span by rounding).
    #[inline(always)]
    pub(super) fn profile(&self, i: usize, k: usize, dx: f64) -> (f64, f64) {
        let (mut h, mut s) = match &self.profiles[i] {
            Some(p) => p.at(self.global_x(k, dx)),
            None => (0.0, 0.0),
        };
        if let Some(d) = &self.defect
            && d.rails[i]
        {
            let l = self.params.span;
            let (mut span, mut pos) = (self.span_index[k], self.span_pos[k] + dx);
            // A trailing collector may sit past its span's end between its own events.
            if pos > l {
                pos -= l;
                span += 1;
            }
            let (dh, ds) = d.profile(span, pos, l);
            h += dh;
            s += ds;
        }
        (h, s)
    }

    /// Put a rail defect on the track (or take it away) from the next step; the span
    /// index counts from the first collector's starting span, as in [`crate::model::Model`].
    pub fn set_rail_defect(&mut self, defect: Option<RailDefect>) {
        self.defect = defect;
    }

    /// Advance one plant step with inputs and heave held constant.
    pub fn step(&mut self, inputs: &StepInputs, heave: VehicleHeave) {
        let h = self.integration.h();
        let mut entered = false;
        for _ in 0..self.integration.substeps {
            entered |= self.advance(h, inputs, heave);
        }
        self.time += self.integration.dt;
        self.update_outputs(inputs, heave, entered);
    }

    /// Integrate `h` s, splitting where any collector crosses a support.
    fn advance(&mut self, mut h: f64, inputs: &StepInputs, heave: VehicleHeave) -> bool {
        let v = inputs.speed;
        let l = self.params.span;
        let mut entered = false;
        loop {
            let mut tau = h;
            let mut crossing = [0i64; 2];
            for k in 0..self.c {
                let end = self.span_pos[k] + v * h;
                let cand = if end >= l {
                    Some((((l - self.span_pos[k]) / v).clamp(0.0, h), 1))
                } else if end < 0.0 {
                    Some(((-self.span_pos[k] / v).clamp(0.0, h), -1))
                } else {
                    None
                };
                if let Some((t, dir)) = cand {
                    if t < tau {
                        crossing = [0, 0];
                        tau = t;
                    }
                    if t <= tau {
                        crossing[k] = dir;
                    }
                }
            }
            self.integrate(tau, inputs, heave);
            for k in 0..self.c {
                if crossing[k] == 0 {
                    self.span_pos[k] += v * tau;
                } else {
                    let dir = crossing[k];
                    self.span_index[k] += dir;
                    self.span_pos[k] = if dir > 0 { 0.0 } else { l };
                    if k == 0 {
                        self.shift_window(dir);
                        entered = true;
                    }
                }
            }
            if crossing == [0, 0] {
                return entered;
            }
            h -= tau;
            if h <= 0.0 {
                return entered;
            }
        }
    }

    /// Move the window by `dir` spans with the first collector; the entering span starts
    /// from its static state at rest.
    pub(super) fn shift_window(&mut self, dir: i64) {
        let from = self.phase();
        self.first_span += dir;
        let to = self.phase();
        let m = self.m;
        match &self.basis {
            Basis::Spans => {
                let n = self.params.modes;
                for i in 0..2 {
                    let rest = &self.coef[to][i].rest;
                    for (off, is_rate) in
                        [(self.q_offset(i), false), (self.q_offset(i) + 2 * m, true)]
                    {
                        let q = &mut self.y[off..off + m];
                        if dir > 0 {
                            q.copy_within(n.., 0);
                            for k in m - n..m {
                                q[k] = if is_rate { 0.0 } else { rest[k] };
                            }
                        } else {
                            q.copy_within(..m - n, n);
                            for k in 0..n {
                                q[k] = if is_rate { 0.0 } else { rest[k] };
                            }
                        }
                    }
                }
            }
            Basis::Beam(phases) => {
                let (t, s) = if dir > 0 {
                    &phases[from].forward
                } else {
                    &phases[from].backward
                };
                for i in 0..2 {
                    let scale = self.coef[to][i].static_scale;
                    for (k, add) in [(0usize, true), (2usize, false)] {
                        let off = self.q_offset(i) + k * m;
                        let q = &self.y[off..off + m];
                        for r in 0..m {
                            let row = &t[r * m..r * m + m];
                            let mut acc = if add { scale * s[r] } else { 0.0 };
                            for j in 0..m {
                                acc += row[j] * q[j];
                            }
                            self.work.shifted[r] = acc;
                        }
                        self.y[off..off + m].copy_from_slice(&self.work.shifted);
                    }
                }
            }
        }
    }

    /// One RK4 step of `tau` s from the current positions (none crosses a support inside).
    fn integrate(&mut self, tau: f64, inputs: &StepInputs, heave: VehicleHeave) {
        if tau <= 0.0 {
            return;
        }
        let v = inputs.speed;
        let mut work = std::mem::replace(
            &mut self.work,
            Work {
                k: Default::default(),
                tmp: Vec::new(),
                shape: Vec::new(),
                slope: Vec::new(),
                shifted: Vec::new(),
            },
        );
        let dim = self.y.len();
        let half = 0.5 * tau;
        {
            let [k1, k2, k3, k4] = &mut work.k;
            self.rates(
                &self.y,
                0.0,
                inputs,
                heave,
                k1,
                &mut work.shape,
                &mut work.slope,
                None,
            );
            for j in 0..dim {
                work.tmp[j] = self.y[j] + k1[j] * half;
            }
            self.rates(
                &work.tmp,
                v * half,
                inputs,
                heave,
                k2,
                &mut work.shape,
                &mut work.slope,
                None,
            );
            for j in 0..dim {
                work.tmp[j] = self.y[j] + k2[j] * half;
            }
            self.rates(
                &work.tmp,
                v * half,
                inputs,
                heave,
                k3,
                &mut work.shape,
                &mut work.slope,
                None,
            );
            for j in 0..dim {
                work.tmp[j] = self.y[j] + k3[j] * tau;
            }
            self.rates(
                &work.tmp,
                v * tau,
                inputs,
                heave,
                k4,
                &mut work.shape,
                &mut work.slope,
                None,
            );
            // y + h/6 (k1 + 2(k2 + k3) + k4), the same association as `rk4_step`.
            let sixth = tau / 6.0;
            for j in 0..dim {
                let slope = (k1[j] + (k2[j] + k3[j]) * 2.0) + k4[j];
                self.y[j] += slope * sixth;
            }
        }
        self.work = work;
    }

    /// Mode shapes (and slopes per metre) at collector `k` displaced by `dx`; returns the
    /// range of modes that can be nonzero there.
    #[inline(always)]
    fn shapes(&self, k: usize, dx: f64, shape: &mut [f64], slope: &mut [f64]) -> (usize, usize) {
        let l = self.params.span;
        let pi = std::f64::consts::PI;
        match &self.basis {
            Basis::Spans => {
                let n = self.params.modes;
                let mut s = self.span_index[k] - self.first_span;
                let mut pos = self.span_pos[k] + dx;
                // The first collector stays in its span between events; a trailing one may
                // sit exactly on a support, where both neighbouring shapes are zero.
                if pos > l {
                    pos -= l;
                    s += 1;
                }
                let s = s.clamp(0, self.window.spans() as i64 - 1) as usize;
                let (s1, c1) = (pi * pos / l).sin_cos();
                let (mut sn, mut cn) = (s1, c1);
                for j in 0..n {
                    shape[s * n + j] = sn;
                    slope[s * n + j] = cn * (j + 1) as f64 * pi / l;
                    if j + 1 < n {
                        (sn, cn) = (sn * c1 + cn * s1, cn * c1 - sn * s1);
                    }
                }
                (s * n, s * n + n)
            }
            Basis::Beam(phases) => {
                let ph = &phases[self.phase()];
                let x = self.window_x(k, dx) / l;
                let (e, xi) = ph.basis.locate(x);
                let hn = hermite(xi);
                let hs = hermite_slope(xi);
                let per_m = ph.basis.geometry.elements_per_span as f64 / l;
                let m = self.m;
                let row = &ph.table[e * m * 4..(e + 1) * m * 4];
                for j in 0..m {
                    let d = &row[j * 4..j * 4 + 4];
                    shape[j] = hn[0] * d[0] + hn[1] * d[1] + hn[2] * d[2] + hn[3] * d[3];
                    slope[j] = (hs[0] * d[0] + hs[1] * d[1] + hs[2] * d[2] + hs[3] * d[3]) * per_m;
                }
                (0, m)
            }
        }
    }

    /// `dy/dt` at state `y`, every collector displaced by `dx` along the track.
    #[allow(clippy::too_many_arguments)]
    #[inline(always)]
    fn rates(
        &self,
        y: &[f64],
        dx: f64,
        inputs: &StepInputs,
        heave: VehicleHeave,
        out: &mut [f64],
        shape: &mut [f64],
        slope: &mut [f64],
        mut at: Option<&mut [AtCollector; 2]>,
    ) {
        let p = &self.params;
        let m = self.m;
        let phase = self.phase();
        let v = inputs.speed;
        let mut range = [(0usize, 0usize); 2];
        for k in 0..self.c {
            range[k] = self.shapes(
                k,
                dx,
                &mut shape[k * m..(k + 1) * m],
                &mut slope[k * m..(k + 1) * m],
            );
        }
        let single_sided = p.arrangement == BrushArrangement::SingleSided;
        let mut force = [[0.0f64; 2]; 2];
        for i in 0..2 {
            let coef = &self.coef[phase][i];
            let oq = self.q_offset(i);
            let od = oq + 2 * m;
            let preload = if i == UPPER { -p.preload } else { p.preload };
            for k in 0..self.c {
                let (lo, hi) = range[k];
                let sh = &shape[k * m..(k + 1) * m];
                let mut y_under = y[oq + lo] * sh[lo];
                let mut v_under = y[od + lo] * sh[lo];
                for j in lo + 1..hi {
                    y_under += y[oq + j] * sh[j];
                    v_under += y[od + j] * sh[j];
                }
                if p.convective_term {
                    let sl = &slope[k * m..(k + 1) * m];
                    let mut d = 0.0;
                    for j in lo..hi {
                        d += y[oq + j] * sl[j];
                    }
                    v_under += v * d;
                }
                let (r, dr) = self.profile(i, k, dx);
                let (yc, vc) = (y[2 * k], y[2 * k + 1]);
                let c_brush = match (k, inputs.brush_damping) {
                    (0, Some(c)) => c,
                    _ => p.brushes[i].damping,
                };
                // eq 17 without the preload, on the rail surface (deflection + irregularity).
                let f = p.brushes[i].spring_rate * (yc - (y_under + r))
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
            for k in 0..self.c {
                let (lo, hi) = range[k];
                let sh = &shape[k * m..(k + 1) * m];
                for j in lo..hi {
                    let gain_shape = sh[j] * coef.gain;
                    if single_sided {
                        out[od + j] += gain_shape * preload;
                    }
                    out[od + j] += gain_shape * force[i][k];
                }
            }
        }
        let inv_m = 1.0 / p.collector_mass;
        for k in 0..self.c {
            let (yc, vc) = (y[2 * k], y[2 * k + 1]);
            let actuator = if k == 0 { inputs.damper_force } else { 0.0 };
            // eq 8 plus the collector–vehicle suspension acting on the relative motion.
            let vehicle = actuator
                - p.vehicle_damping * (vc - heave.vel)
                - self.window.suspension_stiffness * (yc - self.y_eq - heave.disp);
            let free = p.weight_fraction * G + vehicle * inv_m;
            out[2 * k] = vc;
            out[2 * k + 1] = free - (force[UPPER][k] + force[LOWER][k]) * inv_m;
        }
        if let Some(at) = at {
            for (k, a) in at.iter_mut().enumerate().take(self.c) {
                let (lo, hi) = range[k];
                let sh = &shape[k * m..(k + 1) * m];
                for i in 0..2 {
                    let od = self.q_offset(i) + 2 * m;
                    a.acc_under[i] = (lo..hi).map(|j| out[od + j] * sh[j]).sum();
                }
            }
        }
    }

    pub(super) fn update_outputs(
        &mut self,
        inputs: &StepInputs,
        heave: VehicleHeave,
        entered: bool,
    ) {
        let mut work = std::mem::take(&mut self.work.k[0]);
        let mut shape = std::mem::take(&mut self.work.shape);
        let mut slope = std::mem::take(&mut self.work.slope);
        let mut at = [AtCollector::default(); 2];
        self.rates(
            &self.y,
            0.0,
            inputs,
            heave,
            &mut work,
            &mut shape,
            &mut slope,
            Some(&mut at),
        );
        let p = &self.params;
        let l = p.span;
        let pressure = |a: &AtCollector| {
            [
                p.preload - a.force[UPPER] + p.brush_mass * a.acc_under[UPPER],
                p.preload + a.force[LOWER] - p.brush_mass * a.acc_under[LOWER],
            ]
        };
        let mid = (self.window.spans_behind as f64 + 0.5) * l;
        let lead = Outputs {
            time: self.time,
            position: self.global_x(0, 0.0),
            speed: inputs.speed,
            span_index: self.span_index[0],
            span_phase: self.span_pos[0] / l,
            collector_disp: self.y[0],
            collector_vel: self.y[1],
            collector_acc: work[1],
            rail_under: at[0].y_under,
            rail_midspan: [
                self.rail_deflection(UPPER, mid),
                self.rail_deflection(LOWER, mid),
            ],
            brush_pressure: pressure(&at[0]),
            span_entered: entered,
        };
        let trailing = (self.c == 2).then(|| CollectorOutputs {
            position: self.global_x(1, 0.0),
            disp: self.y[2],
            vel: self.y[3],
            acc: work[3],
            rail_under: at[1].y_under,
            brush_pressure: pressure(&at[1]),
        });
        self.outputs = WindowOutputs { lead, trailing };
        self.work.k[0] = work;
        self.work.shape = shape;
        self.work.slope = slope;
    }
}
