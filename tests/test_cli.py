"""`gyroval` CLI: stable JSON keys, TOML round trip, one-line errors with exit code 2."""

import json
import subprocess
import sys

import pytest

from gyroval.rom.params import DeviceParams, load_params
from gyroval.validation.cli import main


def run(*args):
    """The installed console entry point, as a user runs it."""
    return subprocess.run([sys.executable, "-m", "gyroval.validation.cli", *args], capture_output=True, text=True)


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
    (["report", "--sweep", "--sweep-step-hz", "2", "--sweep-refine-hz", "4"], "sweep_refine_hz = 4.0: must be <="),
    (["report", "--sweep", "--sweep-vac", "0.5"], "sweep_vac = 0.5: must be one of vacs"),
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


def test_fem_modes_static_simulate_json(capsys):
    assert main(["modes", "--model", "fem", "--omega", "0", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    # FEM about the 10 V static state vs the ROM's uncoupled frequency: agree to ~1e-6 (docs/fem-model.md)
    from gyroval.rom.frequencies import linear_frequencies
    rom = linear_frequencies(DeviceParams(omega_rad_s=0.0))
    assert d["sense_hz"] == pytest.approx(rom["sense_hz"], rel=1e-5)
    assert d["drive_hz"] == pytest.approx(rom["drive_hz"], rel=1e-5)
    assert main(["static", "--model", "fem", "--json", "--elements", "4"]) == 0
    d = json.loads(capsys.readouterr().out)
    from gyroval.rom.statics import beam_pullin_voltage_v
    # FEM static pull-in within 0.5 % of the exact static value (measured +9e-6)
    assert d["pullin_voltage_v"] == pytest.approx(beam_pullin_voltage_v(DeviceParams()), rel=5e-3)
    assert main(["simulate", "--model", "fem", "--json", "--freq-hz", "30000", "--max-periods", "3"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert {"p_max", "p_min", "q_max", "q_min", "outcome", "wall_s", "steps"} <= d.keys()
    assert d["outcome"] == "not-converged" and d["periods"] == 3
    assert abs(d["steps"] - 3 * d["steps_per_period"]) <= 1  # exudyn may call post-step once more at the end


def test_converge_writes_table_and_figure(tmp_path, capsys):
    assert main(["converge", "--elements", "2", "4", "8", "--formulations", "cable", "--out", str(tmp_path),
                 "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    # cubic Hermite cable: O(h^4) frequency convergence, fitted slope of log error vs log h
    assert 3.7 < d["rates"]["cable"]["sense_rel_error"] < 4.3
    assert (tmp_path / "convergence.csv").exists() and (tmp_path / "convergence.png").exists()


def test_elements_out_of_range():
    r = run("modes", "--model", "fem", "--elements", "0")
    assert r.returncode == 2 and "--elements = 0" in r.stderr


def test_frc_json_schema_and_files(tmp_path, capsys):
    args = ["frc", "--vac", "0.1", "--vac", "1.0", "--freq-min-hz", "34550", "--freq-max-hz", "34760",
            "--out", str(tmp_path), "--json"]
    assert main(args) == 0
    d = json.loads(capsys.readouterr().out)
    assert [c["vac_v"] for c in d["curves"]] == [0.1, 1.0]
    pt = d["curves"][1]["points"][0]
    assert {"freq_hz", "p_max", "p_min", "q_max", "q_min", "stable", "multipliers"} <= pt.keys()
    folds = [sp for sp in d["curves"][1]["special_points"] if sp["type"] == "fold"]
    assert len(folds) == 2 and {"freq_hz", "p_max", "q_max"} <= folds[0].keys()
    assert not [sp for sp in d["curves"][0]["special_points"] if sp["type"] == "fold"]
    for name in ("frc.json", "frc.png", "frc_vac0.1.csv", "frc_vac1.csv"):
        assert (tmp_path / name).stat().st_size > 0
    assert json.loads((tmp_path / "frc.json").read_text())["curves"][1]["points"] == d["curves"][1]["points"]


def test_folds_map(tmp_path, capsys):
    assert main(["folds", "--vac-max", "1.5", "--out", str(tmp_path), "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    by = {m["second"]: m for m in d["maps"]}
    # below the cusp the 1 V-class response is single-valued; measured cusp v_ac = 0.9063 V at V_DC = 10 V,
    # and V_DC = 9.389 V at v_ac = 1 V: the 1 V curve (two folds) lies above both
    assert 0.5 < by["v_ac"]["cusp"]["v_ac_v"] < 1.0
    assert 5.0 < by["v_dc"]["cusp"]["v_dc_v"] < 10.0
    assert len(by["v_ac"]["curves"]) == 2
    assert (tmp_path / "folds_vac.png").exists() and (tmp_path / "folds_vdc.png").exists()
