"""`--modes N` on the ROM commands: N = 1 is today's output plus the echoed count; N is validated."""

import json

import pytest

from gyroval.rom.params import DeviceParams
from gyroval.rom.statics import beam_pullin_voltage_v
from gyroval.validation.cli import main


def _json(capsys, *argv):
    assert main(list(argv) + ["--json"]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.mark.parametrize("command", ["modes", "static"])
def test_modes_one_is_the_default_output(capsys, command):
    default = _json(capsys, command)
    one = _json(capsys, command, "--modes", "1")
    assert default == one and one["modes"] == 1  # identical numbers; keys only added


def test_modes_three_static_pullin_near_the_exact_beam(capsys):
    # pull-in within 1e-5 of the closed-form beam at N = 3 (measured +7.0e-7;
    # Omega = 100 rad/s softens by ~1e-8, inside the tolerance)
    out = _json(capsys, "static", "--modes", "3")
    assert out["modes"] == 3
    assert out["pullin_voltage_v"] == pytest.approx(beam_pullin_voltage_v(DeviceParams(), "sense"), rel=1e-5)
    freqs = _json(capsys, "modes", "--modes", "3")
    assert set(freqs) == set(_json(capsys, "modes")) and freqs["modes"] == 3


def test_simulate_echoes_modes(capsys):
    out = _json(capsys, "simulate", "--freq-hz", "30000", "--modes", "2", "--max-periods", "40")
    assert out["modes"] == 2 and out["outcome"] in ("steady", "not-converged")


@pytest.mark.parametrize("bad", ["0", "9", "-1"])
def test_bad_mode_count_is_a_usage_error(capsys, bad):
    assert main(["static", "--modes", bad]) == 2
    err = capsys.readouterr().err
    assert "--modes" in err and bad in err and "[1, 8]" in err and len(err.strip().splitlines()) == 1
