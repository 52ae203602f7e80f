"""Every `--json` command that runs exudyn prints valid JSON on stdout.

exudyn prints its warnings on stdout (e.g. the ring-down's "implicit second order time
integration detected large amount of memory allocations"); validation.console sends them to
stderr while the command runs. Each command here runs as a user runs it (a subprocess) with
the FEM, and its stdout must parse as one JSON document. `report --json` is checked in
tests/test_report.py (test_report_cli_json_names_its_device).
"""

import json
import subprocess
import sys

import pytest

from gyroval.rom.frequencies import linear_frequencies
from gyroval.rom.params import DeviceParams


def run_json(*args):
    r = subprocess.run([sys.executable, "-m", "gyroval.validation.cli", *args, "--json"], capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return json.loads(r.stdout), r.stderr


def test_fem_modes_ringdown_json_is_clean():
    # Omega = 100 rad/s: the ring-down fit, whose integration makes exudyn print its warning
    d, err = run_json("modes", "--model", "fem", "--elements", "2")
    rom = linear_frequencies(DeviceParams())
    # 2-element mesh error 2.3e-5 (tests/test_report.py) plus the fit: measured 2.1e-5
    assert d["sense_hz"] == pytest.approx(rom["sense_hz"], rel=1e-4)
    assert d["method"].startswith("ring-down")


def test_fem_static_and_simulate_json_are_clean():
    d, _ = run_json("static", "--model", "fem", "--elements", "2")
    # the exact beam's 39.503 V; 2 elements within 0.5 % (tests/test_cli.py uses 4 elements)
    assert d["pullin_voltage_v"] == pytest.approx(39.503, rel=5e-3)
    d, _ = run_json("simulate", "--model", "fem", "--elements", "2", "--freq-hz", "30000", "--max-periods", "3")
    assert d["outcome"] == "not-converged" and d["periods"] == 3


def test_converge_json_is_clean(tmp_path):
    d, _ = run_json("converge", "--elements", "2", "4", "--formulations", "cable", "--out", str(tmp_path))
    # cubic Hermite cable: O(h^4) frequency convergence (tests/test_cli.py: 3.7 .. 4.3 on 2 4 8)
    assert 3.5 < d["rates"]["cable"]["sense_rel_error"] < 4.5
