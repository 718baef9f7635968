#!/usr/bin/env python3
"""The window model against the long-beam reference (issue 18, docs/continuous-rail.md).

Runs `long_beam.py` at each speed (or reads its CSV with --reference), then the window
model (`collector-hil compare-rails --cases continuous`, Table 1 preset) with the same
duration and statistics window for each window size, and prints the relative
differences of collector half peak-to-peak, lower-rail midspan half peak-to-peak and
lower brush pressure sigma. With --second D both run two collectors D m apart and the
trailing collector's brush sigma is compared too.

    cargo build --release
    python3 benches/peers/converge.py --speeds 100,150,200,250,275,300 \
        --windows 3+4,4+6,6+8,8+12,12+16
"""

import argparse
import csv
import os
import subprocess
import sys
import tempfile

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(os.path.dirname(HERE))


def read_reference(path):
    rows = {}
    with open(path) as fh:
        lines = [l for l in fh if not l.startswith("#")]
    for r in csv.DictReader(lines):
        rows[round(float(r["speed_mph"]), 3)] = r
    return rows


def window_run(binary, speed_mph, duration, window, behind, ahead, second, elements):
    with tempfile.TemporaryDirectory() as out:
        case = "continuous-2c" if second else "continuous"
        cmd = [
            binary,
            "compare-rails",
            "--config",
            os.path.join(ROOT, "hil-config", "tacrv-1972.toml"),
            "--cases",
            case,
            "--from",
            f"{speed_mph} mph",
            "--to",
            f"{speed_mph} mph",
            "--step",
            "1 mph",
            "--duration",
            f"{duration} s",
            "--window",
            f"{window} s",
            "--behind",
            str(behind),
            "--ahead",
            str(ahead),
            "--elements-per-span",
            str(elements),
            "-o",
            out,
        ]
        if second:
            cmd += ["--spacing", f"{second} m"]
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
        with open(os.path.join(out, "compare.csv")) as fh:
            return next(csv.DictReader(fh))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--speeds", default="150,275")
    ap.add_argument("--windows", default="3+4,12+16", help="behind+ahead, comma-separated")
    ap.add_argument("--elements", type=int, default=8, help="window elements per span")
    ap.add_argument("--second", type=float, default=None, help="second collector, m behind")
    ap.add_argument("--reference", default=None, help="long_beam.py CSV (else run it)")
    ap.add_argument("--reference-args", default="", help="extra long_beam.py flags")
    ap.add_argument("--binary", default=os.path.join(ROOT, "target", "release", "collector-hil"))
    a = ap.parse_args()
    if a.reference:
        ref = read_reference(a.reference)
    else:
        path = tempfile.mktemp(suffix=".csv")
        cmd = [sys.executable, os.path.join(HERE, "long_beam.py"), "--speeds", a.speeds, "--csv", path]
        if a.second:
            cmd += ["--second", str(a.second)]
        cmd += a.reference_args.split()
        subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL)
        ref = read_reference(path)
        os.remove(path)
    windows = [tuple(int(x) for x in w.split("+")) for w in a.windows.split(",")]
    print("speed_mph,window,collector_osc_ref_m,collector_rel,rail_midspan_osc_ref_m,rail_rel,lower_std_ref_n,std_rel" + (",trailing_std_ref_n,trailing_rel" if a.second else ""))
    worst = {}
    for v in [float(s) for s in a.speeds.split(",")]:
        r = ref[round(v, 3)]
        for b, f in windows:
            w = window_run(a.binary, v, r["duration_s"], r["window_s"], b, f, a.second, a.elements)
            rel = lambda key_w, key_r: float(w[key_w]) / float(r[key_r]) - 1.0
            cols = [
                (float(r["collector_osc_m"]), rel("collector_osc_m", "collector_osc_m")),
                (float(r["rail_midspan_osc_m"]), rel("rail_midspan_osc_m", "rail_midspan_osc_m")),
                (float(r["lower_std_n"]), rel("lower_std_n", "lower_std_n")),
            ]
            if a.second:
                cols.append((float(r["trailing_lower_std_n"]), rel("trailing_lower_std_n", "trailing_lower_std_n")))
            print(f"{v},{b}+1+{f}," + ",".join(f"{x:.4e},{d * 100:+.2f}%" for x, d in cols), flush=True)
            worst[(b, f)] = max(worst.get((b, f), 0.0), max(abs(d) for _, d in cols))
    for (b, f), d in worst.items():
        print(f"# window {b}+1+{f}: largest |difference| {d * 100:.2f} %")


if __name__ == "__main__":
    main()
