#!/usr/bin/env python3
"""The FMU's doStep cost beside `simulate` for the same work (BENCHMARKS.md "FMU").

  bench_fmu.py COLLECTOR_HIL FMU SECONDS ROUNDS -- SIMULATE_ARGS...

Per round, alternating: `collector-hil simulate SIMULATE_ARGS` (its CPU time, CSV to a
temporary), the FMU over SECONDS in one doStep, and the FMU in one doStep per tick from
Python (fmpy). CPU seconds (user + system), medians and ratios to `simulate`.
"""
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time

from fmpy import extract, read_model_description
from fmpy.fmi3 import FMU3Slave


def child_cpu():
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


def own_cpu():
    r = resource.getrusage(resource.RUSAGE_SELF)
    return r.ru_utime + r.ru_stime


def fmu_run(md, unzipdir, seconds, per_tick):
    dt = float(md.defaultExperiment.stepSize)
    vr = {v.name: v.valueReference for v in md.modelVariables}
    fmu = FMU3Slave(guid=md.guid, unzipDirectory=unzipdir,
                    modelIdentifier=md.coSimulation.modelIdentifier, instanceName="bench")
    fmu.instantiate()
    fmu.setFloat64([vr["speed"]], [23.4696])
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    ticks = round(seconds / dt)
    c0 = own_cpu()
    if per_tick:
        for k in range(ticks):
            fmu.doStep(currentCommunicationPoint=k * dt, communicationStepSize=dt)
    else:
        fmu.doStep(currentCommunicationPoint=0.0, communicationStepSize=ticks * dt)
    c = own_cpu() - c0
    fmu.terminate()
    fmu.freeInstance()
    return c


def main(argv):
    exe, fmu, seconds, rounds, sep, *sim = argv
    assert sep == "--"
    seconds, rounds = float(seconds), int(rounds)
    md = read_model_description(fmu)
    unzipdir = extract(fmu)
    out = {"simulate": [], "fmu one doStep": [], "fmu doStep per tick (fmpy)": []}
    with tempfile.TemporaryDirectory() as d:
        for _ in range(rounds):
            c0 = child_cpu()
            subprocess.run([exe, "simulate", *sim, "--duration", f"{seconds} s",
                            "-o", os.path.join(d, "s.csv")], check=True,
                           stdout=subprocess.DEVNULL)
            out["simulate"].append(child_cpu() - c0)
            out["fmu one doStep"].append(fmu_run(md, unzipdir, seconds, False))
            out["fmu doStep per tick (fmpy)"].append(fmu_run(md, unzipdir, seconds, True))
    base = statistics.median(out["simulate"])
    print(f"load average {os.getloadavg()}, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}")
    for name, xs in out.items():
        m = statistics.median(xs)
        print(f"{name:28s} median {m:.3f} s CPU (min {min(xs):.3f}, max {max(xs):.3f}), "
              f"{m / base:.2f} x simulate")


if __name__ == "__main__":
    main(sys.argv[1:])
