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


def test_converge_nonlinear_json_keys_and_file(tmp_path, monkeypatch, capsys):
    """The command's plumbing with the study replaced by rows following an exact h^4 law (the
    study itself: tests/test_fold_convergence.py): `nonlinear` with `v_ac_v`, `rows`, `rates`
    (rate 4 to round-off), and convergence_nonlinear.json written."""
    import json

    import gyroval.fem.fold_convergence as fc
    from gyroval.validation.cli import main

    def fake(params, vac, elements, **kw):
        # errors against the finest mesh (taken as exact: its own term left out) = C h^4 exactly
        e = [0.0 if n == max(elements) else 1.0 / n**4 for n in elements]
        return [fc.FoldRow(n, 600, 34647.0 + 3.0 * x, 34683.0 + 2.0 * x, 0.84, 0.55, 0.426, 34655.0, 1.0, 0, 0.0)
                for n, x in zip(elements, e)]

    monkeypatch.setattr(fc, "fold_study", fake)
    assert main(["converge", "--elements", "2", "4", "--formulations", "cable", "--nonlinear", "--vac", "1",
                 "--out", str(tmp_path), "--json"]) == 0
    data = json.loads(capsys.readouterr().out)
    nl = data["nonlinear"]
    assert nl["v_ac_v"] == 1.0 and [r["n_elements"] for r in nl["rows"]] == [2, 4, 8, 16]
    assert abs(nl["rates"]["fold1_hz"]["rate"] - 4.0) < 1e-9
    assert (tmp_path / "convergence_nonlinear.json").exists()
