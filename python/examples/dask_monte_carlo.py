#!/usr/bin/env python3
"""A Monte Carlo study over irregularity seeds x speeds on a Dask cluster.

Each job runs some speeds x some seeds of every case (collector_hil.monte_carlo_samples),
the client joins the runs into bands (collector_hil.monte_carlo_bands). A run's numbers
do not depend on which runs share its job (the lane model equals the scalar run bit for
bit; tests/it/monte_carlo_parts.rs), so the CSV equals `collector-hil monte-carlo` with
the same flags byte for byte.

    python3 python/examples/dask_monte_carlo.py --workers 2 --from "100 mph" --to "200 mph" \
        --seeds 4 --duration "1 s" --window "0.5 s" -o mc.csv

With --scheduler ADDRESS it uses a running cluster instead of starting a LocalCluster.
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import collector_hil as ch


def jobs(speeds, seeds, first_seed, speeds_per_job, seeds_per_job):
    """(speeds, seed count, first seed) per job: the grid cut into blocks."""
    for i in range(0, len(speeds), speeds_per_job):
        for s in range(0, seeds, seeds_per_job):
            yield speeds[i:i + speeds_per_job], min(seeds_per_job, seeds - s), first_seed + s


def run_job(cfg, cases, speeds, seeds, seed, kw):
    """One job on a worker: the samples of its speeds and seeds."""
    return ch.monte_carlo_samples(cfg, cases, speeds=speeds, seeds=seeds, seed=seed, **kw)


def study(client, cfg, cases, seeds, seed, kw, speeds_per_job=1, seeds_per_job=None):
    """The whole study on `client`'s cluster: monte_carlo's Table (and its .csv)."""
    grid = {k: kw[k] for k in ("from_", "to", "step", "duration", "window") if k in kw}
    speeds = ch.rail_speeds(monte_carlo=True, **grid)
    seeds_per_job = seeds_per_job or seeds
    futures = [
        client.submit(run_job, cfg, cases, v, n, s, kw, pure=False)
        for v, n, s in jobs(speeds, seeds, seed, speeds_per_job, seeds_per_job)
    ]
    samples = [x for part in client.gather(futures) for x in part]
    # monte_carlo's order: case (as asked), then speed (the grid's), then seed.
    names = cases or ["simple", "continuous"]
    order = {v: i for i, v in enumerate(speeds)}
    samples.sort(key=lambda x: (names.index(x["case"]), order[x["speed"]], x["seed"]))
    return ch.monte_carlo_bands(samples)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("-c", "--config", default="tacrv-1972")
    p.add_argument("--set", action="append", default=[], dest="overrides")
    p.add_argument("--cases", default="simple,continuous")
    p.add_argument("--from", dest="from_", default="5 mph")
    p.add_argument("--to", default="300 mph")
    p.add_argument("--step", default=None)
    p.add_argument("--duration", default="10 s")
    p.add_argument("--window", default="2 s")
    p.add_argument("--seeds", type=int, default=8)
    p.add_argument("--seed", type=int, default=1)
    p.add_argument("--psd", default="fra-6")
    p.add_argument("--behind", type=int)
    p.add_argument("--ahead", type=int)
    p.add_argument("--elements-per-span", type=int)
    p.add_argument("--workers", type=int, default=2, help="LocalCluster worker processes")
    p.add_argument("--threads", type=int, default=1, help="rayon threads per worker")
    p.add_argument("--scheduler", help="address of a running Dask scheduler")
    p.add_argument("--speeds-per-job", type=int, default=1)
    p.add_argument("--seeds-per-job", type=int, default=None)
    p.add_argument("-o", "--output", default="monte-carlo.csv")
    a = p.parse_args(argv)

    from dask.distributed import Client, LocalCluster

    cfg = ch.config(a.config, a.overrides)
    cases = a.cases.split(",")
    kw = dict(from_=a.from_, to=a.to, step=a.step, duration=a.duration, window=a.window, psd=a.psd)
    for k in ("behind", "ahead", "elements_per_span"):
        if getattr(a, k) is not None:
            kw[k] = getattr(a, k)
    if a.scheduler:
        cluster, client = None, Client(a.scheduler)
    else:
        # One process per worker, each with `threads` rayon threads (RAYON_NUM_THREADS is
        # read when a worker's pool starts): the scaling is across processes.
        cluster = LocalCluster(
            n_workers=a.workers, threads_per_worker=1, processes=True, dashboard_address=None,
            env={"RAYON_NUM_THREADS": str(a.threads)},
        )
        client = Client(cluster)
    try:
        started = time.perf_counter()
        t = study(client, cfg, cases, a.seeds, a.seed, kw, a.speeds_per_job, a.seeds_per_job)
        secs = time.perf_counter() - started
    finally:
        client.close()
        if cluster is not None:
            cluster.close()
    tmp = a.output + ".part"
    with open(tmp, "w") as f:
        f.write(t.csv)
    os.replace(tmp, a.output)
    rows = len(t["case"])
    print(f"wrote {a.output}: {rows} rows, {a.workers} workers, {secs:.2f} s", file=sys.stderr)
    return secs


if __name__ == "__main__":
    main()
