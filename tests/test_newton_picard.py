"""Newton-Picard continuation of black-box period maps (rom.continuation.newton_picard):
against the collocation FRC of the forced Duffing oscillator and the ROM's own FRC."""

import functools

import numpy as np
import pytest

from gyroval.rom.continuation import Collocation, ContinuationOptions, continuation, periodic_orbit
from gyroval.rom.continuation.examples import coupled_duffing_map, duffing, duffing_params
from gyroval.rom.continuation.newton_krylov import MapValue, flow_period_map
from gyroval.rom.continuation.newton_picard import map_continuation
from gyroval.rom.frc import FrcOptions, frequency_response, gyroscope_problem
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams

ZETA, ALPHA, F = 0.03, 0.5, 0.1   # hardening Duffing with a clear bistable window


def _duffing_params(w):
    return duffing_params(w, F, ZETA, ALPHA)


@functools.lru_cache(maxsize=None)
def _duffing_collocation_folds():
    pr = duffing()
    p0 = _duffing_params(0.6)
    br = continuation(pr, periodic_orbit(pr, p0), p0, "omega", Collocation(ntst=30, m=6),
                      ContinuationOptions(ds=0.05, ds_max=0.3, par_min=0.6, par_max=1.6))
    return sorted(sp.par for sp in br.points_of("fold"))


@functools.lru_cache(maxsize=None)
def _duffing_branch(coupled):
    pmap = coupled_duffing_map()
    x0 = periodic_orbit(duffing(), _duffing_params(1.0))
    y0 = pmap(np.concatenate([x0, np.zeros(6)]), 1.0).state   # one period: z on its slow manifold roughly
    opts = ContinuationOptions(ds=0.05, ds_max=0.2, par_min=1.0, par_max=1.4, newton_tol=1e-9,
                               event_newton_tol=1e-9, event_tol=1e-8, max_dpar=0.05, theta=0.5)
    return map_continuation(pmap, y0, 1.0, opts, n_dominant=2, coupled=coupled)


def test_duffing_folds_through_the_picard_complement():
    """Two dominant directions (p = 2) of an 8-state map whose other 6 multipliers have modulus
    0.1: the folds agree with the collocation FRC's to 1e-5 in omega (both locate the zero of
    the tangent's parameter component; the map's integration tolerance is 1e-10, the event
    tolerance 1e-8 of the arclength step; measured 1e-8 at the small fold and 8.8e-6 at the
    large-amplitude one (5.9e-6 with the 1998 corrector), where the 30 x 6 collocation mesh is
    coarsest relative to the orbit and the fold test's Rayleigh-Ritz S, on a subspace that is
    only nearly invariant, depends on the path),
    the middle branch has one multiplier > 1."""
    ref = _duffing_collocation_folds()
    br = _duffing_branch(True)
    assert br.stop_reason == "parameter bound reached", br.stop_reason
    folds = sorted(sp.par for sp in br.folds())
    assert len(folds) == 2
    np.testing.assert_allclose(folds, ref, atol=1e-5)
    mid = (br.lam > folds[0] + 1e-3) & (br.lam < folds[1] - 1e-3) & (br.states[:, 0] ** 2 > 0)
    # on the fold-bounded middle segment (between the two fold indices) exactly one |mu| > 1
    i0, i1 = sorted(sp.index for sp in br.folds())
    n_unst = np.sum(np.abs(br.multipliers) > 1.0, axis=1)
    assert np.all(n_unst[i0 + 1:i1 + 1] == 1) and np.all(n_unst[:i0 + 1] == 0) and np.all(n_unst[i1 + 1:] == 0)
    assert mid.any()
    for sp in br.folds():
        assert abs(np.max(np.abs(sp.multipliers)) - 1.0) < 1e-4   # a multiplier +1 at a fold


@pytest.mark.slow
def test_coupled_corrector_against_the_1998_scheme_on_duffing():
    """Slow (a second continuation with the non-default corrector; the default one is checked
    against collocation by test_duffing_folds_through_the_picard_complement). The Duffing map above with the 1998 corrector (coupled=False: Q M V neglected, every
    step linearised at its predictor): the same folds to 1e-5 in omega (both are within 1e-5 of
    collocation's; they differ by 3e-6 at the large-amplitude fold, measured: the Rayleigh-Ritz
    S that defines the fold test depends on the subspace's path, which differs with the
    points); the coupled corrector linearises about once per point (the converged point's,
    reused as the next step's chord: measured 1.19 against 2.43) and integrates fewer periods per
    point (measured 19.9 against 27.5; the 0.1 complement sets ~6-7 iterations in both)."""
    new, old = _duffing_branch(True), _duffing_branch(False)
    assert old.stop_reason == "parameter bound reached", old.stop_reason
    np.testing.assert_allclose(sorted(sp.par for sp in new.folds()), sorted(sp.par for sp in old.folds()),
                               atol=1e-5)
    assert new.linearisations / len(new.lam) < 1.5 < 2.0 < old.linearisations / len(old.lam)
    assert new.evaluations / len(new.lam) < 0.8 * old.evaluations / len(old.lam)


@pytest.mark.slow   # ~150 points of a 4-state map integrated at rtol 1e-12: 6 min on the shared cores
def test_rom_period_map_folds_against_collocation_frc():
    """The gyroscope ROM at 1 V as a black box (its flow over one period): Newton-Picard with
    all 4 directions (the ROM's 4 multipliers are all near the unit circle) reproduces the
    collocation FRC's folds 34 647.2587 / 34 683.1386 Hz to 2e-3 Hz (collocation with 40 x 5
    points has a discretisation error ~1e-4 Hz in the fold, measured against shooting in
    tests/test_frc.py's tolerances; event location 1e-8 of the step), and its stable points'
    multipliers are those of collocation's at the same frequency to 1e-4 (interpolated along
    the ROM curve, which is sampled every ~0.6 Hz)."""
    rom = GyroscopeROM(DeviceParams())
    pr = gyroscope_problem(rom)
    ref = frequency_response(rom, 1.0, FrcOptions(freq_min_hz=34630.0, freq_max_hz=34700.0))
    ref_folds = sorted(sp["freq_hz"] for sp in ref.folds())
    par = rom.par(34630.0, 1.0)

    def pmap(x, lam):
        p = par.copy()
        p[0] = lam
        return flow_period_map(pr, p)(x)

    x0 = ref.branch.x0[0]
    lo, hi = rom.om_from_hz(34630.0), rom.om_from_hz(34700.0)
    step = float(rom.om_from_hz(0.5))
    opts = ContinuationOptions(ds=step, ds_max=0.05, ds_min=1e-9, par_min=float(lo) * (1 - 1e-12),
                               par_max=float(hi), max_dpar=step, newton_tol=1e-9, event_newton_tol=1e-9,
                               event_tol=1e-8, max_steps=1000)
    br = map_continuation(pmap, x0, float(lo), opts, n_dominant=4)
    assert br.stop_reason == "parameter bound reached", br.stop_reason
    folds = sorted(float(rom.hz_from_om(sp.par)) for sp in br.folds())
    assert len(folds) == 2
    np.testing.assert_allclose(folds, ref_folds, atol=2e-3)
    np.testing.assert_allclose(folds, [34647.2587, 34683.1386], atol=2e-3)
    assert br.stable[0] and br.stable[-1] and not np.all(br.stable)


def _linear_map_with_defect(n=10, p=3, seed=7):
    """P(x, lam) = M x + lam b with M = V S V^T + U G V^T (U an orthonormal complement of V):
    span V is not invariant (Q M V = U G != 0) while the complement neither feeds back into
    itself nor into span V (Q M Q = 0, V^T M Q = 0)."""
    rng = np.random.default_rng(seed)
    B, _ = np.linalg.qr(rng.standard_normal((n, n)))
    V, U = B[:, :p], B[:, p:]
    S = np.diag([0.9, 0.5, -0.3]) + 0.1 * rng.standard_normal((p, p))
    M = V @ S @ V.T + U @ (0.4 * rng.standard_normal((n - p, p))) @ V.T
    b = rng.standard_normal(n)
    return (lambda x, lam: MapValue(M @ x + lam * b, None)), M, b, V


@pytest.mark.parametrize("coupled", [True, False])
def test_newton_picard_solve_against_the_dense_bordered_system(coupled):
    """One bordered solve [[M - I, b], [c^T]] (dx, dlam) = r on a linear map whose dominant
    subspace V is not invariant but whose complement has Q M Q = 0 and V^T M Q = 0: keeping
    Q M V (coupled) is then the exact solve (against numpy's dense solve to 1e-8 relative: the
    products are forward differences of a linear map, round-off ~1e-11); the 1998 scheme, which
    neglects Q M V, misses the complement's part Q M V a of dx by O(|Q M V|) = O(0.4)."""
    from gyroval.rom.continuation.newton_picard import MapOrbitProblem

    pmap, M, b, V = _linear_map_with_defect()
    n = len(b)
    pb = MapOrbitProblem(pmap, V, central=False, coupled=coupled)
    y = np.concatenate([np.linspace(-1, 1, n), [0.3]])
    lin = pb.linearise(y)
    rng = np.random.default_rng(1)
    c, r = rng.standard_normal(n + 1), rng.standard_normal(n + 1)
    exact = np.linalg.solve(np.block([[M - np.eye(n), b[:, None]], [c[None, :]]]), r)
    got = pb.solver(lin, c).solve(r)
    err = np.linalg.norm(got - exact) / np.linalg.norm(exact)
    if coupled:
        assert err < 1e-8, err
    else:
        assert err > 1e-2, err
