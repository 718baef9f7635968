#!/usr/bin/env python3
"""Scaling of the Dask Monte Carlo from 1 to 2 worker processes (a benchmark, not a test).

Runs examples/dask_monte_carlo.py's study on LocalClusters of 1 and 2 workers (one rayon
thread each), alternating, ROUNDS times each, beside the command line's `monte-carlo`
with RAYON_NUM_THREADS=1 and =2 as the single-machine peer; checks every CSV equals the
command line's; prints wall times (median, min, max) and the 1 -> 2 speed-ups.

    python3 python/examples/bench_dask_scaling.py [--rounds 3] [--seeds 16] ...
"""

import argparse
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import dask_monte_carlo  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def main():
    p = argparse.ArgumentParser()
    p.add_argument("--rounds", type=int, default=3)
    # The workload of BENCHMARKS.md's "1 -> 2 threads" Monte Carlo: 4 speeds x 8 seeds x
    # 2 cases = 64 runs, jobs of one speed (both cases, 16 runs: two full lane groups).
    p.add_argument("--seeds", type=int, default=8)
    p.add_argument("--from", dest="from_", default="30 mph")
    p.add_argument("--to", default="300 mph")
    p.add_argument("--step", default="90 mph")
    p.add_argument("--duration", default="5 s")
    p.add_argument("--window", default="2 s")
    p.add_argument("--bin", default=str(ROOT / "target" / "release" / "collector-hil"))
    a = p.parse_args()
    flags = ["--from", a.from_, "--to", a.to, "--step", a.step, "--duration", a.duration, "--window",
             a.window, "--seeds", str(a.seeds), "--psd", "fra-6"]
    times = {k: [] for k in ("cli 1 thread", "cli 2 threads", "dask 1 worker", "dask 2 workers")}
    with tempfile.TemporaryDirectory() as tmp:
        want = None
        for r in range(a.rounds):
            for threads in (1, 2):
                out = Path(tmp) / f"cli{threads}"
                env = dict(os.environ, RAYON_NUM_THREADS=str(threads))
                t0 = time.perf_counter()
                subprocess.run([a.bin, "monte-carlo", *flags, "-o", str(out)], check=True, env=env,
                               capture_output=True)
                times[f"cli {threads} thread{'s' if threads > 1 else ''}"].append(time.perf_counter() - t0)
                text = (out / "monte-carlo.csv").read_text()
                assert want is None or text == want
                want = text
            for workers in (1, 2):
                out = Path(tmp) / f"dask{workers}.csv"
                secs = dask_monte_carlo.main([*flags, "--workers", str(workers), "-o", str(out)])
                times[f"dask {workers} worker{'s' if workers > 1 else ''}"].append(secs)
                assert out.read_text() == want, "dask result differs from the CLI"
    print(f"# {platform.node()} {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"load {os.getloadavg()}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    print(f"# monte-carlo {' '.join(flags)}; {a.rounds} rounds, alternating")
    for k, v in times.items():
        print(f"{k:16} median {statistics.median(v):7.2f} s  min {min(v):7.2f}  max {max(v):7.2f}  "
              f"({', '.join(f'{x:.2f}' for x in v)})")
    m = {k: statistics.median(v) for k, v in times.items()}
    print(f"speed-up 1 -> 2: cli {m['cli 1 thread'] / m['cli 2 threads']:.2f}x, "
          f"dask {m['dask 1 worker'] / m['dask 2 workers']:.2f}x; "
          f"dask 2 workers / cli 2 threads = {m['dask 2 workers'] / m['cli 2 threads']:.2f}")


if __name__ == "__main__":
    main()
