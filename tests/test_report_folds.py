"""The report's FEM-fold fit (validation.scoring.folds: fold_probes / fold_from_orbits) on closed
forms and on the ROM, whose continuation locates its folds independently (rom.frc)."""

import numpy as np
import pytest

from gyroval.validation.scoring import folds as compare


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


def test_fold_vertex_recovers_a_parabolic_fold_and_refuses_an_extrapolated_one():
    # f(a) = f* - c (a - a*)^2 is the fit's model: the vertex comes back to rounding
    f_star, a_star, c = 25931.82, 0.1138, 2.0e4
    a = np.array([0.1087, 0.1101, 0.1115, 0.1161, 0.1175, 0.1190])
    r = compare.fold_vertex(a, f_star - c * (a - a_star) ** 2)
    assert r["freq_hz"] == pytest.approx(f_star, abs=1e-8)
    assert r["q_pp"] == pytest.approx(a_star, abs=1e-12)
    # orbits on one side only, vertex beyond them: no fold rather than an extrapolated number
    assert compare.fold_vertex(a[:3], f_star - c * (a[:3] - 0.2) ** 2) is None
    assert compare.fold_vertex(a[:2], f_star - c * (a[:2] - a_star) ** 2) is None
    # non-finite orbits (a failed solve) are dropped, never fitted: two finite ones left, no fold
    f = f_star - c * (a - a_star) ** 2
    assert compare.fold_vertex([a[0], np.nan, a[2], a[3]], [f[0], f[1], np.inf, f[3]]) is None


def test_fold_vertex_uses_no_multipliers():
    # the envelope's case that made the multiplier crossing flip between runs (V_DC 35.6 V,
    # v_ac 0.105 V): on the stable side the leading |mu| is a complex pair at 0.97891 whose three
    # values differ by 2e-6 (Arnoldi round-off), so the orbit "nearest mu = 1" changes with it and
    # the crossing's amplitude jumps by 2.5e-3; the vertex depends on amplitudes and frequencies only
    a = [0.1087065, 0.1101185, 0.1115221, 0.1160923, 0.1175417, 0.1190223]
    f = [25930.7385, 25931.3385, 25931.7385, 25931.7385, 25931.3385, 25930.7385]
    run1 = compare.fold_from_orbits(a, [0.9789114, 0.9789089, 0.9789110, 1.0102, 1.0151, 1.0195], f)
    run2 = compare.fold_from_orbits(a, [0.9789101, 0.9789096, 0.9789112, 1.0102, 1.0151, 1.0195], f)
    assert abs(run1["q_pp"] / run2["q_pp"] - 1) > 1e-3  # the old estimate's sensitivity, as measured
    v = compare.fold_vertex(a, f)
    assert a[2] < v["q_pp"] < a[3]  # between the last stable and the first unstable orbit


def test_corrected_fold_cancels_the_fits_cubic_error():
    # ROM and FEM curves of the same shape, f = F - c (a - A)^2 + d (a - A)^3, folds (F, A) apart
    # by the FEM-ROM differences of the envelope (0.5 Hz, 1e-3 in amplitude), probes at the same
    # amplitude offsets: the vertex alone is off by the cubic term; corrected by the ROM's own
    # error (the same offset in f and in a for curves of one shape) it is exact to rounding
    from gyroval.validation.envelope.fem_points import corrected_fold

    c, d, offsets = 2.0e4, 1.0e5, np.array([-0.0051, -0.0037, -0.0023, 0.0023, 0.0037, 0.0052])

    def curve(F, A):
        a = A + offsets
        return a, F - c * (a - A) ** 2 + d * (a - A) ** 3

    a_r, f_r = curve(25931.82, 0.1138)
    a_f, f_f = curve(25932.32, 0.1138 * 1.001)
    raw = compare.fold_vertex(a_f, f_f)
    # the uncorrected vertex is off by ~5e-4 in a, as the fit on ROM orbits measured (3-8e-4)
    assert abs(raw["q_pp"] / (0.1138 * 1.001) - 1) > 1e-4
    probes = [{"q_pp": x, "freq_hz": y} for x, y in zip(a_r, f_r)]
    fold = corrected_fold(a_f, f_f, probes, {"freq_hz": 25931.82, "q_pp": 0.1138})
    assert fold["freq_hz"] == pytest.approx(25932.32, abs=1e-7)
    assert fold["q_pp"] == pytest.approx(0.1138 * 1.001, rel=1e-9)
    # the ROM's own fit undefined (two probes): no corrected fold rather than the raw vertex
    assert corrected_fold(a_f, f_f, probes[:2], {"freq_hz": 25931.82, "q_pp": 0.1138}) is None
