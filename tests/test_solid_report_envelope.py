"""`gyroval envelope --model solid`: the trust map's reference is the reduced 3D solid
(validation/envelope/solid.py)."""

import subprocess
import sys

import pytest

from gyroval.rom.errors import UsageError
from gyroval.validation.envelope.settings import EnvelopeSettings

GRID = dict(vdcs=(10.0,), vacs=(0.1,), omegas=(100.0,), modes=(1,))


@pytest.mark.parametrize("bad", [dict(model="beam"), dict(model="solid", solid_modes=1),
                                 dict(model="solid", solid_order=1)])
def test_envelope_solid_settings_are_checked(bad):
    with pytest.raises(UsageError):
        EnvelopeSettings(**GRID, **bad)


def test_envelope_cli_rejects_one_clamped_mode_before_any_file(tmp_path):
    out = tmp_path / "env"
    r = subprocess.run([sys.executable, "-m", "gyroval.validation.cli", "envelope", "--model", "solid",
                        "--solid-modes", "1", "--vdc", "10", "--vac", "0.1", "--out", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "--solid-modes" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not out.exists()


@pytest.mark.slow
def test_envelope_against_the_solid_one_point(tmp_path):
    """One grid point (10 V, 0.1 V, 100 rad/s, N = 1) against the ungraded order-2 solid (2
    clamped modes): the point is scored with its three peak orbits converged; its frequency
    error is the beam's model form at 10 V (-1.76e-4, the report's section) plus that mesh's
    error (-4.6e-4 of the frequency, docs/solid-model.md, ungraded p = 2), -6.3e-4, to 5e-5
    (Netgen's scatter on that mesh); the peak drive amplitude, set by Q and not by the
    frequency, agrees to 3e-3. The solid's pull-in is the run's reference."""
    pytest.importorskip("ngsolve")
    from gyroval.rom.params import default_params
    from gyroval.validation.envelope.run import run_envelope

    s = EnvelopeSettings(**GRID, model="solid", solid_order=2, solid_grading_levels=0, solid_modes=2)
    doc = run_envelope(default_params(), s, tmp_path / "env", workers=1, progress=False)
    (pt,) = doc["points"]
    assert pt["outcome"] == "ok" and pt["fem_orbits_converged"] == pt["fem_orbits"] == 3
    assert pt["errors"]["sense_freq"] == pytest.approx(-6.3e-4, abs=5e-5)
    assert abs(pt["errors"]["peak_drive_amplitude"]) < 3e-3
    assert doc["settings"]["model"] == "solid"
    assert 39.3 < doc["static_pullin_v"]["fem"] < 39.6
    assert (tmp_path / "env" / "envelope_metrics.json").exists()
