//! The hot path: stepping every lane, splitting at support crossings, window shifts
//! and the RK4 step. The right-hand side is in `rates.rs`.

use super::lanes::{MAX_LANES, Mask, all_lanes};
use super::{Basis, LaneSet, VehicleHeave, WindowCore, WindowModel};
use crate::{RailDefect, StepInputs};

/// The inputs of one step as lane vectors (held over the step).
#[derive(Clone, Copy, Debug, Default)]
pub(super) struct Drive<T> {
    pub(super) speed: T,
    pub(super) damper_force: T,
    /// The lead collector's brush damping per rail (the input's, or the passive `C_i`).
    pub(super) lead_damping: [T; 2],
    pub(super) heave_disp: T,
    pub(super) heave_vel: T,
}

impl<T: LaneSet> Drive<T> {
    /// Every lane of every input has the same bits as in `o`.
    fn same_bits(&self, o: &Drive<T>) -> bool {
        let same = |a: T, b: T| (0..T::LANES).all(|l| a.lane(l).to_bits() == b.lane(l).to_bits());
        same(self.speed, o.speed)
            && same(self.damper_force, o.damper_force)
            && same(self.lead_damping[0], o.lead_damping[0])
            && same(self.lead_damping[1], o.lead_damping[1])
            && same(self.heave_disp, o.heave_disp)
            && same(self.heave_vel, o.heave_vel)
    }
}

impl WindowModel {
    /// Put a rail defect on the track (or take it away) from the next step; the span
    /// index counts from the first collector's starting span, as in [`crate::Model`].
    pub fn set_rail_defect(&mut self, defect: Option<RailDefect>) {
        self.defect = defect;
        self.k1_ready = false;
    }

    /// Advance one plant step with inputs and heave held constant.
    pub fn step(&mut self, inputs: &StepInputs, heave: VehicleHeave) {
        self.step_lanes(std::slice::from_ref(inputs), std::slice::from_ref(&heave));
    }
}

impl<T: LaneSet> WindowCore<T> {
    /// Advance one plant step, lane `l` with `inputs[l]` and `heave[l]` held constant
    /// (a slice of one applies to every lane).
    #[inline(always)]
    pub fn step_lanes(&mut self, inputs: &[StepInputs], heave: &[VehicleHeave]) {
        let at = |l: usize, n: usize| if n == 1 { 0 } else { l };
        let (ni, nh) = (inputs.len(), heave.len());
        assert!(
            (ni == 1 || ni == T::LANES) && (nh == 1 || nh == T::LANES),
            "one input and heave, or one per lane"
        );
        let p = &self.params;
        let drive = Drive {
            speed: T::from_lanes(|l| inputs[at(l, ni)].speed),
            damper_force: T::from_lanes(|l| inputs[at(l, ni)].damper_force),
            lead_damping: std::array::from_fn(|i| {
                T::from_lanes(|l| {
                    inputs[at(l, ni)]
                        .brush_damping
                        .unwrap_or(p.brushes[i].damping)
                })
            }),
            heave_disp: T::from_lanes(|l| heave[at(l, nh)].disp),
            heave_vel: T::from_lanes(|l| heave[at(l, nh)].vel),
        };
        let h = self.integration.h();
        let mut entered: Mask = 0;
        // The outputs' evaluation is the first stage's rate if nothing changed since.
        self.k1_ready &= drive.same_bits(&self.last_drive);
        for _ in 0..self.integration.substeps {
            entered |= self.advance(h, &drive);
        }
        self.time += self.integration.dt;
        self.update_outputs(&drive, entered);
    }

    /// Integrate `h` s, each lane split where any of its collectors crosses a support;
    /// the lanes whose lead collector entered a span.
    #[inline(always)]
    fn advance(&mut self, h: f64, d: &Drive<T>) -> Mask {
        let l_span = self.params.span;
        let lanes = T::LANES;
        let mut left = [h; MAX_LANES];
        let mut busy: Mask = all_lanes::<T>();
        let mut entered: Mask = 0;
        while busy != 0 {
            let mut tau = [0.0; MAX_LANES];
            let mut crossing = [[0i64; 2]; MAX_LANES];
            let mut moving: Mask = 0;
            for l in 0..lanes {
                if busy & (1 << l) == 0 {
                    continue;
                }
                let v = d.speed.lane(l);
                let (h, ctl) = (left[l], &self.ctl[l]);
                let mut t_l = h;
                let cr = &mut crossing[l];
                for k in 0..self.c {
                    let end = ctl.span_pos[k] + v * h;
                    let cand = if end >= l_span {
                        Some((((l_span - ctl.span_pos[k]) / v).clamp(0.0, h), 1))
                    } else if end < 0.0 {
                        Some(((-ctl.span_pos[k] / v).clamp(0.0, h), -1))
                    } else {
                        None
                    };
                    if let Some((t, dir)) = cand {
                        if t < t_l {
                            *cr = [0, 0];
                            t_l = t;
                        }
                        if t <= t_l {
                            cr[k] = dir;
                        }
                    }
                }
                tau[l] = t_l;
                if t_l > 0.0 {
                    moving |= 1 << l;
                }
            }
            self.integrate(T::from_lanes(|l| tau[l]), moving, d);
            self.k1_ready = false;
            let mut shifts = [0i64; MAX_LANES];
            for l in 0..lanes {
                if busy & (1 << l) == 0 {
                    continue;
                }
                let v = d.speed.lane(l);
                let ctl = &mut self.ctl[l];
                for k in 0..self.c {
                    if crossing[l][k] == 0 {
                        ctl.span_pos[k] += v * tau[l];
                    } else {
                        let dir = crossing[l][k];
                        ctl.span_index[k] += dir;
                        ctl.span_pos[k] = if dir > 0 { 0.0 } else { l_span };
                        if k == 0 {
                            shifts[l] = dir;
                            entered |= 1 << l;
                        }
                    }
                }
                if crossing[l] == [0, 0] {
                    busy &= !(1 << l);
                } else {
                    left[l] -= tau[l];
                    if left[l] <= 0.0 {
                        busy &= !(1 << l);
                    }
                }
            }
            if shifts[..lanes].iter().any(|&s| s != 0) {
                self.shift_lanes(&shifts[..lanes]);
            }
        }
        entered
    }

    /// Move lane `l`'s window by `dirs[l]` spans with its first collector (0: stays);
    /// an entering span starts from its static state at rest.
    pub(super) fn shift_lanes(&mut self, dirs: &[i64]) {
        let phases = self.coef.len();
        let mut from = [0usize; MAX_LANES];
        for (l, &dir) in dirs.iter().enumerate() {
            from[l] = self.phase(l);
            let c = &mut self.ctl[l];
            c.first_span += dir;
            c.phase = c.first_span.rem_euclid(phases as i64) as usize;
        }
        let m = self.m;
        match &self.basis {
            Basis::Spans => {
                let n = self.params.modes;
                for (l, &dir) in dirs.iter().enumerate() {
                    if dir == 0 {
                        continue;
                    }
                    for i in 0..2 {
                        let rest = &self.coef[0][i].rest;
                        let oq = 2 * self.c + i * m;
                        for (off, is_rate) in [(oq, false), (oq + 2 * m, true)] {
                            let q = &mut self.y[off..off + m];
                            let entering = |k: usize| if is_rate { 0.0 } else { rest[k] };
                            if dir > 0 {
                                for k in 0..m - n {
                                    let x = q[k + n].lane(l);
                                    q[k].set_lane(l, x);
                                }
                                for k in m - n..m {
                                    q[k].set_lane(l, entering(k));
                                }
                            } else {
                                for k in (n..m).rev() {
                                    let x = q[k - n].lane(l);
                                    q[k].set_lane(l, x);
                                }
                                for k in 0..n {
                                    q[k].set_lane(l, entering(k));
                                }
                            }
                        }
                    }
                }
            }
            Basis::Beam(beam) => {
                // One matrix product for all lanes that leave the same phase the same way;
                // each lane does the scalar product's operations on its own values.
                for dir in [1i64, -1] {
                    for ph in 0..phases {
                        let mask: Mask = (0..dirs.len())
                            .filter(|&l| dirs[l] == dir && from[l] == ph)
                            .fold(0, |a, l| a | 1 << l);
                        if mask == 0 {
                            continue;
                        }
                        let to = (ph as i64 + dir).rem_euclid(phases as i64) as usize;
                        let (t, s) = if dir > 0 {
                            &beam[ph].forward
                        } else {
                            &beam[ph].backward
                        };
                        for i in 0..2 {
                            let scale = T::from(self.coef[to][i].static_scale);
                            for (k, add) in [(0usize, true), (2usize, false)] {
                                let off = 2 * self.c + i * m + k * m;
                                let q = &self.y[off..off + m];
                                for r in 0..m {
                                    let row = &t[r * m..r * m + m];
                                    let mut acc = if add {
                                        scale * T::from(s[r])
                                    } else {
                                        T::zero()
                                    };
                                    for j in 0..m {
                                        acc += T::from(row[j]) * q[j];
                                    }
                                    self.work.shifted[r] = acc;
                                }
                                for r in 0..m {
                                    let y = &mut self.y[off + r];
                                    *y = T::select(mask, self.work.shifted[r], *y);
                                }
                            }
                        }
                    }
                }
            }
        }
        self.k1_ready = false;
        for (l, &dir) in dirs.iter().enumerate() {
            if dir != 0 {
                self.work.scratch.row_key[0][l] = (usize::MAX, 0);
                self.work.scratch.row_key[1][l] = (usize::MAX, 0);
                if phases > 1 {
                    self.load_lane_coef(l);
                }
            }
        }
    }

    /// One RK4 step of `tau` s per lane from the current positions (none crosses a
    /// support inside); only the lanes in `moving` change.
    #[inline(always)]
    fn integrate(&mut self, tau: T, moving: Mask, d: &Drive<T>) {
        if moving == 0 {
            return;
        }
        let mut work = std::mem::take(&mut self.work);
        let dim = self.y.len();
        let half = T::from(0.5) * tau;
        let v = d.speed;
        {
            let [k1, k2, k3, k4] = &mut work.k;
            let (tmp, scratch) = (&mut work.tmp, &mut work.scratch);
            if !self.k1_ready {
                self.rates(&self.y, T::zero(), d, k1, scratch, None);
            }
            for j in 0..dim {
                tmp[j] = self.y[j] + k1[j] * half;
            }
            self.rates(tmp, v * half, d, k2, scratch, None);
            for j in 0..dim {
                tmp[j] = self.y[j] + k2[j] * half;
            }
            self.rates(tmp, v * half, d, k3, scratch, None);
            for j in 0..dim {
                tmp[j] = self.y[j] + k3[j] * tau;
            }
            self.rates(tmp, v * tau, d, k4, scratch, None);
            // y + h/6 (k1 + 2(k2 + k3) + k4), the same association as `rk4_step`.
            let sixth = tau / T::from(6.0);
            let two = T::from(2.0);
            if moving == all_lanes::<T>() {
                for j in 0..dim {
                    let slope = (k1[j] + (k2[j] + k3[j]) * two) + k4[j];
                    self.y[j] += slope * sixth;
                }
            } else {
                for j in 0..dim {
                    let slope = (k1[j] + (k2[j] + k3[j]) * two) + k4[j];
                    self.y[j] = T::select(moving, self.y[j] + slope * sixth, self.y[j]);
                }
            }
        }
        self.work = work;
    }
}
