"""`gyroval modes-study`: the N-mode ROM's statics and frequencies against the FEM and the closed form."""

import json

import pytest

from gyroval.rom.params import DeviceParams
from gyroval.validation.cli import main
from gyroval.validation.studies.mode_study import ModeStudySettings, run_study


def _pick(rows, quantity, v, n, key):
    return next(r[key] for r in rows if r["quantity"] == quantity and r["v_dc_v"] == v and r["modes"] == n)


@pytest.fixture(scope="module")
def rows():
    return run_study(DeviceParams(), ModeStudySettings(modes=(1, 2, 3), elements=8))


def test_frequency_under_vdc_error_is_truncation(rows):
    # the single-mode ROM's first frequency at 20 V is 2.4e-5 off the FEM (the report's number);
    # with 3 modes it is at the FEM's mesh residual (1.0e-7 at 0 V, 8 elements): measured 1.7e-7
    assert abs(_pick(rows, "sense_hz", 20.0, 1, "err_vs_fem")) > 1e-5
    assert abs(_pick(rows, "sense_hz", 20.0, 3, "err_vs_fem")) < 5e-7
    floor = abs(_pick(rows, "sense_hz", 0.0, 1, "fem_vs_exact"))
    assert floor < 2e-7 and abs(_pick(rows, "sense_hz", 0.0, 3, "err_vs_exact")) < 1e-12  # exact modes


def test_statics_against_fem_and_closed_form(rows):
    # N = 3 within 1e-5 of the closed form (issue target) and within the FEM's own residual
    # against it (pull-in +8.9e-6: bisection rtol 1e-5 and geometric nonlinearity) of the FEM
    for v in (10.0, 20.0, 30.0):
        assert abs(_pick(rows, "sense_com_deflection_m", v, 3, "err_vs_exact")) < 1e-5
        assert abs(_pick(rows, "sense_com_deflection_m", v, 3, "err_vs_fem")) < 1e-5
    assert abs(_pick(rows, "pullin_voltage_v", None, 3, "err_vs_exact")) < 1e-5
    assert abs(_pick(rows, "pullin_voltage_v", None, 3, "err_vs_fem")) < 2e-5
    assert _pick(rows, "pullin_voltage_v", None, 1, "err_vs_fem") > 1e-3  # the report's 0.11 %


def test_cli_rom_only(tmp_path, capsys):
    assert main(["modes-study", "--no-fem", "--modes", "1", "2", "--out", str(tmp_path), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    assert data["modes"] == [1, 2] and {r["modes"] for r in data["rows"]} == {1, 2}
    assert (tmp_path / "mode_study.png").exists() and (tmp_path / "mode_study.csv").exists()
    assert main(["modes-study", "--modes", "0", "--out", str(tmp_path)]) == 2
    assert "--modes" in capsys.readouterr().err
