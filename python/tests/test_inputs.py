"""Bad input raises CollectorHilError with the command line's message; the GIL is
released during runs, Ctrl-C stops a long one, threads may call concurrently."""

import json
import math
import tomllib
from pathlib import Path
import signal
import threading
import _thread

import pytest

import collector_hil as ch


def cli_error(cli, path, *args):
    r = cli("analyze", "-c", path, *args, check=False)
    assert r.returncode != 0
    return r.stderr.strip()


@pytest.mark.parametrize("text", [
    '[collector]\nno_such_key = 1\n',
    '[collector]\ndamping_ratio = "a lot"\n',
    '[rails]\nspan = "12 furlongs"\n',
    '[collector]\ndamping_ratio = nan\n',
    '[collector]\nweight = "-100 lbf"\n',
])
def test_bad_config_text_raises_the_cli_message(cli, tmp_path, text):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    msg = cli_error(cli, path)
    with pytest.raises(ch.CollectorHilError) as e:
        ch.config(path)
    assert str(e.value) in msg, (str(e.value), msg)
    with pytest.raises(ch.CollectorHilError) as e2:
        ch.config(str(path), text=text)
    assert str(e2.value) == str(e.value)


PRESET = Path(__file__).resolve().parents[2] / "hil-config" / "tacrv-1972.toml"


def preset_dict(**sections):
    d = tomllib.loads(PRESET.read_text())
    for sec, kv in sections.items():
        d[sec].update(kv)
    return d


def resolved(cfg):
    r = json.loads(cfg.resolved_json())
    r.pop("source")
    return r


def test_dict_config_is_read_as_the_toml_file():
    assert resolved(ch.config(preset_dict())) == resolved(ch.config(PRESET))
    a = ch.config(preset_dict(collector={"damping_ratio": 0.1}))
    assert resolved(a) == resolved(ch.config(PRESET, ["collector.damping_ratio=0.1"]))
    assert ch.sweep(a, from_="100 mph", to="120 mph", step="10 mph", duration="0.5 s", window="0.25 s").csv == \
        ch.sweep(ch.config(PRESET, ["collector.damping_ratio=0.1"]), from_="100 mph", to="120 mph", step="10 mph",
                 duration="0.5 s", window="0.25 s").csv


@pytest.mark.parametrize("change, words", [
    ({"no_such_key": 1}, ["no_such_key"]),
    ({"damping_ratio": "high"}, ["damping_ratio"]),
    ({"damping_ratio": math.nan}, ["damping_ratio"]),
    ({"damping_ratio": object()}, ["collector.damping_ratio", "not a TOML value"]),
    ({3: 1}, ["keys must be strings"]),
    ({"spring_rate": 200}, ["spring_rate"]),
    ({"spring_rate": "1e400 lbf/in"}, ["spring_rate"]),
])
def test_bad_dict_config_names_the_key(change, words):
    with pytest.raises(ch.CollectorHilError) as e:
        ch.config(preset_dict(collector=change))
    for w in words:
        assert w in str(e.value), str(e.value)


def test_bad_run_arguments_raise_the_cli_message():
    with pytest.raises(ch.CollectorHilError, match="--step: gives"):
        ch.rail_speeds(step="0.0001 mph")
    with pytest.raises(ch.CollectorHilError, match="case `nope`"):
        ch.compare_rails("tacrv-1972", ["nope"])
    with pytest.raises(ch.CollectorHilError, match="--seeds 0"):
        ch.monte_carlo("tacrv-1972", seeds=0)
    with pytest.raises(ch.CollectorHilError, match="psd"):
        ch.monte_carlo("tacrv-1972", psd="fra-9")
    with pytest.raises(ch.CollectorHilError, match="sweep"):
        ch.sweep("tacrv-1972", step="0.000001 mph")
    with pytest.raises(ch.CollectorHilError, match="speeds: .* is not on the grid"):
        ch.monte_carlo_samples("tacrv-1972", speeds=[1.2345])
    with pytest.raises(ch.CollectorHilError, match="parameter `x`"):
        ch.study("tacrv-1972", "x")


LONG = dict(from_="10 mph", to="300 mph", step="0.2 mph", duration="40 s", window="1 s")


def test_the_gil_is_released_during_a_run():
    # If the run held the GIL, this thread could not count while it ran.
    done = threading.Event()
    counted = [0]

    def count():
        while not done.is_set():
            counted[0] += 1

    t = threading.Thread(target=count)
    t.start()
    try:
        ch.sweep("tacrv-1972", from_="100 mph", to="200 mph", step="5 mph", duration="2 s", window="1 s")
    finally:
        done.set()
        t.join()
    assert counted[0] > 1000


def test_ctrl_c_interrupts_a_long_sweep():
    # interrupt_main is what Ctrl-C does: the SIGINT handler's flag, checked while waiting.
    # A process started in the background (CI, `cmd &`) inherits SIGINT ignored, and then
    # Python installs no handler and interrupt_main does nothing: install it here.
    previous = signal.signal(signal.SIGINT, signal.default_int_handler)
    # Early (20 ms) into a run of seconds: the interrupt comes while the caller waits.
    timer = threading.Timer(0.02, _thread.interrupt_main)
    try:
        timer.start()
        with pytest.raises(KeyboardInterrupt):
            ch.sweep("tacrv-1972", **LONG)
    finally:
        timer.cancel()
        signal.signal(signal.SIGINT, previous)


def test_threads_may_run_concurrently_and_agree():
    grid = dict(from_="100 mph", to="140 mph", step="10 mph", duration="0.5 s", window="0.25 s")
    want = ch.sweep("tacrv-1972", **grid).csv
    got = [None] * 4

    def run(i):
        got[i] = ch.sweep("tacrv-1972", **grid).csv

    ts = [threading.Thread(target=run, args=(i,)) for i in range(4)]
    for t in ts:
        t.start()
    for t in ts:
        t.join()
    assert got == [want] * 4


def test_config_pickles_as_its_text_and_overrides():
    import pickle
    c = ch.config("tacrv-1972", ["collector.damping_ratio=0.1"])
    d = pickle.loads(pickle.dumps(c))
    assert d.resolved_json() == c.resolved_json() and d.overrides == c.overrides
