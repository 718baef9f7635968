"""The package gives the command line's numbers for the same config: simulate, sweep
(its CSV parsed and compared exactly), study, compare-rails, monte-carlo, analyze."""

import csv
import io
import json

import numpy as np
import pytest

import collector_hil as ch

MPH, INCH, G, LBF = 0.44704, 0.0254, 9.80665, 4.4482216152605


def read_csv(text):
    rows = list(csv.reader(io.StringIO(text)))
    return rows[0], rows[1:]


def test_simulate_equals_the_cli(cli, tmp_path):
    out = tmp_path / "run.csv"
    cli("simulate", "-c", "tacrv-1972", "--speed", "150 mph", "--duration", "0.3 s", "-o", out)
    t = ch.simulate("tacrv-1972", speed="150 mph", duration="0.3 s")
    assert t.csv == out.read_text()
    header, rows = read_csv(out.read_text())
    assert list(t) == header
    for j, name in enumerate(header):
        assert t[name].dtype == np.float64
        assert np.array_equal(t[name], np.array([float(r[j]) for r in rows])), name
    assert len(t["time_s"]) == len(rows) > 100


GRID = dict(from_="100 mph", to="160 mph", step="7.5 mph", duration="1 s", window="0.5 s")
GRID_FLAGS = ["--from", "100 mph", "--to", "160 mph", "--step", "7.5 mph", "--duration", "1 s", "--window", "0.5 s"]

# Each CSV column: the Python column it comes from, its unit divisor, and its format.
REPORT_COLUMNS = [
    ("speed_m_per_s", MPH, ".4f"), ("collector_osc_m", INCH, ".6e"), ("collector_dc_m", INCH, ".6e"),
    ("collector_acc_osc_m_per_s2", G, ".6e"), ("rail_upper_midspan_osc_m", INCH, ".6e"),
    ("rail_lower_midspan_osc_m", INCH, ".6e"), ("rail_upper_midspan_dc_m", INCH, ".6e"),
    ("rail_lower_midspan_dc_m", INCH, ".6e"), ("brush_upper_min_n", LBF, ".4f"),
    ("brush_lower_min_n", LBF, ".4f"), ("contact_lost_upper_percent", 1.0, ".3f"),
    ("contact_lost_lower_percent", 1.0, ".3f"), ("contact_lost_either_percent", 1.0, ".3f"),
]


@pytest.mark.parametrize("overrides", [[], ["collector.damping_ratio=0.1"], ["rail_model.kind=window"]])
def test_sweep_equals_the_cli_csv(cli, tmp_path, overrides):
    sets = [x for o in overrides for x in ("--set", o)]
    cli("sweep", "-c", "tacrv-1972", *sets, *GRID_FLAGS, "-o", tmp_path)
    text = (tmp_path / "sweep.csv").read_text()
    t = ch.sweep(ch.config("tacrv-1972", overrides), **GRID)
    assert t.csv == text
    # The CSV parsed, against the full-precision columns rounded as the CSV rounds them.
    header, rows = read_csv(text)
    assert len(rows) == len(t["speed_m_per_s"]) == 9
    for j, (name, unit, fmt) in enumerate(REPORT_COLUMNS):
        csv_values = [float(r[j]) for r in rows]
        ours = [float(format(v / unit, fmt)) for v in t[name]]
        assert ours == csv_values, (header[j], name)
    # And the speeds are the grid's.
    assert np.allclose(t["speed_m_per_s"] / MPH, np.arange(100, 161, 7.5))


def test_sweep_si_csv_equals_the_cli(cli, tmp_path):
    cli("sweep", "-c", "tacrv-1972", *GRID_FLAGS, "--si", "-o", tmp_path)
    assert ch.sweep("tacrv-1972", si=True, **GRID).csv == (tmp_path / "sweep.csv").read_text()


def test_study_equals_the_cli(cli, tmp_path):
    flags = ["--from", "60 mph", "--to", "120 mph", "--step", "20 mph", "--duration", "0.5 s", "--window", "0.25 s"]
    cli("study", "-c", "tacrv-1972", *flags, "--parameter", "span", "-o", tmp_path)
    t = ch.study("tacrv-1972", "span", from_="60 mph", to="120 mph", step="20 mph", duration="0.5 s",
                 window="0.25 s")
    assert t.csv == (tmp_path / "study.csv").read_text()
    assert list(t["value"]) == [10.0, 12.5, 15.0, 20.0] and list(t["parameter"]) == ["span"] * 4


RAIL = dict(from_="100 mph", to="150 mph", step="25 mph", duration="0.4 s", window="0.2 s", behind=4, ahead=1,
            elements_per_span=4)
RAIL_FLAGS = ["--from", "100 mph", "--to", "150 mph", "--step", "25 mph", "--duration", "0.4 s", "--window",
              "0.2 s", "--behind", "4", "--ahead", "1", "--elements-per-span", "4"]


def test_compare_rails_equals_the_cli(cli, tmp_path):
    cli("compare-rails", "-c", "tacrv-1972", *RAIL_FLAGS, "--cases", "report,simple,simple-2c",
        "--spacing", "2 ft", "-o", tmp_path)
    t = ch.compare_rails("tacrv-1972", ["report", "simple", "simple-2c"], spacing="2 ft", **RAIL)
    assert t.csv == (tmp_path / "compare.csv").read_text()
    assert list(t["case"]) == ["report"] * 3 + ["simple"] * 3 + ["simple-2c"] * 3


def test_monte_carlo_equals_the_cli(cli, tmp_path):
    cli("monte-carlo", "-c", "tacrv-1972", *RAIL_FLAGS, "--seeds", "3", "--seed", "5", "-o", tmp_path)
    t = ch.monte_carlo("tacrv-1972", seeds=3, seed=5, **RAIL)
    assert t.csv == (tmp_path / "monte-carlo.csv").read_text()
    assert t["std_n_median"].dtype == np.float64 and (t["seeds"] == 3).all()
    # Parts of the grid, joined, are the whole.
    speeds = ch.rail_speeds(RAIL["from_"], RAIL["to"], RAIL["step"], RAIL["duration"], RAIL["window"],
                            monte_carlo=True)
    grid = {k: v for k, v in RAIL.items()}
    parts = []
    for v in speeds:
        parts += ch.monte_carlo_samples("tacrv-1972", speeds=[v], seeds=3, seed=5, **grid)
    order = {v: i for i, v in enumerate(speeds)}
    parts.sort(key=lambda x: (["simple", "continuous"].index(x["case"]), order[x["speed"]]))
    assert ch.monte_carlo_bands(parts).csv == t.csv


def test_analyze_equals_the_cli_json(cli):
    r = cli("analyze", "-c", "tacrv-1972", "--json", "--max-speed", "250 mph")
    assert ch.analyze("tacrv-1972", max_speed="250 mph") == json.loads(r.stdout)
