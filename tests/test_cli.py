"""`gyroval` CLI: stable JSON keys, TOML round trip, one-line errors with exit code 2."""

import json
import subprocess
import sys

import pytest

from rom.params import DeviceParams, load_params
from validation.cli import main


def run(*args):
    """The installed console entry point, as a user runs it."""
    return subprocess.run([sys.executable, "-m", "validation.cli", *args], capture_output=True, text=True)


def test_params_round_trip(tmp_path, capsys):
    assert main(["params", "--vdc", "12"]) == 0
    text = capsys.readouterr().out
    f = tmp_path / "dev.toml"
    f.write_text(text.replace("quality_factor = 200.0", "quality_factor = 150.0"))
    p = load_params(f)
    assert p == DeviceParams(v_dc_v=12.0, quality_factor=150.0)
    assert main(["params", "--params", str(f)]) == 0
    assert capsys.readouterr().out == text.replace("quality_factor = 200.0", "quality_factor = 150.0")


def test_modes_json(capsys):
    assert main(["modes", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert {"sense_hz", "drive_hz"} <= d.keys()
    # softened by V_DC = 10 V (about 1 %) from the mechanical 35.18 kHz
    assert 34_700 < d["sense_hz"] < d["drive_hz"] < 35_000
    assert main(["modes", "--json", "--omega", "0", "--vdc", "0"]) == 0
    d0 = json.loads(capsys.readouterr().out)
    assert d0["sense_hz"] == pytest.approx(d0["sense_mechanical_hz"], rel=1e-12)


def test_static_json(capsys):
    assert main(["static", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["pullin_voltage_v"] == pytest.approx(39.5467, rel=1e-4)  # closed form, see test_statics
    assert 0 < d["sense_deflection_m"] < 2e-6 / 3
    assert main(["static", "--json", "--vdc", "50"]) == 0  # no equilibrium is a result
    d = json.loads(capsys.readouterr().out)
    assert d["has_equilibrium"] is False and d["sense_deflection_m"] is None


def test_simulate_json(capsys):
    assert main(["simulate", "--json", "--vac", "0.1", "--freq-hz", "30000", "--q", "50"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["outcome"] == "steady"
    assert d["q_min"] < d["q_max"] and d["p_min"] < d["p_max"]


@pytest.mark.parametrize("args,fragment", [
    (["modes", "--q", "-1"], "quality_factor = -1.0: out of range"),
    (["static", "--params", "/nonexistent.toml"], "cannot read parameter file"),
    (["simulate", "--freq-hz", "-3"], "--freq-hz = -3.0"),
    (["modes", "--vdc", "60"], "no static equilibrium"),
])
def test_errors_one_line_exit_2(args, fragment):
    r = run(*args)
    assert r.returncode == 2
    assert fragment in r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1


def test_unknown_key_in_file(tmp_path):
    f = tmp_path / "bad.toml"
    f.write_text("[device]\nquality = 3\n")
    r = run("modes", "--params", str(f))
    assert r.returncode == 2 and "did you mean 'quality_factor'" in r.stderr


@pytest.mark.parametrize("args", [["modes", "--foo"], [], ["simulate"], ["modes", "--vdc", "ten"]])
def test_usage_errors_one_line(args):
    r = run(*args)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1 and "error" in r.stderr
