"""README stays true: its commands run, its test command is CI's, its numbers are the code's."""

import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()


def _sh_blocks():
    return re.findall(r"```sh\n(.*?)```", README, flags=re.S)


def test_ci_runs_the_readme_test_command():
    test_cmd = _sh_blocks()[1].strip()
    assert test_cmd == "pip install '.[test]' && pytest"
    assert test_cmd in (ROOT / ".ci" / "run").read_text()


def _main_job(tmp_path, extra=()):
    cmd = _sh_blocks()[0].strip()
    assert cmd.startswith("pip install . && gyroval report --out ")
    args = shlex.split(cmd.split(" && ")[1])[1:]
    args[args.index("--out") + 1] = str(tmp_path / "report")
    r = subprocess.run([sys.executable, "-m", "gyroval.validation.cli", *args, *extra], capture_output=True, text=True,
                       timeout=1800)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "report" / "report.html").exists()
    return r


def test_quick_start_main_job_runs_quick(tmp_path):
    # the README's command with --quick (and a short FEM run) in the default test run
    _main_job(tmp_path, ["--quick", "--elements", "2", "--points", "2", "--steps-per-period", "120",
                         "--max-periods", "40"])


@pytest.mark.slow
def test_quick_start_main_job_runs_as_written(tmp_path):
    _main_job(tmp_path)


def test_readme_numbers_are_the_codes():
    from gyroval.rom.frequencies import linear_frequencies
    from gyroval.rom.params import default_params
    from gyroval.rom.model import GyroscopeROM
    from gyroval.rom.statics import static_equilibrium

    p = default_params()
    f = linear_frequencies(p)
    for value in (f["sense_mechanical_hz"], f["drive_mechanical_hz"], f["sense_hz"], f["drive_hz"]):
        text = f"{value:,.2f}".replace(",", " ")
        assert text in README, text
    assert f"{static_equilibrium(GyroscopeROM(p)).pullin_voltage_v:.3f} V" in README


@pytest.mark.parametrize("key", ["sense_hz", "drive_hz", "pullin_voltage_v", "sense_deflection_m",
                                 "p_max", "q_min", "outcome"])
def test_readme_documents_json_keys(key):
    assert f"`{key}`" in README
