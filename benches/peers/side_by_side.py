#!/usr/bin/env python3
"""The default sweep (591 speeds, 5-300 mph, 10 s each at 0.1 ms, first mode) run by
`collector-hil sweep` and by its two peers, side by side and alternating, so all three
see the same state of a noisy machine:

- the Rust sweep on both cores, and on one (RAYON_NUM_THREADS=1);
- sweep_numpy.py: the same RK4 algorithm vectorised over all 591 speeds (one core);
- sweep_solve_ivp.py: SciPy's DOP853 per speed, supports as events (one core), on every
  `--every`-th speed only (it takes seconds per speed): its time per speed is set beside
  the Rust sweep's time per speed (its total over 591 speeds).

Each run's wall time is the program's own (its integration, without process start and
file output); CPU time is the process's user + system time (getrusage, start-up and
output included). Prints every run, the medians and the ratios, and how far the peers'
amplitudes are from the Rust sweep's. Run through scripts/bench-sweep, which builds first.
"""
import argparse
import csv
import datetime
import os
import platform
import re
import resource
import statistics
import subprocess
import sys
import tempfile
import time

HERE = os.path.dirname(os.path.abspath(__file__))
GRID = 591


def run(cmd, env=None, pattern=None):
    """Run `cmd`; its own wall time (from `pattern` in its output), and its CPU time."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    p = subprocess.run(cmd, env=env, capture_output=True, text=True)
    outer = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if p.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed ({p.returncode}):\n{p.stdout}\n{p.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    m = re.search(pattern, p.stdout + p.stderr)
    if not m:
        sys.exit(f"{' '.join(cmd)}: no timing line matching {pattern!r} in:\n{p.stdout}\n{p.stderr}")
    return float(m.group(1)), cpu, outer


def column(path, name):
    with open(path) as f:
        return {round(float(r["speed_mph"]), 4): float(r[name]) for r in csv.DictReader(f)}


def worst(ref, other):
    """Largest |other - ref| / |ref| over the speeds both have, and where."""
    rel = [(abs(other[s] - ref[s]) / abs(ref[s]), s) for s in other if s in ref and ref[s] != 0]
    return max(rel) if rel else (float("nan"), float("nan"))


def med(xs):
    return statistics.median(xs)


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--binary", required=True, help="collector-hil release binary")
    ap.add_argument("--runs", type=int, default=3)
    ap.add_argument("--every", type=int, default=50, help="solve_ivp on every n-th speed")
    a = ap.parse_args()
    if a.runs < 1 or a.every < 1:
        sys.exit("--runs and --every want 1 or more")
    import numpy
    import scipy

    cpu = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("model name")), "?")
    mhz = next((l.split(":", 1)[1].strip() for l in open("/proc/cpuinfo") if l.startswith("cpu MHz")), "?")
    print(f"date {datetime.datetime.now(datetime.timezone.utc):%Y-%m-%d %H:%M} UTC, {cpu}, {os.cpu_count()} CPUs, "
          f"{mhz} MHz, Linux {platform.release()}, Python {platform.python_version()}, "
          f"NumPy {numpy.__version__}, SciPy {scipy.__version__}")
    print(f"load average before: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    n_ivp = len(range(0, GRID, a.every))
    print(f"solve_ivp runs {n_ivp} of the {GRID} speeds (every {a.every}th) and is scaled per speed")
    sweep_pat = r" in ([0-9.]+) s wall"
    res = {k: [] for k in ("rust2", "rust1", "numpy", "ivp")}
    with tempfile.TemporaryDirectory() as out:
        one = dict(os.environ, RAYON_NUM_THREADS="1")
        for i in range(a.runs):
            # Alternating: each run takes all four in turn.
            r2 = run([a.binary, "sweep", "-o", f"{out}/rust2"], pattern=sweep_pat)
            r1 = run([a.binary, "sweep", "-o", f"{out}/rust1"], env=one, pattern=sweep_pat)
            npy = run([sys.executable, f"{HERE}/sweep_numpy.py", "--csv", f"{out}/numpy.csv"],
                      pattern=r": ([0-9.]+) s wall")
            ivp = run([sys.executable, f"{HERE}/sweep_solve_ivp.py", "--every", str(a.every),
                       "--csv", f"{out}/ivp.csv"], pattern=r"([0-9.]+) s per speed")
            # solve_ivp: per speed; its CPU time likewise per speed.
            ivp = (ivp[0], ivp[1] / n_ivp, ivp[2])
            for k, v in zip(res, (r2, r1, npy, ivp)):
                res[k].append(v)
            print(f"run {i + 1}: rust 2 threads {r2[0]:.3f} s wall / {r2[1]:.3f} s CPU, "
                  f"1 thread {r1[0]:.3f} / {r1[1]:.3f} s, numpy {npy[0]:.2f} / {npy[1]:.2f} s, "
                  f"solve_ivp {ivp[0]:.3f} / {ivp[1]:.3f} s per speed")
        rust = column(f"{out}/rust2/sweep.csv", "collector_osc_in")
        rust1 = column(f"{out}/rust1/sweep.csv", "collector_osc_in")
        rust_mid = column(f"{out}/rust2/sweep.csv", "rail_upper_midspan_osc_in")
        npy_c = column(f"{out}/numpy.csv", "collector_osc_in")
        ivp_c = column(f"{out}/ivp.csv", "collector_osc_in")
        ivp_m = column(f"{out}/ivp.csv", "rail_upper_midspan_osc_in")
    print(f"load average after: {' '.join(f'{x:.2f}' for x in os.getloadavg())}")
    m = {k: (med([x[0] for x in v]), med([x[1] for x in v])) for k, v in res.items()}
    print(f"medians (wall / CPU): rust 2 threads {m['rust2'][0]:.3f} / {m['rust2'][1]:.3f} s, "
          f"1 thread {m['rust1'][0]:.3f} / {m['rust1'][1]:.3f} s, numpy {m['numpy'][0]:.2f} / {m['numpy'][1]:.2f} s, "
          f"solve_ivp {m['ivp'][0]:.3f} / {m['ivp'][1]:.3f} s per speed "
          f"(x {GRID} = {m['ivp'][0] * GRID:.0f} / {m['ivp'][1] * GRID:.0f} s)")
    for name, (w, c) in (("rust 2 threads", m["rust2"]), ("rust 1 thread", m["rust1"])):
        per = (w / GRID, c / GRID)
        print(f"{name}: {m['numpy'][0] / w:.0f}x the numpy peer (wall), {m['numpy'][1] / c:.0f}x (CPU); "
              f"{m['ivp'][0] / per[0]:.0f}x solve_ivp per speed (wall), {m['ivp'][1] / per[1]:.0f}x (CPU)")
    print("goals: >= 300x numpy, >= 1000x solve_ivp per speed")
    print(f"rust 1 thread vs 2 threads: collector amplitudes {'identical' if rust == rust1 else 'DIFFER'}")
    r, s = worst(rust, npy_c)
    print(f"largest relative difference, collector amplitude, numpy vs rust: {r:.2e} (at {s} mph)")
    r, s = worst(rust, ivp_c)
    print(f"largest relative difference, collector amplitude, solve_ivp vs rust ({len(ivp_c)} speeds): "
          f"{r:.2e} (at {s} mph)")
    r, s = worst(rust_mid, ivp_m)
    print(f"largest relative difference, upper rail midspan amplitude, solve_ivp vs rust: {r:.2e} (at {s} mph)")
    print("(the Rust CSV has 7 significant digits: differences below 5e-7 are its rounding)")


if __name__ == "__main__":
    main()
