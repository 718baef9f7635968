#!/usr/bin/env python3
"""Long-beam reference for the window model (issue 18, docs/continuous-rail.md).

An independent model of the Table 1 collector on continuous (welded) rail: one long
Bernoulli-Euler beam of SPANS spans over rigid supports, clamped at both ends, ELEMENTS
Hermite cubic elements per span, **no moving window**: the collector rides over the
beam from support START on. It shares nothing with `crates/model/src/rail/` but the physics of
the report (eq 8 for the collector, eq 17 for the brushes, modal rail equations with a
damping ratio per mode):

- element stiffness and consistent mass in physical units (EI from omega_11 =
  (pi/l)^2 sqrt(EI/rho a)); supports are w = 0, the two beam ends also theta = 0;
- the generalised eigenproblem K phi = w^2 M phi (SciPy, dense, modes below a cut in
  a band gap: --bands pass bands of the periodic beam), mass-normalised, each mode with
  the rail damping ratio;
- the beam starts at its static state under its own weight (the kept modes' part of
  K u = f, as the window does), the collector at rest at its static position;
- RK4 at the plant step (0.1 ms), each step split where a collector crosses an element
  boundary (where the shape's curvature jumps), not only at supports.

Output per speed (CSV on stdout or --csv): the statistics the window model's
`compare-rails` reports, over the last `window` s of a run of `duration` s
(duration = TRAVEL spans at that speed, window = half of it, both rounded to the step):
collector half peak-to-peak, lower-rail midspan half peak-to-peak (midspan of the span
holding the first collector), lower brush pressure sigma of the first collector and,
with --second, of the trailing one.

    python3 benches/peers/long_beam.py --speeds 150,275 [--spans 72 --elements 12 \
        --start 20 --travel 30 --bands 6 --second 9.525]

The defaults are the measured converged reference (docs/continuous-rail.md): 48 spans
starting 10 in (8 spans ahead at the end of a run) put the beam's own ends close enough
to move the rail midspan oscillation by 7 % at 100 mph; 72 and 84 spans agree to 0.2 %.
"""

import argparse
import math
import sys
import time

import numpy as np
import scipy.linalg

# Table 1 of the report (hil-config/tacrv-1972.toml), converted to SI.
LBF = 4.4482216152605
INCH = 0.0254
MPH = 0.44704
G = 9.80665
COLLECTOR_MASS = 0.259 * LBF / INCH  # W_c = 100 lb, kg
SPRING = 200.0 * LBF / INCH  # K1 = K2, N/m
BRUSH_DAMPING = 0.0  # xi_c = 0
WEIGHT_FRACTION = 0.0  # alpha
PRELOAD = 100.0 * LBF  # dual-facing: no net force on the rails
SPAN = 150.0 * INCH
OMEGA11 = 100.0  # rad/s
RHO_A = 0.0053 * LBF / INCH**2  # kg/m
XI_RAIL = 0.02
DT = 1e-4  # the preset's integrator step (one substep)


def assemble(spans, e_per):
    """Free-DOF stiffness, mass and gravity load of the clamped long beam."""
    ei = OMEGA11**2 * RHO_A * SPAN**4 / math.pi**4
    h = SPAN / e_per
    n_el = spans * e_per
    nodes = n_el + 1
    ke = ei / h**3 * np.array(
        [
            [12, 6 * h, -12, 6 * h],
            [6 * h, 4 * h * h, -6 * h, 2 * h * h],
            [-12, -6 * h, 12, -6 * h],
            [6 * h, 2 * h * h, -6 * h, 4 * h * h],
        ]
    )
    me = RHO_A * h / 420.0 * np.array(
        [
            [156, 22 * h, 54, -13 * h],
            [22 * h, 4 * h * h, 13 * h, -3 * h * h],
            [54, 13 * h, 156, -22 * h],
            [-13 * h, -3 * h * h, -22 * h, 4 * h * h],
        ]
    )
    fe = RHO_A * G * np.array([h / 2, h * h / 12, h / 2, -h * h / 12])
    # Global DOFs (w_j, theta_j); constrained: w at supports, theta at the two ends.
    fixed = np.zeros(2 * nodes, dtype=bool)
    fixed[0 : 2 * nodes : 2 * e_per] = True
    fixed[1] = fixed[2 * nodes - 1] = True
    free = np.flatnonzero(~fixed)
    index = -np.ones(2 * nodes, dtype=int)
    index[free] = np.arange(free.size)
    n = free.size
    k = np.zeros((n, n))
    m = np.zeros((n, n))
    f = np.zeros(n)
    for e in range(n_el):
        g = index[2 * e : 2 * e + 4]
        ok = g >= 0
        gi = g[ok]
        k[np.ix_(gi, gi)] += ke[np.ix_(ok, ok)]
        m[np.ix_(gi, gi)] += me[np.ix_(ok, ok)]
        f[gi] += fe[ok]
    return k, m, f, index, h


class LongBeam:
    def __init__(self, spans, e_per, bands):
        t0 = time.perf_counter()
        k, m, f, index, h = assemble(spans, e_per)
        # Pass band b of the periodic beam lies in [b^2, (b + 1/2)^2] omega_11: cut in
        # the gap after band `bands`.
        cut = 0.5 * ((bands + 0.5) ** 2 + (bands + 1) ** 2) * OMEGA11
        w2, phi = scipy.linalg.eigh(k, m, subset_by_value=(0.0, cut * cut))
        self.omega = np.sqrt(w2)
        self.modes = self.omega.size
        # Element tables: mode values at (w_a, theta_a, w_b, theta_b), theta times h so
        # the Hermite functions are the plain polynomials.
        n_el = spans * e_per
        full = np.zeros((2 * (n_el + 1), self.modes))
        full[index >= 0] = phi[index[index >= 0]]
        tab = np.empty((n_el, 4, self.modes))
        for e in range(n_el):
            tab[e] = full[2 * e : 2 * e + 4]
            tab[e, 1] *= h
            tab[e, 3] *= h
        self.table = tab
        self.node_w = full[0::2]
        self.gravity = phi.T @ f
        self.rest = self.gravity / w2
        self.damp = 2.0 * XI_RAIL * self.omega
        self.w2 = w2
        self.h = h
        self.e_per = e_per
        self.spans = spans
        self.setup_s = time.perf_counter() - t0

    def shape(self, e, xi):
        x2 = xi * xi
        x3 = x2 * xi
        n = np.array([1 - 3 * x2 + 2 * x3, xi - 2 * x2 + x3, 3 * x2 - 2 * x3, x3 - x2])
        return n @ self.table[e]

    def run(self, speed, start, travel, second, trace=None):
        """One constant-speed run; returns the statistics row (and writes a trace CSV)."""
        l = SPAN
        steps = int(round(travel * l / speed / DT))
        first = steps - int(round(0.5 * steps))
        c = 2 if second else 1
        # Collector positions as (element, position in it).
        x0 = [start * l, start * l - (second or 0.0)]
        el = [int(math.floor(x / self.h + 1e-12)) for x in x0[:c]]
        pos = [min(max(x0[i] - el[i] * self.h, 0.0), self.h) for i in range(c)]
        last = self.spans * self.e_per - 1
        y_eq = WEIGHT_FRACTION * COLLECTOR_MASS * G / (2 * SPRING)
        yc = np.full(c, y_eq)
        vc = np.zeros(c)
        q = np.tile(self.rest, (2, 1))
        qd = np.zeros((2, self.modes))

        def rates(yc, vc, q, qd, dx):
            qdd = self.gravity - self.damp * qd - self.w2 * q
            acc = np.empty(c)
            forces = np.empty((2, c))
            for j in range(c):
                xi = (pos[j] + dx) / self.h
                phi = self.shape(el[j], xi)
                yu = q @ phi
                vu = qd @ phi
                fr = SPRING * (yc[j] - yu) + BRUSH_DAMPING * (vc[j] - vu)
                forces[:, j] = fr
                qdd += np.outer(fr, phi)
                acc[j] = WEIGHT_FRACTION * G - fr.sum() / COLLECTOR_MASS
            return vc, acc, qd, qdd, forces

        out_y = np.empty(steps)
        out_mid = np.empty(steps)
        out_f = np.empty((steps, c))
        for s in range(steps):
            left = DT
            while left > 0.0:
                tau = left
                for j in range(c):
                    tau = min(tau, (self.h - pos[j]) / speed)
                a1, b1, c1, d1, _ = rates(yc, vc, q, qd, 0.0)
                hh = 0.5 * tau
                a2, b2, c2, d2, _ = rates(yc + hh * a1, vc + hh * b1, q + hh * c1, qd + hh * d1, speed * hh)
                a3, b3, c3, d3, _ = rates(yc + hh * a2, vc + hh * b2, q + hh * c2, qd + hh * d2, speed * hh)
                a4, b4, c4, d4, _ = rates(yc + tau * a3, vc + tau * b3, q + tau * c3, qd + tau * d3, speed * tau)
                sixth = tau / 6.0
                yc = yc + sixth * (a1 + 2 * (a2 + a3) + a4)
                vc = vc + sixth * (b1 + 2 * (b2 + b3) + b4)
                q = q + sixth * (c1 + 2 * (c2 + c3) + c4)
                qd = qd + sixth * (d1 + 2 * (d2 + d3) + d4)
                for j in range(c):
                    if pos[j] + speed * tau >= self.h * (1 - 1e-12):
                        el[j] += 1
                        pos[j] = 0.0
                        if el[j] > last:
                            raise SystemExit("collector ran off the beam: fewer --travel or more --spans")
                    else:
                        pos[j] += speed * tau
                left -= tau
                if left < 1e-15:
                    left = 0.0
            span = el[0] // self.e_per
            out_y[s] = yc[0]
            out_mid[s] = self.node_w[span * self.e_per + self.e_per // 2] @ q[1]
            out_f[s] = rates(yc, vc, q, qd, 0.0)[4][1]
        if trace:
            with open(trace, "w") as fh:
                fh.write("time_s,collector_disp_m,rail_lower_midspan_m,lower_force_n\n")
                for s in range(steps):
                    fh.write(f"{(s + 1) * DT:.4f},{out_y[s]:.9e},{out_mid[s]:.9e},{out_f[s, 0]:.6e}\n")
        half = lambda a: 0.5 * (a[first:].max() - a[first:].min())
        row = {
            "speed_mph": speed / MPH,
            "duration_s": steps * DT,
            "window_s": (steps - first) * DT,
            "collector_osc_m": half(out_y),
            "rail_midspan_osc_m": half(out_mid),
            "lower_std_n": float(np.std(out_f[first:, 0])),
            "trailing_lower_std_n": float(np.std(out_f[first:, 1])) if c == 2 else float("nan"),
        }
        return row


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--speeds", default="150,275", help="mph, comma-separated")
    ap.add_argument("--spans", type=int, default=72)
    ap.add_argument("--elements", type=int, default=12, help="per span (even)")
    ap.add_argument("--start", type=int, default=20, help="support the collector starts on")
    ap.add_argument("--travel", type=float, default=30.0, help="spans travelled per run")
    ap.add_argument("--bands", type=int, default=6, help="pass bands of modes kept")
    ap.add_argument("--second", type=float, default=None, help="second collector, m behind")
    ap.add_argument("--csv", default=None)
    ap.add_argument("--trace", default=None, help="time series CSV of the last speed")
    a = ap.parse_args()
    if a.elements % 2:
        raise SystemExit("--elements must be even (midspan on a node)")
    if a.start * SPAN < (a.second or 0.0):
        raise SystemExit("--start: the second collector must start on the beam")
    beam = LongBeam(a.spans, a.elements, a.bands)
    cols = [
        "speed_mph",
        "duration_s",
        "window_s",
        "collector_osc_m",
        "rail_midspan_osc_m",
        "lower_std_n",
        "trailing_lower_std_n",
    ]
    lines = [
        f"# long_beam.py --spans {a.spans} --elements {a.elements} --start {a.start} "
        f"--travel {a.travel} --bands {a.bands} --second {a.second}: {beam.modes} modes, "
        f"setup {beam.setup_s:.1f} s",
        ",".join(cols),
    ]
    for v in [float(s) for s in a.speeds.split(",")]:
        t0 = time.perf_counter()
        r = beam.run(v * MPH, a.start, a.travel, a.second, a.trace)
        lines.append(",".join(f"{r[k]:.6e}" if k.endswith(("_m", "_n")) else f"{r[k]:.4f}" for k in cols))
        print(f"{v} mph: {time.perf_counter() - t0:.1f} s", file=sys.stderr)
    text = "\n".join(lines) + "\n"
    if a.csv:
        with open(a.csv + ".tmp", "w") as fh:
            fh.write(text)
        import os

        os.replace(a.csv + ".tmp", a.csv)
    sys.stdout.write(text)


if __name__ == "__main__":
    main()
