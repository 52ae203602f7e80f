"""`gyroval converge --nonlinear`: its inputs are checked before any exudyn work (one line, exit
2); the study itself is tests/test_fold_convergence.py."""

import subprocess
import sys

import pytest


@pytest.mark.parametrize("args,fragment", [
    (["--nonlinear", "--nonlinear-elements", "2", "2", "4"], "--nonlinear-elements = 2 2 4: give at least three"),
    (["--nonlinear", "--nonlinear-elements", "2", "4"], "--nonlinear-elements = 2 4: give at least three"),
    (["--vac", "1"], "--vac = 1.0: not used by converge"),   # --vac only with --nonlinear
])
def test_converge_nonlinear_inputs_name_the_option(tmp_path, args, fragment):
    r = subprocess.run([sys.executable, "-m", "gyroval.validation.cli", "converge", "--out", str(tmp_path / "o"),
                        *args], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2, r.stderr
    assert fragment in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "o").exists()
