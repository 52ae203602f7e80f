"""Convergence of the device's solid (fem/solid/convergence.py; docs/solid-model.md,
"Convergence"): the extrapolation rule on sequences with a known limit, and (slow) the
p-sequence on the graded mesh with its fitted contraction and extrapolated limits."""

import numpy as np
import pytest

from gyroval.fem.solid.convergence import extrapolate


def test_extrapolation_is_exact_for_geometric_and_richardson_sequences():
    """Aitken: a geometric sequence's limit to rounding; h-refinement with ratio 2 and order 3
    gives q = 1/8 and the limit exactly."""
    seq = 5.0 + 0.3 * 0.4 ** np.arange(6)
    lim, q, err = extrapolate(seq)
    assert lim == pytest.approx(5.0, abs=1e-14) and q == pytest.approx(0.4, rel=1e-12)
    h = 0.1 / 2 ** np.arange(4)
    lim, q, err = extrapolate(2.0 + 7.0 * h**3)
    assert lim == pytest.approx(2.0, abs=1e-14) and q == pytest.approx(1 / 8, rel=1e-12)
    assert np.isnan(extrapolate([1.0, 2.0, 4.0])[0])  # diverging: no limit


@pytest.mark.slow
def test_device_p_sequence_on_graded_mesh():
    """Default device, nu = 0.22, 5 um mesh, 3 grading layers, p = 2..5: the frequency
    differences contract (q < 0.5 per order, faster than the ungraded mesh's algebraic rate) and
    the p = 5 frequencies are within 1e-6 of the extrapolated limit."""
    from gyroval.rom.device import Device
    from gyroval.fem.solid.convergence import study_row
    from gyroval.fem.solid.settings import SolidSettings
    rows = [study_row(Device(), SolidSettings(order=p, grading_levels=3, mesh_size_m=5e-6), pull_in=False)
            for p in (2, 3, 4, 5)]
    for key in ("sense_hz", "drive_hz"):
        vals = [getattr(r, key) for r in rows]
        lim, q, err = extrapolate(vals)
        assert 0.0 < q < 0.5
        assert err / lim <= 1e-6
