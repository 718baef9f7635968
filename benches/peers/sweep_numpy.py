#!/usr/bin/env python3
"""Reference speed sweep in vectorised NumPy: the same model and algorithm as
`collector-hil sweep` (report fidelity, first mode, RK4, exact split at span
boundaries, rail reset on span entry), vectorised over all speeds at once.

It exists to measure the Rust sweep against (BENCHMARKS.md) and to cross-check
its numbers: it prints the collector amplitude table, and with --csv writes it.

    python3 benches/peers/sweep_numpy.py [--duration 10] [--step 1e-4] [--csv out.csv]

The parameters are Table 1's (table1.py, shared with the solve_ivp peer).
"""
import argparse
import time

import numpy as np

from csvout import check_csv_path, write_csv
from table1 import (C, D1, GAIN, GRAV, IN, K, MC, MPH, SAG, SPAN, SPEEDS_MPH, STEP, DURATION,
                    W1SQ, WAVE, WINDOW, check_grid, sweep_steps)


def rhs(yc, vc, a1, v1, a2, v2, s):
    f1 = K * (yc - a1 * s) + C * (vc - v1 * s)
    f2 = K * (yc - a2 * s) + C * (vc - v2 * s)
    acc1 = -D1 * v1 - W1SQ * a1 + GAIN * f1 * s + GRAV
    acc2 = -D1 * v2 - W1SQ * a2 + GAIN * f2 * s + GRAV
    accc = -(f1 + f2) / MC
    return vc, accc, v1, acc1, v2, acc2


def rk4(y, pos, v, h):
    k1 = rhs(*y, np.sin(WAVE * pos))
    sm = np.sin(WAVE * (pos + 0.5 * v * h))
    k2 = rhs(*[a + 0.5 * h * b for a, b in zip(y, k1)], sm)
    k3 = rhs(*[a + 0.5 * h * b for a, b in zip(y, k2)], sm)
    k4 = rhs(*[a + h * b for a, b in zip(y, k3)], np.sin(WAVE * (pos + v * h)))
    return [a + h / 6 * (b1 + 2 * b2 + 2 * b3 + b4) for a, b1, b2, b3, b4 in zip(y, k1, k2, k3, k4)]


def sweep(speeds, duration, h, window):
    n = len(speeds)
    v = speeds.copy()
    y = [np.zeros(n), np.zeros(n), np.full(n, SAG), np.zeros(n), np.full(n, SAG), np.zeros(n)]
    pos = np.zeros(n)
    steps, first = sweep_steps(duration, h, window)
    lo, hi = np.full(n, np.inf), np.full(n, -np.inf)
    for k in range(steps):
        end = pos + v * h
        cross = end >= SPAN
        h1 = np.where(cross, (SPAN - pos) / v, h)
        y = rk4(y, pos, v, h1)
        pos = np.where(cross, 0.0, end)
        if cross.any():
            idx = np.nonzero(cross)[0]
            for j in (2, 3, 4, 5):
                y[j][idx] = SAG if j in (2, 4) else 0.0
            h2 = h - h1[idx]
            sub = rk4([a[idx] for a in y], pos[idx], v[idx], h2)
            for j in range(6):
                y[j][idx] = sub[j]
            pos[idx] = v[idx] * h2
        if k >= first:
            lo = np.minimum(lo, y[0])
            hi = np.maximum(hi, y[0])
    return 0.5 * (hi - lo)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--duration", type=float, default=DURATION, help="simulated seconds per speed")
    ap.add_argument("--step", type=float, default=STEP, help="RK4 step, s")
    ap.add_argument("--window", type=float, default=WINDOW, help="final window, s")
    ap.add_argument("--csv", help="write speed_mph,collector_osc_in here")
    a = ap.parse_args()
    bad = check_grid(a.duration, a.step, a.window)
    bad = bad or (a.csv and check_csv_path(a.csv))
    if bad:
        ap.error(bad)
    speeds = np.array(SPEEDS_MPH) * MPH
    t0 = time.perf_counter()
    osc = sweep(speeds, a.duration, a.step, min(a.window, a.duration))
    secs = time.perf_counter() - t0
    steps = len(speeds) * round(a.duration / a.step)
    print(f"numpy sweep: {len(speeds)} speeds x {a.duration} s at h = {a.step} s: "
          f"{secs:.2f} s wall, {steps / secs:.3e} steps/s")
    if a.csv:
        write_csv(a.csv, "speed_mph,collector_osc_in",
                  (f"{s:.4f},{o:.6e}" for s, o in zip(speeds / MPH, osc / IN)))


if __name__ == "__main__":
    main()
