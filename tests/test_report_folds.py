"""The report's FEM-fold fit (validation.compare.fold_probes / fold_from_orbits) on closed forms
and on the ROM, whose continuation locates its folds independently (rom.frc)."""

import numpy as np
import pytest

from gyroval.validation import compare


def test_fold_fit_recovers_a_parabolic_fold_exactly():
    # f(a) = f* - c (a - a*)^2 and mu(a) = 1 + k (a - a*): the fit's model exactly, so the fold
    # (f*, a*) comes back to rounding (1e-9 Hz on 3.5e4 Hz: ~10 ulp of the polyfit)
    f_star, a_star, c, k = 34683.1386, 0.555, 800.0, 0.06
    a = np.array([0.50, 0.53, 0.58, 0.61])
    r = compare.fold_from_orbits(a, 1 + k * (a - a_star), f_star - c * (a - a_star) ** 2)
    assert r["freq_hz"] == pytest.approx(f_star, abs=1e-9)
    assert r["vertex_freq_hz"] == pytest.approx(f_star, abs=1e-9)
    assert r["q_pp"] == pytest.approx(a_star, abs=1e-12)


def test_fold_fit_needs_a_multiplier_crossing():
    # all orbits stable (or too few): no fold, None values, never a number from extrapolation
    a = np.array([0.50, 0.53, 0.58, 0.61])
    none = {"freq_hz": None, "q_pp": None, "vertex_freq_hz": None}
    assert compare.fold_from_orbits(a, [0.99, 0.995, 0.996, 0.997], 34600 + a) == none
    assert compare.fold_from_orbits(a[:2], [0.99, 1.01], 34600 + a[:2]) == none
    assert compare.fold_from_orbits(a, [0.99, np.nan, np.nan, np.nan], 34600 + a) == none


@pytest.fixture(scope="module")
def rom_curve():
    from gyroval.rom.frc import frequency_response
    from gyroval.rom.model import GyroscopeROM
    from gyroval.rom.params import DeviceParams

    rom = GyroscopeROM(DeviceParams())
    return rom, frequency_response(rom, 1.0)


def test_fold_fit_on_rom_orbits_against_the_rom_continuation_folds(rom_curve):
    # the report's method, applied to ROM orbits (shooting Newton at the probes, multipliers by
    # Arnoldi on the ROM's period map), against the folds the ROM's collocation continuation
    # locates: measured +0.018 Hz (lower fold, where the branch bends fast) and -0.0007 Hz (upper);
    # tolerance 0.03 Hz: above both, well below the 0.16 Hz of a sweep's jump bisection
    from gyroval.rom.continuation import periodic_orbit
    from gyroval.rom.continuation.newton_krylov import floquet_multipliers_arnoldi, flow_period_map
    from gyroval.rom.frc import gyroscope_problem
    from gyroval.rom.simulate import orbit_extrema

    rom, curve = rom_curve
    problem = gyroscope_problem(rom)
    plan = compare.fold_probes(curve)
    assert len(plan) == 2
    for fp in plan:
        assert [f for f, _ in fp["probes"]] == pytest.approx(
            [fp["fold"]["freq_hz"] + s * o for s, o in zip((np.sign(fp["probes"][0][0] - fp["fold"]["freq_hz"]),) * 2,
                                                           compare.FOLD_PROBE_OFFSETS_HZ)])
        amp, mu, freq = [], [], []
        for f, guesses in fp["probes"]:
            par = rom.par(f, 1.0)
            for g in guesses:
                x = periodic_orbit(problem, par, x_guess=np.asarray(g))
                e = orbit_extrema(rom, x, par)
                m, _ = floquet_multipliers_arnoldi(flow_period_map(problem, par), x, 4, 4)
                amp.append(e["q_max"] - e["q_min"])
                mu.append(float(np.max(np.abs(m))))
                freq.append(f)
        # the two guesses land on the two sides of the fold: one stable, one unstable orbit
        assert sorted(m < 1 for m in mu) == [False, False, True, True]
        r = compare.fold_from_orbits(amp, mu, freq)
        sp = fp["fold"]
        assert r["freq_hz"] == pytest.approx(sp["freq_hz"], abs=0.03)
        assert r["q_pp"] == pytest.approx(sp["q_max"] - sp["q_min"], rel=5e-3)
