"""`gyroval orbit`: stable JSON keys, ROM and FEM orbits at the issue-10 check points, usage errors."""

import contextlib
import io
import json

import numpy as np
import pytest

from gyroval.validation.cli import main

KEYS = {"p_max", "p_min", "q_max", "q_min", "stable", "multipliers", "residual", "periods_integrated",
        "outcome", "wall_s"}


def _orbit(capsys, *args):
    assert main(["orbit", "--json", "--vac", "1", *args]) == 0
    return json.loads(capsys.readouterr().out)


#: the FEM check point next to the upper fold on the lower branch, 2 elements
NEAR_FOLD = ("--freq-hz", "34681.439", "--start", "rom-lower", "--model", "fem", "--elements", "2")


@pytest.fixture(scope="module")
def fem_near_fold():
    """`gyroval orbit --json` at NEAR_FOLD from the single-mode ROM start, solved once for the
    module: the stable-orbit test and the warm-start test both read it."""
    buf = io.StringIO()
    with contextlib.redirect_stdout(buf):
        assert main(["orbit", "--json", "--vac", "1", *NEAR_FOLD]) == 0
    return json.loads(buf.getvalue())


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
    # ROM multiplier on the middle branch at this point (shooting: 1.00464)
    assert abs(mu[0]) == pytest.approx(1.00464, abs=2e-5)
    assert d["stable"] is False


def test_fem_orbit_json_stable_next_to_fold(capsys, fem_near_fold):
    d = fem_near_fold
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


@pytest.mark.slow
def test_rom_orbit_modes_three_equals_its_transient(capsys):
    """Slow (a long 3-mode ROM transient): the CLI's 3-mode ROM orbit is the orbit a plain
    transient of the same ROM settles on; the single-mode orbit commands stay in the default run."""
    # --modes 3: the 3-mode ROM's orbit, echoed; 34.7 kHz is above the 1 V bistable band (one
    # orbit), so a plain transient of the same ROM must settle on it: extrema to 1e-7 relative
    # (the transient's steady tolerance; measured 5e-9)
    d = _orbit(capsys, "--freq-hz", "34700", "--modes", "3")
    assert d["modes"] == 3 and d["outcome"] == "converged" and d["residual"] <= 1e-8
    assert main(["simulate", "--json", "--vac", "1", "--freq-hz", "34700", "--modes", "3"]) == 0
    sim = json.loads(capsys.readouterr().out)
    assert sim["outcome"] == "steady"
    for k in ("p_max", "q_max", "q_min"):
        assert d[k] == pytest.approx(sim[k], rel=1e-7)
    one = _orbit(capsys, "--freq-hz", "34700")
    # the higher modes move the orbit (measured 4.9e-5 relative in q_max, 500x the transient
    # agreement above): the option is not ignored
    assert abs(d["q_max"] / one["q_max"] - 1) > 1e-5


def test_fem_orbit_warm_start_from_three_modes_is_the_same_orbit(capsys, fem_near_fold):
    # the FEM orbit does not depend on its start: from the 3-mode ROM orbit (all modes on the
    # beam, fem.states) it converges to the one from the single-mode start (the module's
    # fem_near_fold), to the solver's tolerance: residual <= 1e-8 and extrema to EXTREMA_TOL
    # (1e-5) of their spread each (measured 1.7e-8 g, 1e-7 of the spread)
    from gyroval.fem.orbit import EXTREMA_TOL

    three = _orbit(capsys, *NEAR_FOLD, "--modes", "3")
    one = fem_near_fold
    assert one["modes"] == 1 and one["outcome"] == "converged"
    assert three["modes"] == 3 and three["outcome"] == "converged" and three["residual"] <= 1e-8
    keys = ("p_max", "p_min", "q_max", "q_min")
    spread = max(one[k] for k in keys) - min(one[k] for k in keys)
    for k in keys:
        assert abs(three[k] - one[k]) <= 2 * EXTREMA_TOL * spread, k


def test_fem_orbit_cli_finishes_a_stall_at_the_map_noise(capsys):
    # at the drive resonance on 2 elements the modified-Newton map's noise stalled Newton-Krylov
    # at 2.0e-8 (above the 1e-8 tolerance, measured); `gyroval orbit` now uses the same full-Newton
    # finish as the report (fem.orbit.solve_fem_orbit), so the orbit converges to the tolerance
    d = _orbit(capsys, "--freq-hz", "34855", "--model", "fem", "--elements", "2")
    assert d["outcome"] == "converged" and d["residual"] <= 1e-8
