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


def test_quick_start_main_job_runs():
    cmd = _sh_blocks()[0].strip()
    assert cmd.startswith("pip install . && ")
    for part in cmd.split(" && ")[1:]:
        args = shlex.split(part)
        assert args[0] == "gyroval"
        r = subprocess.run([sys.executable, "-m", "validation.cli", *args[1:]], capture_output=True, text=True,
                           timeout=300)
        assert r.returncode == 0, r.stderr
        if args[1] == "simulate":
            assert r.stdout.startswith("steady")


def test_readme_numbers_are_the_codes():
    from rom.frequencies import linear_frequencies
    from rom.params import default_params
    from rom.model import GyroscopeROM
    from rom.statics import static_equilibrium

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
