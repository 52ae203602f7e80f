"""The one steady-state rule (rom.steady) and the caches owned by objects, not modules."""

import numpy as np
import pytest
import scipy.sparse as sp

from gyroval.rom.continuation import Collocation
from gyroval.rom.continuation import linalg
from gyroval.rom.continuation.linalg import BorderedPattern, BorderedSolver, bordered_csr_arrays
from gyroval.rom.steady import STATIC_SCALE_FRACTION, aitken_remaining, orbit_scale, remaining_estimate


def test_orbit_scale_is_the_amplitude_floored_at_the_static_fraction():
    forced = np.array([0.3, -0.1, 0.5, 0.1])       # pp 0.4, 0.4; mean 0.1, 0.3
    assert orbit_scale(forced)[0] == pytest.approx(0.4, rel=1e-15)
    static = np.array([0.02, 0.02, 0.01, 0.01])    # no amplitude: 1e-3 of the larger mean
    assert orbit_scale(static)[0] == pytest.approx(STATIC_SCALE_FRACTION * 0.02, rel=1e-15)
    assert orbit_scale(np.zeros(4))[0] > 0.0       # no division by zero at rest


def test_aitken_estimate_is_exact_for_geometric_convergence():
    # e_k = e* + c r^k (the p orbit drifting at a constant amplitude A = 0.4): D_k = c r^{k-1} (1 - r) / A,
    # and the distance left, c r^k / A, is what the estimate gives (to rounding, 1e-12)
    r, c, amp = 0.8, 1e-3, 0.4
    k = np.arange(12)
    hist = np.stack([0.3 + c * r**k, -0.1 + c * r**k, 0.5 + 0 * k, 0.1 + 0 * k], axis=1)
    est = remaining_estimate(hist)
    np.testing.assert_allclose(est[3:], (c * r**k / amp)[3:], rtol=1e-9)
    # the same rule step by step (rom.simulate) and over a history (fem.transient)
    d = [np.max(np.abs(hist[i] - hist[i - 1])) / orbit_scale(hist[i])[0] for i in (9, 10, 11)]
    assert aitken_remaining(*d) == pytest.approx(est[11], rel=1e-14)


def test_the_floor_on_the_contraction_ratio_makes_the_estimate_pessimistic():
    assert aitken_remaining(1e-3, 1e-5, 1e-7, r_min=0.0) == pytest.approx(1e-7 * 0.01 / 0.99, rel=1e-12)
    assert aitken_remaining(1e-3, 1e-5, 1e-7, r_min=0.98) == pytest.approx(1e-7 * 49, rel=1e-12)
    assert aitken_remaining(1e-3, 2e-3, 3e-3) == np.inf  # growing: never steady


def test_bordered_pattern_is_owned_and_equals_a_fresh_computation():
    assert not hasattr(linalg, "_cache")  # no module-level cache
    rng = np.random.default_rng(0)
    Ju = sp.random(30, 30, density=0.2, random_state=1, format="csr") + sp.eye(30, format="csr")
    pat = BorderedPattern()
    for k in (1, 3, 1):  # two border widths kept side by side (fold continuation alternates them)
        B, C, D = rng.standard_normal((30, k)), rng.standard_normal((k, 30)), rng.standard_normal((k, k))
        a = bordered_csr_arrays(Ju, B, C, D, pat)
        b = bordered_csr_arrays(Ju, B, C, D)
        for x, y in zip(a, b):
            np.testing.assert_array_equal(x, y)
        # second method: the sparse bordered solve equals the dense one (1e-10: conditioning ~1e3)
        r = rng.standard_normal(30 + k)
        dense = np.linalg.solve(np.block([[Ju.toarray(), B], [C, D]]), r)
        np.testing.assert_allclose(BorderedSolver(Ju, B, C, D, pattern=pat).solve(r), dense, rtol=1e-10,
                                   atol=1e-10 * np.max(np.abs(dense)))
    # a changed sparsity pattern is recomputed, not served from the memo
    Ju2 = (Ju + sp.random(30, 30, density=0.05, random_state=2, format="csr")).tocsr()
    B, C, D = rng.standard_normal((30, 1)), rng.standard_normal((1, 30)), rng.standard_normal((1, 1))
    for x, y in zip(bordered_csr_arrays(Ju2, B, C, D, pat), bordered_csr_arrays(Ju2, B, C, D)):
        np.testing.assert_array_equal(x, y)
    # each collocation owns its own memo
    assert Collocation(ntst=4, m=3).bordered is not Collocation(ntst=4, m=3).bordered
