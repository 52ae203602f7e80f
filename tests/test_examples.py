"""Every script in examples/ runs as `python examples/<name>.py --out DIR` and passes its own
physical checks (each asserts its numbers against a closed form or the other model, with the
tolerance and the reason in its docstring), writes only into DIR, and prints what it found.

The slowest, examples/trust_map_point.py (an envelope point: two ROM points with probes, FEM
statics, pull-in and orbits at 2 elements), takes ~30 s of CPU; it stays in the default run
because the examples are the Python API's documentation and must not drift from the code."""

import os
import subprocess
import sys
from pathlib import Path

import pytest

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"
SCRIPTS = sorted(p.name for p in EXAMPLES.glob("*.py"))

#: what each example writes into --out (at least)
OUTPUTS = {"custom_device.py": ["custom_device.json"], "frc_overlay.py": ["frc_overlay.png", "frc_overlay.json"],
           "rate_response.py": ["rate_response.png", "rate_response.json"],
           "trust_map_point.py": ["trust_map_point.json", "envelope/envelope.json"]}


def test_every_example_is_listed():
    assert SCRIPTS == sorted(OUTPUTS)


@pytest.mark.parametrize("name", SCRIPTS)
def test_example_runs_and_checks_itself(name, tmp_path):
    out, cwd = tmp_path / "out", tmp_path / "cwd"
    cwd.mkdir()
    env = {**os.environ, "MPLBACKEND": "Agg"}
    r = subprocess.run([sys.executable, str(EXAMPLES / name), "--out", str(out)], cwd=cwd, env=env,
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, f"{name}\nstdout:\n{r.stdout[-3000:]}\nstderr:\n{r.stderr[-3000:]}"
    for rel in OUTPUTS[name]:
        assert (out / rel).stat().st_size > 0, rel
    assert list(cwd.iterdir()) == [], "an example wrote outside --out"
    assert "wrote" in r.stdout
