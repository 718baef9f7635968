#!/usr/bin/env python3
"""Reference speed sweep with SciPy's adaptive integrator, one speed at a time: the
model of `collector-hil sweep` (report fidelity, first mode, Table 1) integrated by
`scipy.integrate.solve_ivp` (DOP853, an 8th-order Runge-Kutta with error control),
with each support crossing found as an event of the integration (the collector's span
position reaching the span) and the rail modes reset to the static sag there, span by
span. It shares no code with the Rust sweep or the NumPy RK4 peer but the parameters.

Outputs as the sweep's: the collector amplitude (half peak-to-peak) and the upper rail's
midspan amplitude over the final window, sampled on the sweep's own step grid (the
dense output of DOP853 evaluated at t = (k + 1) h for every step k in the window).

    python3 benches/peers/sweep_solve_ivp.py [--every 50] [--speeds 52.5,150]
        [--duration 10] [--window 2] [--rtol 1e-10] [--atol 1e-13] [--csv out.csv]

It is slow (seconds per speed), so by default it runs every 50th speed of the default
grid (12 of 591) and prints the time per speed and the projected time for all 591.
"""
import argparse
import math
import time

import numpy as np
from scipy.integrate import solve_ivp

from csvout import check_csv_path, write_csv
from table1 import (C, D1, DURATION, GAIN, GRAV, IN, K, MC, MPH, SAG, SPAN, SPEEDS_MPH, STEP,
                    W1SQ, WAVE, WINDOW, check_grid, sweep_steps)

# The tolerances of the reference: far below the RK4 sweep's own error at 0.1 ms, so
# the difference between the two is the sweep's (BENCHMARKS.md states the bound found).
RTOL, ATOL = 1e-10, 1e-13


def rhs(_t, y, v):
    """Eqs 8 and 18 for one mode, plus the collector's span position (state 6)."""
    yc, vc, a1, v1, a2, v2, pos = y.tolist()
    s = math.sin(WAVE * pos)
    f1 = K * (yc - a1 * s) + C * (vc - v1 * s)
    f2 = K * (yc - a2 * s) + C * (vc - v2 * s)
    return [
        vc,
        -(f1 + f2) / MC,
        v1,
        -D1 * v1 - W1SQ * a1 + GAIN * f1 * s + GRAV,
        v2,
        -D1 * v2 - W1SQ * a2 + GAIN * f2 * s + GRAV,
        v,
    ]


def support(_t, y, _v):
    """Zero where the collector reaches the next support."""
    return y[6] - SPAN


support.terminal = True
support.direction = 1


def run_speed(v, duration, h, window, rtol, atol):
    """Collector and upper-rail midspan amplitudes at speed `v` (m/s), and solver counts."""
    steps, first = sweep_steps(duration, h, window)
    samples = (np.arange(first, steps) + 1) * h
    yc_w = np.empty(len(samples))
    mid_w = np.empty(len(samples))
    # Collector at rest, rails at their static sag (the sweep's t = 0 and every span entry).
    y = np.array([0.0, 0.0, SAG, 0.0, SAG, 0.0, 0.0])
    t, spans, nfev, taken = 0.0, 0, 0, 0
    while t < duration:
        sol = solve_ivp(rhs, (t, duration), y, method="DOP853", args=(v,), events=support,
                        dense_output=True, rtol=rtol, atol=atol)
        if sol.status < 0:
            raise RuntimeError(f"solve_ivp failed at {v / MPH:.2f} mph, t = {t:.6f} s: {sol.message}")
        nfev += sol.nfev
        taken += len(sol.t) - 1
        end = sol.t_events[0][0] if sol.status == 1 else duration
        # Samples in [t, end) belong to this span; one at the support itself to the next
        # (the sweep samples after the reset), the last one (t = duration) to the last span.
        inside = (samples >= t) & ((samples < end) | (sol.status == 0))
        if inside.any():
            z = sol.sol(samples[inside])
            yc_w[inside], mid_w[inside] = z[0], z[2]
        if sol.status == 0:
            break
        y = sol.y_events[0][0].copy()
        y[2:6] = (SAG, 0.0, SAG, 0.0)
        y[6] = 0.0
        t = end
        spans += 1
    half = lambda x: 0.5 * (x.max() - x.min())
    return half(yc_w), half(mid_w), spans, nfev, taken


def speeds_from(args):
    if args.speeds:
        try:
            mph = [float(s) for s in args.speeds.split(",")]
        except ValueError:
            return None, f"--speeds {args.speeds!r}: want mph values separated by commas, e.g. 52.5,150"
        if not all(0 < s <= 1000 for s in mph):
            return None, f"--speeds {args.speeds!r}: every speed must be above 0 and at most 1000 mph"
        return mph, None
    if args.every < 1:
        return None, f"--every {args.every}: want 1 or more"
    return SPEEDS_MPH[:: args.every], None


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--every", type=int, default=50, help="run every n-th speed of the default grid")
    ap.add_argument("--speeds", help="mph, comma-separated (instead of --every)")
    ap.add_argument("--duration", type=float, default=DURATION, help="simulated seconds per speed")
    ap.add_argument("--step", type=float, default=STEP, help="sample grid of the window, s (the sweep's step)")
    ap.add_argument("--window", type=float, default=WINDOW, help="final window, s")
    ap.add_argument("--rtol", type=float, default=RTOL)
    ap.add_argument("--atol", type=float, default=ATOL)
    ap.add_argument("--csv", help="write speed_mph,collector_osc_in,rail_upper_midspan_osc_in,... here")
    a = ap.parse_args()
    bad = check_grid(a.duration, a.step, a.window)
    for name in ("rtol", "atol"):
        x = getattr(a, name)
        if not (math.isfinite(x) and 0 < x < 1):
            bad = bad or f"--{name} {x}: must be between 0 and 1"
    bad = bad or (a.csv and check_csv_path(a.csv))
    if bad:
        ap.error(bad)
    mph, bad = speeds_from(a)
    if bad:
        ap.error(bad)
    rows = []
    t0 = time.perf_counter()
    for s in mph:
        ts = time.perf_counter()
        osc, mid, spans, nfev, taken = run_speed(s * MPH, a.duration, a.step, min(a.window, a.duration),
                                                 a.rtol, a.atol)
        rows.append((s, osc, mid, time.perf_counter() - ts, spans, nfev, taken))
    secs = time.perf_counter() - t0
    per = secs / len(mph)
    print(f"solve_ivp sweep: {len(mph)} speeds x {a.duration} s, DOP853 rtol {a.rtol:g} atol {a.atol:g}, "
          f"events at the supports: {secs:.2f} s wall, {per:.3f} s per speed; "
          f"scaled to the {len(SPEEDS_MPH)} speeds of the default grid: {per * len(SPEEDS_MPH):.0f} s "
          f"({sum(r[5] for r in rows)} rhs calls, {sum(r[6] for r in rows)} steps, {sum(r[4] for r in rows)} spans)")
    if a.csv:
        write_csv(a.csv, "speed_mph,collector_osc_in,rail_upper_midspan_osc_in,seconds,spans,nfev,steps",
                  (f"{s:.4f},{osc / IN:.9e},{mid / IN:.9e},{dt:.4f},{spans},{nfev},{taken}"
                   for s, osc, mid, dt, spans, nfev, taken in rows))


if __name__ == "__main__":
    main()
