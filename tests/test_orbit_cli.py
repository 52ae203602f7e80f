"""`gyroval orbit`: stable JSON keys, ROM and FEM orbits at the issue-10 check points, usage errors."""

import json

import numpy as np
import pytest

from gyroval.validation.cli import main

KEYS = {"p_max", "p_min", "q_max", "q_min", "stable", "multipliers", "residual", "periods_integrated",
        "outcome", "wall_s"}


def _orbit(capsys, *args):
    assert main(["orbit", "--json", "--vac", "1", *args]) == 0
    return json.loads(capsys.readouterr().out)


def _check_multipliers(d):
    mu = np.array([complex(re, im) for re, im in d["multipliers"]])
    assert len(mu) >= 4
    assert np.all(np.diff(np.abs(mu)) <= 1e-12), "largest modulus first"
    return mu


def test_rom_orbit_json_unstable_middle_branch(capsys):
    d = _orbit(capsys, "--freq-hz", "34669.114", "--start", "rom-unstable")
    assert KEYS <= d.keys()
    assert d["outcome"] == "converged" and d["residual"] <= 1e-8
    mu = _check_multipliers(d)
    # issue 10's ROM multiplier on the middle branch at this point (shooting: 1.00464)
    assert abs(mu[0]) == pytest.approx(1.00464, abs=2e-5)
    assert d["stable"] is False


def test_fem_orbit_json_stable_next_to_fold(capsys):
    d = _orbit(capsys, "--freq-hz", "34681.439", "--start", "rom-lower", "--model", "fem", "--elements", "2")
    assert KEYS <= d.keys() and d["elements"] == 2
    assert d["outcome"] == "converged" and d["residual"] <= 1e-8
    mu = _check_multipliers(d)
    assert d["stable"] is True and abs(mu[0]) < 1.0
    rom = _orbit(capsys, "--freq-hz", "34681.439", "--start", "rom-lower")
    # 2 elements against the ROM on the same branch: q amplitude within 3 % (test_fem_period_map)
    assert d["q_max"] == pytest.approx(rom["q_max"], rel=0.03)


def test_orbit_usage_errors(capsys):
    # 34.7 kHz lies above the bistable band: the ROM has a single orbit there
    assert main(["orbit", "--freq-hz", "34700", "--vac", "1", "--start", "rom-unstable"]) == 2
    err = capsys.readouterr().err
    assert "rom-unstable" in err and len(err.strip().splitlines()) == 1
    assert main(["orbit", "--freq-hz", "-1"]) == 2
    assert "--freq-hz" in capsys.readouterr().err
