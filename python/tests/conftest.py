"""Shared by the tests: the command line to compare with (target/release/collector-hil,
or $COLLECTOR_HIL_BIN) and a runner for it."""

import os
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="session")
def cli():
    exe = Path(os.environ.get("COLLECTOR_HIL_BIN", ROOT / "target" / "release" / "collector-hil"))
    if not exe.exists():
        pytest.fail(f"{exe}: build the command line first (cargo build --release)")

    def run(*args, check=True):
        r = subprocess.run([str(exe), *map(str, args)], capture_output=True, text=True)
        if check and r.returncode != 0:
            raise AssertionError(f"collector-hil {' '.join(map(str, args))}: {r.stderr}")
        return r

    return run
