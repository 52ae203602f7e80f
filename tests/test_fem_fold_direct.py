"""The direct FEM fold solve (gyroval.fem.fold_direct) against the fold event of the Newton-Picard
continuation (gyroval.fem.frc.fem_fold) on the same map: 2 elements, 300 steps per period, 1 V."""

import dataclasses

import pytest

from gyroval.fem import modes
from gyroval.rom.errors import UsageError
from gyroval.rom.frequencies import linear_frequencies
from gyroval.rom.params import DeviceParams

ROM_UPPER_FOLD_HZ = 34683.1386   # ROM fold at 1 V (tests/test_frc.py, collocation)


def _setup(offset_hz):
    from gyroval.fem.frc import rom_fold_starts
    from gyroval.rom.model import GyroscopeROM

    p = DeviceParams()
    rom = GyroscopeROM(p)
    ratio = linear_frequencies(dataclasses.replace(p, omega_rad_s=0.0))["drive_hz"] / modes(*p.parts, 2).drive_hz
    return p, rom, ratio, rom_fold_starts(rom, 1.0, offset_hz)


def _direct(p, rom, ratio, st, seed=12345):
    from gyroval.fem.fold_direct import fem_fold_direct
    from gyroval.fem.orbit import rom_state_of

    return fem_fold_direct(*p.replace(v_ac_v=1.0).parts, st["rom_start_hz"] / ratio, rom_state_of(rom, st["x_rom"]),
                           int(st["band_side"]), st["rom_fold_hz"] / ratio, n_elements=2, steps_per_period=300,
                           seed=seed)


def test_fem_fold_direct_upper_fold_two_elements():
    """The upper fold by the direct solve: where the branch's slope dlam/ds vanishes (the bordered
    solve's lam component) the largest multiplier, an independent quantity (eigenvalues of the
    projected monodromy), is 1 to 1e-4 (central differences, docs/fem-model.md); the fold is the
    full 2-element FEM FRC's (34 683.976 Hz, docs/fem-model.md; tolerance 2e-3 Hz, as the
    continuation's test) in under 200 periods (the continuation: ~400), and the Hermite and
    quadratic vertices agree to 1e-5 Hz (the last orbit is within FOLD_FREQ_TOL_HZ of the fold)."""
    from gyroval.fem.fold_direct import FOLD_DIRECT_OFFSET_HZ

    p, rom, ratio, starts = _setup(FOLD_DIRECT_OFFSET_HZ)
    st = next(s for s in starts if abs(s["rom_fold_hz"] - ROM_UPPER_FOLD_HZ) < 0.01)
    r = _direct(p, rom, ratio, st)
    assert r["outcome"] == "fold", r
    assert abs(r["mu_max"] - 1.0) < 1e-4, r
    assert abs(r["freq_hz"] - 34683.976) < 2e-3, r["freq_hz"]
    assert r["fit_error_hz"] < 1e-5 and r["periods"] < 200, r
    # a fold: the branch's frequency turns (band below the upper fold: a maximum of the frequency)
    assert all(o["freq_hz"] <= r["freq_hz"] + 1e-6 for o in r["orbits"]), r["orbits"]


@pytest.mark.slow
def test_fem_fold_direct_matches_the_continuation():
    """Both 1 V folds (2 elements, 300 steps; ~40 s): the direct solve against the continuation's
    fold event on the same map, started elsewhere (0.5 Hz from the ROM fold, not 0.2). Frequency
    within 1e-3 Hz (the corrector tolerance 3e-8 of the frequency both use; measured 2e-5 and
    3e-6 Hz); q_pp within 3e-4 relative: the continuation's fold event sits where its multiplier
    is 1 +- 5e-6, and q_pp moves ~15x faster along the branch than the multiplier (measured
    1.2e-4 and 6.8e-5); the direct solve in under half the continuation's periods. From another
    start subspace (seed), the direct fold moves by less than its stated q_pp residuals and 2e-4 Hz."""
    from gyroval.fem.fold_direct import FOLD_DIRECT_OFFSET_HZ
    from gyroval.fem.frc import fem_fold, rom_fold_starts
    from gyroval.fem.orbit import rom_state_of

    p, rom, ratio, starts = _setup(FOLD_DIRECT_OFFSET_HZ)
    assert len(starts) == 2
    for st, sc in zip(starts, rom_fold_starts(rom, 1.0)):
        assert abs(st["rom_fold_hz"] - sc["rom_fold_hz"]) < 1e-9
        r = _direct(p, rom, ratio, st)
        c = fem_fold(*p.replace(v_ac_v=1.0).parts, sc["rom_start_hz"] / ratio, rom_state_of(rom, sc["x_rom"]),
                     int(sc["band_side"]), n_elements=2, steps_per_period=300)
        assert r["outcome"] == "fold" and c["outcome"] == "fold", (r, c)
        assert abs(r["freq_hz"] - c["freq_hz"]) < 1e-3, (r["freq_hz"], c["freq_hz"])
        assert abs(r["q_pp"] / c["q_pp"] - 1.0) < 3e-4, (r["q_pp"], c["q_pp"])
        assert abs(r["mu_max"] - 1.0) < 1e-4 and abs(c["mu_max"] - 1.0) < 1e-4
        assert r["periods"] < 0.5 * c["periods"], (r["periods"], c["periods"])
        # another start subspace (another c, another path): the stated residuals cover the difference
        # (measured 8e-5 / 1e-4 Hz and 3.5e-4 / 1.4e-4 in q_pp over three seeds)
        r2 = _direct(p, rom, ratio, st, seed=2)
        assert r2["outcome"] == "fold", r2
        assert abs(r2["q_pp"] / r["q_pp"] - 1.0) <= r["q_pp_residual_rel"] + r2["q_pp_residual_rel"], (r, r2)
        assert abs(r2["freq_hz"] - r["freq_hz"]) <= 2e-4, (r["freq_hz"], r2["freq_hz"])


def test_fold_method_setting_checked():
    """A fold method outside ("direct", "continuation") is a one-line usage error naming the option."""
    from gyroval.validation.report.settings import ReportSettings

    with pytest.raises(UsageError, match="fold_method.*--fold-method"):
        ReportSettings(fold_method="newton")
    assert ReportSettings().fold_method == "direct"


def test_fem_fold_direct_rejects_a_bad_band_side():
    from gyroval.fem.fold_direct import fem_fold_direct

    p = DeviceParams()
    with pytest.raises(UsageError, match="band_side"):
        fem_fold_direct(*p.parts, 34683.0, None, 0, 34683.0)
