#!/usr/bin/env python3
"""Event-driven reference of the collector-rail model with ONE-SIDED brush contact:
`scipy.integrate.solve_ivp` (DOP853) with every support crossing and every change of
contact a terminal event, the integration restarted after each. Table 1 of the report
(table1.py: one rail mode, alpha = 0, rail damping ratio 0.02, sag forcing 4g/pi, rails
reset to the static sag SAG at each span entry, collector at yc = 0 at rest, pos = 0).
It shares no code with the Rust model (crates/model/src/equations.rs, stepper.rs).

All positive downward; index 0 = upper rail/brush, 1 = lower. One mode, s = sin(pi pos/span).
  linear brush force   f_i = K (yc - a_i s) + C (vc - v_i s)     (no convective term)
  linear pressure      p_0 = P0 - f_0,  p_1 = P0 + f_1
  collector            acc = -(f_0 + f_1)/MC
  rail i (modal)       acc_i = -D1 v_i - W1SQ a_i + GRAV + GAIN s (f_i + pre_i),
                       pre = (-P0, +P0) single-sided, (0, 0) dual-facing.
--contact linear: the report's model, no contact events (contact_* = 1 where p_i > 0).
--contact unilateral (massless brush that cannot pull): brush i ON or OFF. ON: as linear.
  OFF: f_i is replaced, in the collector and the rail equation alike, by its value at zero
  pressure, f_0 := +P0, f_1 := -P0. ON->OFF when p_i crosses 0 downward, OFF->ON when the
  linear p_i crosses 0 upward. At t = 0 and after each support reset: ON iff p_i > 0.
  Pressure written: p_i while ON, exactly 0 while OFF.
--contact brush-mass (each brush a body yb_i, vb_i of mass MB, no gravity on it):
  spring  s_0 = P0 - K (yc - yb_0) - C (vc - vb_0),  s_1 = P0 + K (yc - yb_1) + C (vc - vb_1)
  penetration d_0 = a_0 s - yb_0, d_1 = yb_1 - a_1 s; rates dd_0 = v_0 s - vb_0, dd_1 = vb_1 - v_1 s
  contact c_i = KC d_i + CC dd_i while ON, 0 while OFF
  MB ab_0 = -s_0 + c_0,  MB ab_1 = s_1 - c_1,  MC acc = s_0 - s_1
  rail forcing GAIN s (-c_0 + P0d) upper, GAIN s (c_1 - P0d) lower; P0d = P0 dual-facing, 0 single.
  ON->OFF when c_i crosses 0 downward, OFF->ON when min(KC d_i, c_i) crosses 0 upward: with
  CC = 0 that is d_i crossing 0 upward; with CC > 0 it also re-closes a contact that the
  damper opened (c_i = 0 at d_i > 0) when c_i turns positive again before d_i has gone
  negative (on d_i alone such a brush sinks into the rail with no force). At t = 0 the
  brushes sit in static contact, yb_0 = (KC y_0c + K yc - P0)/(KC + K),
  yb_1 = (P0 + K yc + KC y_1c)/(KC + K), vb = 0; after a support reset (the brushes carry on)
  ON iff d_i > 0 and c_i > 0. Pressure written: c_i while ON, 0 while OFF.
A contact state changed at a support reset is listed (and counted) as a lift-off or
re-contact at the support's time, after the support row.

Restart guard: solve_ivp locates a contact event to a few ulps of t; the run restarts at the
first t_r >= t_e (t_e, then t_e + 2^n ulp(max(t_e, 1)), n < 23, on the old segment's dense
output) where the function that fired is strictly past zero, so the new segment starts with
its sign already on the new side; with each event's direction that keeps it from firing
again at the restart. The unilateral switch is smooth (at p_i = 0 the linear f_i equals the
substituted one: the rates do not jump). 50 segments in a row ending at their own start stop
the run. A dip that one solver step steps over (seen at rtol 1e-10: a 2 ms lift-off near
t = 9.88 s) is caught on the sample grid afterwards and located by brentq; a dip shorter
than the sample interval can still be missed.

Samples at t = k*sample, k = 0..round(duration/sample), come from the dense output of the
segment containing them; a sample at an event's time belongs to the segment after it.
CSV column span = the span's index (supports passed), pos = position in it, m.

Seen (52.5 mph, dual-facing): brush-mass approaches unilateral as MB -> 0, KC -> oo (2 s runs,
max |yc - yc_unilateral| / range: MB 1e-2 kg, KC 1e6 N/m: 0.24; MB 1e-3, KC 1e7: 0.034), the
main lift-off/re-contact times within ~1 ms at 1e-3/1e7, the pressures within 47 N, only
with contact damping (CC = 200 N*s/m, about critical): each re-contact then has one short
bounce (~0.3 ms), undamped (CC = 0) the brush chatters (868 lift-offs in 2 s at 1e-3/1e7).
Note the spring is preloaded at yb = yc, so in static contact c_i = P0 KC/(KC + K) (262 N at
the default KC, not P0) and the collector sees K and KC in series (20.6 kN/m, not K = 35 kN/m).

    python3 benches/peers/contact_solve_ivp.py [--contact unilateral|brush-mass|linear]
        [--arrangement dual-facing|single-sided] [--speed 52.5] [--duration 10]
        [--sample 1e-4] [--preload N] [--brush-damping N*s/m] [--brush-mass kg]
        [--contact-stiffness 50000] [--contact-damping 0] [--rtol 1e-12] [--atol 1e-14]
        [--csv states.csv] [--events events.csv]
"""
import argparse
import math
import time

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import brentq

from csvout import check_csv_path, write_csv
from table1 import C, D1, DURATION, GAIN, GRAV, K, LBF, MAX_STEPS, MC, MPH, SAG, SPAN, STEP, W1SQ, WAVE, _round

RTOL, ATOL = 1e-12, 1e-14
KC_DEFAULT = 50000.0  # penalty stiffness of the EN 50318 reference model / Bruni et al. 2015
HEADER = ("t,yc,vc,a_upper,v_upper,a_lower,v_lower,pos,span,contact_upper,contact_lower,"
          "pressure_upper,pressure_lower")


class Plant:
    """The equations for one option; `on` is the brushes' contact state (mutated by run)."""

    def __init__(self, a):
        self.kind, self.v, self.p0, self.c = a.contact, a.speed * MPH, a.preload, a.brush_damping
        single = a.arrangement == "single-sided"
        self.pre = (-a.preload, a.preload) if single else (0.0, 0.0)
        self.p0d = 0.0 if single else a.preload
        self.mb, self.kc, self.cc = a.brush_mass, a.contact_stiffness, a.contact_damping
        self.on = [True, True]

    def linear_force(self, y, s):
        yc, vc = y[0], y[1]
        return [K * (yc - y[2 + 2 * i] * s) + self.c * (vc - y[3 + 2 * i] * s) for i in (0, 1)]

    def pressure(self, y, s):
        """Linear pressures p_0, p_1 (unilateral/linear); works on floats and arrays."""
        f0, f1 = self.linear_force(y, s)
        return self.p0 - f0, self.p0 + f1

    def penetration(self, y, s):
        """Brush-mass: (d_0, d_1) and (dd_0, dd_1)."""
        return ((y[2] * s - y[7], y[9] - y[4] * s), (y[3] * s - y[8], y[10] - y[5] * s))

    def contact_force(self, y, s):
        (d0, d1), (r0, r1) = self.penetration(y, s)
        return self.kc * d0 + self.cc * r0, self.kc * d1 + self.cc * r1

    def rhs(self, _t, y):
        y = y.tolist()
        s = math.sin(WAVE * y[6])
        g, on = GAIN * s, self.on
        if self.kind == "brush-mass":
            yc, vc, a0, v0, a1, v1, _pos, yb0, vb0, yb1, vb1 = y
            s0 = self.p0 - K * (yc - yb0) - self.c * (vc - vb0)
            s1 = self.p0 + K * (yc - yb1) + self.c * (vc - vb1)
            c0, c1 = self.contact_force(y, s)
            c0, c1 = (c0 if on[0] else 0.0), (c1 if on[1] else 0.0)
            return [vc, (s0 - s1) / MC,
                    v0, -D1 * v0 - W1SQ * a0 + GRAV + g * (-c0 + self.p0d),
                    v1, -D1 * v1 - W1SQ * a1 + GRAV + g * (c1 - self.p0d),
                    self.v, vb0, (c0 - s0) / self.mb, vb1, (s1 - c1) / self.mb]
        yc, vc, a0, v0, a1, v1, _pos = y
        f0, f1 = self.linear_force(y, s)
        f0, f1 = (f0 if on[0] else self.p0), (f1 if on[1] else -self.p0)
        return [vc, -(f0 + f1) / MC,
                v0, -D1 * v0 - W1SQ * a0 + GRAV + g * (f0 + self.pre[0]),
                v1, -D1 * v1 - W1SQ * a1 + GRAV + g * (f1 + self.pre[1]),
                self.v]

    def watched(self, i, y, on):
        """The function whose zero changes brush i's state from `on`, and its direction."""
        s = np.sin(WAVE * y[6])
        if self.kind == "brush-mass":
            c = self.contact_force(y, s)[i]
            return (c, -1) if on else (np.minimum(self.kc * self.penetration(y, s)[0][i], c), 1)
        return self.pressure(y, s)[i], (-1 if on else 1)

    def decide(self, y):
        """Contact state at t = 0 and after a support reset."""
        if self.kind == "linear":
            return [True, True]
        s = math.sin(WAVE * y[6])
        if self.kind == "brush-mass":
            d, c = self.penetration(y, s)[0], self.contact_force(y, s)
            return [bool(d[i] > 0 and c[i] > 0) for i in (0, 1)]
        return [bool(p > 0) for p in self.pressure(y, s)]

    def initial(self):
        y = [0.0, 0.0, SAG, 0.0, SAG, 0.0, 0.0]
        if self.kind == "brush-mass":
            yc, s, kk = 0.0, 0.0, self.kc + K
            y += [(self.kc * SAG * s + K * yc - self.p0) / kk, 0.0,
                  (self.p0 + K * yc + self.kc * SAG * s) / kk, 0.0]
        return np.array(y)

    def transmitted(self, z, on):
        """Pressure each brush transmits at sampled states z (columns), contact `on` (2 x n)."""
        s = np.sin(WAVE * z[6])
        p = self.contact_force(z, s) if self.kind == "brush-mass" else self.pressure(z, s)
        return np.array(p) if self.kind == "linear" else np.where(on, np.array(p), 0.0)


def run(m, duration, samples, rtol, atol):
    """Integrate event to event; the sampled states, contact states, events and counts."""
    n = 11 if m.kind == "brush-mass" else 7
    z_out, on_out = np.empty((n, len(samples))), np.ones((2, len(samples)), bool)
    y, t, t_from = m.initial(), 0.0, 0.0
    m.on = m.decide(y)
    events, nfev, steps, segments, stuck, nudge_max, caught = [], 0, 0, 0, 0, 0.0, 0

    def make(i):
        ev = lambda _t, yy: m.watched(i, yy, m.on[i])[0]
        ev.terminal = True
        return ev

    def support(_t, yy):
        return yy[6] - SPAN

    support.terminal, support.direction = True, 1
    contact_ev = [make(0), make(1)] if m.kind != "linear" else []
    while True:
        for i, ev in enumerate(contact_ev):
            ev.direction = m.watched(i, y, m.on[i])[1]
        sol = solve_ivp(m.rhs, (t, duration), y, method="DOP853", events=[support] + contact_ev,
                        dense_output=True, rtol=rtol, atol=atol)
        if sol.status < 0:
            raise RuntimeError(f"solve_ivp failed at t = {t:.9f} s: {sol.message}")
        nfev, steps, segments = nfev + sol.nfev, steps + len(sol.t) - 1, segments + 1
        hits = [(tt[0], k, False) for k, tt in enumerate(sol.t_events) if len(tt)]
        hits += straddled(m, sol, t, min(hits)[0] if hits else duration, samples)
        te, k, missed = min(hits) if hits else (duration, None, False)
        caught += missed
        end = te
        if k is not None and k > 0:
            # Restart guard: move on until the fired function is strictly past zero.
            i = k - 1
            g_dir = m.watched(i, sol.sol(te), m.on[i])[1]
            for p in range(24):
                if g_dir * m.watched(i, sol.sol(end), m.on[i])[0] > 0:
                    break
                end = te + math.ulp(max(te, 1.0)) * 2.0 ** p
            else:
                end = te
            nudge_max = max(nudge_max, end - te)
        last = k is None or end >= duration
        inside = (samples >= t_from) & ((samples < te) | last)
        if inside.any():
            z_out[:, inside] = sol.sol(samples[inside])
            on_out[:, inside] = np.array(m.on)[:, None]
        if last:
            break
        stuck = stuck + 1 if end <= t else 0
        if stuck >= 50:
            raise RuntimeError(f"no progress at t = {t!r} s: a grazing contact fires again at each restart")
        y = sol.sol(end).copy()
        if k == 0:
            y[2:6], y[6] = (SAG, 0.0, SAG, 0.0), 0.0
            events.append((end, None, "support"))
            new = m.decide(y)
        else:
            new = list(m.on)
            new[k - 1] = not new[k - 1]
        for i in (0, 1):
            if new[i] != m.on[i]:
                events.append((end, i, "re-contact" if new[i] else "lift-off"))
        m.on, t, t_from = new, end, te
    return z_out, on_out, events, dict(nfev=nfev, steps=steps, segments=segments, nudge=nudge_max, caught=caught)


def straddled(m, sol, t, te, samples):
    """Contact crossings inside (t, te) that one solver step stepped over (a dip of the
    pressure shorter than the step), found on the sample grid and located by brentq."""
    grid = np.concatenate(([t], samples[(samples > t) & (samples < te)]))
    if m.kind == "linear" or len(grid) < 2:
        return []
    z, found = sol.sol(grid), []
    for i in (0, 1):
        g, d = m.watched(i, z, m.on[i])
        hit = np.nonzero((d * g[:-1] < 0) & (d * g[1:] >= 0))[0]
        if hit.size:
            j = hit[0]
            fn = lambda tt: m.watched(i, sol.sol(tt), m.on[i])[0]
            found.append((brentq(fn, grid[j], grid[j + 1], xtol=1e-15, rtol=4 * np.finfo(float).eps), i + 1, True))
    return found


def longest_losses(events, duration):
    longest, since = [0.0, 0.0], [None, None]
    for t, i, kind in events:
        if kind == "lift-off":
            since[i] = t
        elif kind == "re-contact" and since[i] is not None:
            longest[i], since[i] = max(longest[i], t - since[i]), None
    return [max(longest[i], duration - since[i]) if since[i] is not None else longest[i] for i in (0, 1)]


def positive(unit, strict=True):
    """An argparse type: a finite number above 0 (`strict`) or at least 0, in `unit`."""
    def parse(text):
        try:
            x = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number") from None
        if not math.isfinite(x) or x < 0 or (strict and x == 0):
            raise argparse.ArgumentTypeError(f"{text}: want a number {'above' if strict else 'at least'} 0{' ' + unit if unit else ''}")
        return x
    return parse


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--contact", choices=("unilateral", "brush-mass", "linear"), default="unilateral")
    ap.add_argument("--arrangement", choices=("dual-facing", "single-sided"), default="dual-facing")
    ap.add_argument("--speed", type=positive("mph"), default=52.5, help="mph (default 52.5)")
    ap.add_argument("--duration", type=positive("s"), default=DURATION, help="s (default 10)")
    ap.add_argument("--sample", type=positive("s"), default=STEP, help="s (default 1e-4)")
    ap.add_argument("--preload", type=positive("N", strict=False), default=100 * LBF,
                    help="P0, N (default Table 1's 100 lbf)")
    ap.add_argument("--brush-damping", type=positive("N*s/m", strict=False), default=C,
                    help="C, N*s/m (default 0, Table 1)")
    ap.add_argument("--brush-mass", type=positive("kg"), help="MB, kg (brush-mass: required)")
    ap.add_argument("--contact-stiffness", type=positive("N/m"), default=KC_DEFAULT,
                    help="KC, N/m (brush-mass; default 50000)")
    ap.add_argument("--contact-damping", type=positive("N*s/m", strict=False), default=0.0,
                    help="CC, N*s/m (brush-mass; default 0)")
    ap.add_argument("--rtol", type=positive(""), default=RTOL)
    ap.add_argument("--atol", type=positive(""), default=ATOL)
    ap.add_argument("--csv", help="write the sampled states here")
    ap.add_argument("--events", help="write the events (t,brush,kind) here")
    a = ap.parse_args()
    if a.speed > 1000:
        ap.error(f"--speed {a.speed}: at most 1000 mph")
    for name in ("rtol", "atol"):
        if getattr(a, name) >= 1:
            ap.error(f"--{name} {getattr(a, name)}: must be between 0 and 1")
    if a.duration / a.sample > MAX_STEPS:
        ap.error(f"--duration {a.duration} / --sample {a.sample}: more than {MAX_STEPS} samples")
    if a.contact == "brush-mass" and a.brush_mass is None:
        ap.error("--contact brush-mass needs --brush-mass kg (above 0)")
    if a.contact != "brush-mass":
        for flag, x, default in (("brush-mass", a.brush_mass, None), ("contact-stiffness", a.contact_stiffness,
                                 KC_DEFAULT), ("contact-damping", a.contact_damping, 0.0)):
            if x != default:
                ap.error(f"--{flag} applies to --contact brush-mass only (this run is --contact {a.contact})")
    for flag in ("csv", "events"):
        path = getattr(a, flag)
        bad = path and check_csv_path(path)
        if bad:
            ap.error(bad.replace("--csv", f"--{flag}", 1))

    m = Plant(a)
    samples = np.arange(_round(a.duration / a.sample) + 1) * a.sample
    samples = np.minimum(samples[samples <= a.duration * (1 + 1e-12)], a.duration)  # k*sample <= duration
    t0 = time.perf_counter()
    z, on, events, counts = run(m, a.duration, samples, a.rtol, a.atol)
    secs = time.perf_counter() - t0
    p = m.transmitted(z, on)
    lifts = [sum(1 for e in events if e[1] == i and e[2] == "lift-off") for i in (0, 1)]
    spans = sum(1 for e in events if e[2] == "support")
    if a.contact == "linear":
        loss = "; linear: no contact events, samples with p <= 0: upper {:.1%}, lower {:.1%}".format(
            *(np.mean(p[i] <= 0) for i in (0, 1)))
    else:
        loss = "; lift-offs upper {}, lower {}; longest loss upper {:.6f} s, lower {:.6f} s".format(
            *lifts, *longest_losses(events, a.duration))
    print(f"contact_solve_ivp: --contact {a.contact}, {a.arrangement}, {a.speed:g} mph, {a.duration:g} s, "
          f"P0 {a.preload:.4f} N, C {a.brush_damping:g} N*s/m"
          + (f", MB {a.brush_mass:g} kg, KC {a.contact_stiffness:g} N/m, CC {a.contact_damping:g} N*s/m"
             if a.contact == "brush-mass" else "")
          + f"{loss}; pressure on the {len(samples)}-sample grid: upper {p[0].min():.3f} .. {p[0].max():.3f} N, "
          f"lower {p[1].min():.3f} .. {p[1].max():.3f} N; {spans} supports, {counts['segments']} segments, "
          f"{counts['steps']} steps, {counts['nfev']} rhs calls, largest restart nudge {counts['nudge']:.3g} s, "
          f"{counts['caught']} crossings caught on the sample grid that a step had stepped over; "
          f"DOP853 rtol {a.rtol:g} atol {a.atol:g}; {secs:.2f} s to integrate")
    if a.csv:
        span_no = np.zeros(len(samples), int)
        for t, _i, kind in events:
            if kind == "support":
                span_no[samples >= t] += 1
        contact = (p > 0) if m.kind == "linear" else on
        cols = [samples, *z[:7], span_no, *contact.astype(int), *p] + ([*z[7:]] if m.kind == "brush-mass" else [])
        fmt = ["%.17g"] * 8 + ["%d"] * 3 + ["%.17g"] * (len(cols) - 11)
        rows = (",".join(f % c[j] for f, c in zip(fmt, cols)) for j in range(len(samples)))
        write_csv(a.csv, HEADER + (",yb_upper,vb_upper,yb_lower,vb_lower" if m.kind == "brush-mass" else ""),
                  rows)
    if a.events:
        write_csv(a.events, "t,brush,kind",
                  ("%.17g,%s,%s" % (t, "" if i is None else ("upper", "lower")[i], kind) for t, i, kind in events))


if __name__ == "__main__":
    main()
