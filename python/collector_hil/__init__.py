"""collector_hil: the 1972 collector-rail model offline, from Python.

The config comes from the same TOML as the command line (a file, a preset name, TOML
text, or a dict shaped like the file); the runs are the command line's, with the same
numbers and the same error messages (raised as :class:`CollectorHilError`). Results are
:class:`Table` objects: dicts of NumPy arrays with the unit in each column's name, and
the CSV text the command line writes in ``.csv``. Every run releases the GIL, and
Ctrl-C raises ``KeyboardInterrupt`` while it runs.
"""

from __future__ import annotations

import json
from typing import Iterable, Mapping, Optional, Sequence, Union

import numpy as np

from . import _native
from ._native import CollectorHilError, Config

__all__ = [
    "CollectorHilError",
    "Config",
    "Table",
    "config",
    "analyze",
    "simulate",
    "sweep",
    "study",
    "compare_rails",
    "monte_carlo",
    "monte_carlo_samples",
    "monte_carlo_bands",
    "rail_speeds",
    "CASES",
]
__version__ = _native.__version__

#: The rail cases of compare_rails and monte_carlo.
CASES = ("report", "simple", "continuous", "simple-2c", "continuous-2c")

ConfigLike = Union[Config, str, "os.PathLike[str]", Mapping]


class Table(dict):
    """Columns as NumPy arrays (unit in the name: ``speed_m_per_s``, ``collector_osc_m``);
    ``csv`` is the command line's CSV text of the same run."""

    csv: str = ""

    def __init__(self, columns: Mapping, csv: str = ""):
        super().__init__(columns)
        self.csv = csv

    def __repr__(self) -> str:
        n = len(next(iter(self.values()))) if self else 0
        return f"Table({n} rows: {', '.join(self)})"


def config(source: ConfigLike = "tacrv-1972", overrides: Sequence[str] = (), *, text: Optional[str] = None) -> Config:
    """A validated config: a Config, a path or preset name, a dict, or ``text=`` TOML."""
    overrides = list(overrides)
    if text is not None:
        return Config.parse(text, str(source) if source != "tacrv-1972" else "<text>", overrides)
    if isinstance(source, Config):
        return source.with_overrides(overrides) if overrides else source
    if isinstance(source, Mapping):
        return Config.from_dict(dict(source), "<dict>", overrides)
    return Config.load(str(source), overrides)


def _with_grid(cfg: Config, grid: Mapping[str, Optional[str]]) -> Config:
    """The config with ``[sweep]`` keys replaced (``from_="5 mph"`` → ``sweep.from``)."""
    sets = [f"sweep.{k.rstrip('_')}={json.dumps(v)}" for k, v in grid.items() if v is not None]
    return cfg.with_overrides(sets) if sets else cfg


def _records(points: list, flatten: bool = True) -> dict:
    """JSON records (the library's structs) as columns; nested dicts joined by '_'."""
    cols: dict = {}
    for p in points:
        flat: dict = {}

        def walk(prefix: str, v):
            if isinstance(v, dict):
                for k, x in v.items():
                    walk(f"{prefix}_{k}" if prefix else k, x)
            elif isinstance(v, list) and v and all(isinstance(x, (dict, list)) for x in v):
                for i, x in zip(("upper", "lower") if len(v) == 2 else range(len(v)), v):
                    walk(f"{prefix}_{i}", x)
            elif isinstance(v, list):
                for i, x in zip(("upper", "lower") if len(v) == 2 else range(len(v)), v):
                    flat[f"{prefix}_{i}"] = x
            else:
                flat[prefix] = v

        walk("", p)
        for k in flat:
            cols.setdefault(k, [])
        for k in cols:
            cols[k].append(flat.get(k))
    out = {}
    for k, v in cols.items():
        if all(isinstance(x, str) for x in v):
            out[k] = np.array(v)
        else:
            # JSON has no NaN: serde writes a non-finite number as null.
            out[k] = np.array([np.nan if x is None else x for x in v], dtype=float)
    return out


_SI_NAMES = {
    "speed": "speed_m_per_s",
    "collector_osc": "collector_osc_m",
    "collector_dc": "collector_dc_m",
    "collector_acc_osc": "collector_acc_osc_m_per_s2",
    "rail_midspan_osc_upper": "rail_upper_midspan_osc_m",
    "rail_midspan_osc_lower": "rail_lower_midspan_osc_m",
    "rail_midspan_dc_upper": "rail_upper_midspan_dc_m",
    "rail_midspan_dc_lower": "rail_lower_midspan_dc_m",
    "brush_min_upper": "brush_upper_min_n",
    "brush_min_lower": "brush_lower_min_n",
    "rail_midspan_osc": "rail_midspan_osc_m",
    "rail_under_max": "rail_under_max_m",
}


def _rename(cols: dict) -> dict:
    return {_SI_NAMES.get(k, k): v for k, v in cols.items()}


def analyze(cfg: ConfigLike = "tacrv-1972", max_speed: str = "300 mph", nominal_speed: str = "300 mph") -> dict:
    """The report's closed-form analysis (as ``analyze --json``)."""
    return json.loads(_native.analyze(config(cfg), max_speed, nominal_speed))


def simulate(cfg: ConfigLike = "tacrv-1972", speed: Optional[str] = None, profile=None, duration: Optional[str] = None) -> Table:
    """One run, the time series as ``simulate`` writes it (its CSV's values, SI units)."""
    cols, csv = _native.simulate(config(cfg), speed, None if profile is None else str(profile), duration)
    return Table(cols, csv)


def sweep(cfg: ConfigLike = "tacrv-1972", *, from_: Optional[str] = None, to: Optional[str] = None,
          step: Optional[str] = None, duration: Optional[str] = None, window: Optional[str] = None,
          si: bool = False) -> Table:
    """A speed sweep over the config's ``[sweep]`` grid (keywords replace its keys, with
    units: ``from_="5 mph"``): full-precision SI columns; ``.csv`` as ``sweep [--si]``."""
    c = _with_grid(config(cfg), dict(from_=from_, to=to, step=step, duration=duration, window=window))
    points, csv = _native.sweep(c, si)
    return Table(_rename(_records(json.loads(points))), csv)


def study(cfg: ConfigLike = "tacrv-1972", parameter: Optional[str] = None, *, from_: Optional[str] = None,
          to: Optional[str] = None, step: Optional[str] = None, duration: Optional[str] = None,
          window: Optional[str] = None) -> Table:
    """The Table 2 parameter study (one parameter, or all four): study.csv's columns."""
    c = _with_grid(config(cfg), dict(from_=from_, to=to, step=step, duration=duration, window=window))
    cols, csv = _native.study(c, parameter)
    return Table(cols, csv)


def rail_speeds(from_: str = "5 mph", to: str = "300 mph", step: Optional[str] = None, duration: str = "10 s",
                window: str = "2 s", monte_carlo: bool = False) -> list:
    """The speed grid of compare_rails / monte_carlo, m/s (default step 2.5 / 10 mph)."""
    return _native.rail_speeds(from_, to, step, duration, window, monte_carlo)


def compare_rails(cfg: ConfigLike = "tacrv-1972", cases: Optional[Iterable[str]] = None, **kw) -> Table:
    """``compare-rails``: every case over the speed grid (keywords as its flags: from_, to,
    step, duration, window, behind, ahead, elements_per_span, joint_every, spacing)."""
    points, csv = _native.compare_rails(config(cfg), None if cases is None else list(cases), **kw)
    return Table(_rename(_records(json.loads(points))), csv)


def _mc_table(points: list, csv: str) -> Table:
    t = _records(points)
    t["speed_m_per_s"] = t.pop("speed")
    return Table(t, csv)


def monte_carlo(cfg: ConfigLike = "tacrv-1972", cases: Optional[Iterable[str]] = None, **kw) -> Table:
    """``monte-carlo``: bands of the contact statistics over ``seeds`` random tracks per
    case and speed (keywords as its flags: seeds, seed, psd, min_wavelength, …)."""
    points, csv = _native.monte_carlo(config(cfg), None if cases is None else list(cases), **kw)
    return _mc_table(json.loads(points), csv)


def monte_carlo_samples(cfg: ConfigLike = "tacrv-1972", cases: Optional[Iterable[str]] = None,
                        speeds: Optional[Sequence[float]] = None, **kw) -> list:
    """The runs of monte_carlo over ``speeds`` (m/s, on the grid) and seeds ``seed`` …
    ``seed + seeds - 1``: one dict per case, speed and seed (a cluster's job)."""
    s, _ = _native.monte_carlo(config(cfg), None if cases is None else list(cases),
                               speeds=None if speeds is None else [float(v) for v in speeds],
                               samples=True, **kw)
    return json.loads(s)


def monte_carlo_bands(samples: Sequence[Mapping]) -> Table:
    """Join samples (ordered by case, then speed; seeds in any order) into monte_carlo's
    table; its ``.csv`` equals the command line's monte-carlo.csv for the same runs."""
    points, csv = _native.monte_carlo_bands([dict(x) for x in samples])
    return _mc_table(json.loads(points), csv)
