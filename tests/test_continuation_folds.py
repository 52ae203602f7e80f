"""Two-parameter fold continuation for Duffing x'' + c x' + x + alpha x^3 = F cos(w t): the
fold curve in (w, F) closes at the cusp; compared with the one-harmonic-balance cusp."""

import numpy as np
import pytest

from gyroval.rom.continuation import (Collocation, ContinuationOptions, continuation, fold_continuation,
                              periodic_orbit)
from gyroval.rom.continuation.examples import duffing

ALPHA = 0.3


def hb1_cusp(c, alpha):
    """Cusp of Z[(1 - w^2 + b Z)^2 + (c w)^2] = F^2 (b = 3 alpha / 4, Z = A^2): G_Z = G_ZZ = 0
    give D = 1 - w^2 + b Z = -c w / sqrt(3), b Z = -2 D, hence w^2 - sqrt(3) c w - 1 = 0."""
    w = (np.sqrt(3) * c + np.sqrt(3 * c * c + 4)) / 2
    D = -c * w / np.sqrt(3)
    Z = -2 * D / (0.75 * alpha)
    F = np.sqrt(Z * 4 * D * D)
    return w, F, Z


@pytest.mark.parametrize("zeta", [0.02, 0.01])
def test_fold_curve_closes_at_cusp(zeta):
    c = 2 * zeta
    pr = duffing()
    w_c, F_c, Z_c = hb1_cusp(c, ALPHA)
    p0 = np.array([0.8, 3 * F_c, c, 1.0, ALPHA, 0.0, 0.0])
    disc = Collocation(ntst=30, m=6)
    br = continuation(pr, periodic_orbit(pr, p0), p0, "omega", disc,
                      ContinuationOptions(ds=0.05, ds_max=0.3, par_min=0.8, par_max=1.5))
    folds = br.points_of("fold")
    assert len(folds) == 2
    cusps = []
    for fold in folds:
        fc = fold_continuation(pr, fold, ("omega", "F"), disc,
                               ContinuationOptions(ds=0.02, ds_max=0.1, max_steps=200),
                               bounds={"F": (0.0, 1.0)}, direction=-1)
        assert fc.stop_reason == "cusp reached (fold curve turns back)"
        cusp = fc.points_of("cusp")
        assert len(cusp) == 1
        assert np.all(np.diff(fc.par_b) < 0)  # F decreases monotonically up to the cusp
        cusps.append((cusp[0].par, cusp[0].info["par_b"]))
    # both folds of the FRC lie on one fold curve: the two paths end at the same cusp
    # (each located by Brent on the tangent, quadratic in the location error)
    assert abs(cusps[0][0] - cusps[1][0]) < 1e-9 and abs(cusps[0][1] - cusps[1][1]) < 1e-9 * F_c
    w, F = cusps[0]
    eps = ALPHA * Z_c  # alpha A^2 at the cusp (~1.54 c): the size of the neglected harmonics
    # HB1 neglects the third harmonic: the cusp frequency error is O(eps^2) (observed
    # 0.01 eps^2), the forcing error O(eps) (the harmonic's share of the amplitude; observed
    # 0.03 eps); tolerances three to five times the observed coefficients
    print(f"zeta={zeta}: cusp w={w:.12f} F={F:.12g}; HB1 w={w_c:.12f} F={F_c:.12g}; "
          f"rel. err {abs(w - w_c) / w_c:.2e}, {abs(F - F_c) / F_c:.2e}; eps^2={eps**2:.2e}")
    assert abs(w - w_c) / w_c <= 0.05 * eps**2, (w, w_c, eps)
    assert abs(F - F_c) / F_c <= 0.1 * eps, (F, F_c, eps)


def test_fold_curve_stops_at_parameter_bound():
    pr = duffing()
    c = 0.04
    w_c, F_c, _ = hb1_cusp(c, ALPHA)
    p0 = np.array([0.8, 3 * F_c, c, 1.0, ALPHA, 0.0, 0.0])
    disc = Collocation(ntst=30, m=6)
    br = continuation(pr, periodic_orbit(pr, p0), p0, "omega", disc,
                      ContinuationOptions(ds=0.05, ds_max=0.3, par_min=0.8, par_max=1.5))
    fold = max(br.points_of("fold"), key=lambda sp: sp.par)
    F_hi = 4 * F_c
    fc = fold_continuation(pr, fold, ("omega", "F"), disc,
                           ContinuationOptions(ds=0.02, ds_max=0.1, max_steps=200),
                           bounds={"F": (0.0, F_hi)}, direction=+1)
    assert fc.stop_reason == "parameter bound reached"
    assert fc.par_b[-1] == pytest.approx(F_hi, rel=1e-12)
    # the end point is a fold of the one-parameter problem at F_hi: continue there and compare
    p1 = fc.params[-1].copy()
    p1[0] = fc.par_a[-1] - 0.05
    x1 = periodic_orbit(pr, p1, x_guess=disc.orbit(pr, fc.u[-1], p1, np.array([0.0]))[0])
    br2 = continuation(pr, x1, p1, "omega", disc,
                       ContinuationOptions(ds=0.02, ds_max=0.1, par_min=0.8, par_max=1.6))
    w_folds = [sp.par for sp in br2.points_of("fold")]
    assert min(abs(np.array(w_folds) - fc.par_a[-1])) / fc.par_a[-1] < 1e-9
