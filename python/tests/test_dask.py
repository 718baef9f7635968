"""The Dask example on a 2-process LocalCluster equals `collector-hil monte-carlo` byte
for byte (jobs of one speed and part of the seeds each, so lanes differ from the CLI's)."""

import subprocess
import sys
from pathlib import Path

EXAMPLE = Path(__file__).resolve().parents[1] / "examples" / "dask_monte_carlo.py"
FLAGS = ["--from", "100 mph", "--to", "200 mph", "--step", "25 mph", "--duration", "0.4 s", "--window", "0.2 s",
         "--behind", "4", "--ahead", "1", "--elements-per-span", "4", "--seeds", "5", "--seed", "3"]


def test_dask_monte_carlo_equals_the_cli(cli, tmp_path):
    cli("monte-carlo", "-c", "tacrv-1972", *FLAGS, "-o", tmp_path / "cli")
    out = tmp_path / "dask.csv"
    r = subprocess.run(
        [sys.executable, str(EXAMPLE), "-c", "tacrv-1972", *FLAGS, "--workers", "2", "--seeds-per-job", "2",
         "-o", str(out)],
        capture_output=True, text=True, timeout=600,
    )
    assert r.returncode == 0, r.stderr
    want = (tmp_path / "cli" / "monte-carlo.csv").read_text()
    assert out.read_text() == want
    assert len(want.splitlines()) == 1 + 2 * 5


def test_a_worker_killed_mid_study_still_gives_the_cli_result(cli, tmp_path):
    import os
    import signal

    from dask.distributed import Client, LocalCluster, as_completed

    sys.path.insert(0, str(EXAMPLE.parent))
    import dask_monte_carlo as ex

    import collector_hil as ch

    cli("monte-carlo", "-c", "tacrv-1972", *FLAGS, "-o", tmp_path / "cli")
    kw = dict(from_="100 mph", to="200 mph", step="25 mph", duration="0.4 s", window="0.2 s", behind=4, ahead=1,
              elements_per_span=4)
    speeds = ch.rail_speeds(kw["from_"], kw["to"], kw["step"], kw["duration"], kw["window"], monte_carlo=True)
    cfg = ch.config("tacrv-1972")
    cluster = LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                           env={"RAYON_NUM_THREADS": "1"})
    client = Client(cluster)
    try:
        pids = client.run(os.getpid)
        futures = [client.submit(ex.run_job, cfg, None, v, n, s, kw, pure=False)
                   for v, n, s in ex.jobs(speeds, 5, 3, 1, 1)]
        done = as_completed(futures)
        next(done)
        # One worker process dies with jobs still running or queued (25 jobs, 1 done).
        os.kill(next(iter(pids.values())), signal.SIGKILL)
        samples = [x for part in client.gather(futures) for x in part]
    finally:
        client.close()
        cluster.close()
    order = {v: i for i, v in enumerate(speeds)}
    samples.sort(key=lambda x: (["simple", "continuous"].index(x["case"]), order[x["speed"]], x["seed"]))
    assert ch.monte_carlo_bands(samples).csv == (tmp_path / "cli" / "monte-carlo.csv").read_text()
