"""Beam-element convergence of the nonlinear response (fem.fold_convergence): the rate fit on
a known power law, the FEM peak drive amplitude on 2 and 4 elements against the ROM's (fast),
and the fold study's rate (slow)."""

import math

import pytest

from gyroval.fem.fold_convergence import FoldRow, fold_rates, fold_study, rom_peak
from gyroval.fem.orbit import RomOrbitFinder
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams


def _row(n, f1, f2, a):
    return FoldRow(n, 600, f1, f2, 0.8, 0.55, a, 34655.0, 1.0, 0, 0.0)


def test_rates_recover_a_known_power_law():
    """Errors C h^4 and C h^2 against the finest mesh (the finest's own error subtracted): the
    fitted slope is exact only if the reference is exact, so the values are built from the
    finest one plus the power law; rate to 1e-9 (round-off)."""
    rows = [_row(n, 34647.0 + 3.0 / n**4, 34683.0 - 2.0 / n**2, 0.426 + 1e-3 / n**4) for n in (2, 4, 8)]
    rows.append(_row(16, 34647.0, 34683.0, 0.426))
    rt = fold_rates(rows)
    assert abs(rt["fold1_hz"]["rate"] - 4.0) < 1e-9
    assert abs(rt["fold2_hz"]["rate"] - 2.0) < 1e-9
    assert abs(rt["peak_drive_amplitude"]["rate"] - 4.0) < 1e-9
    assert rt["fold1_hz"]["reference_elements"] == 16


@pytest.mark.slow
def test_peak_drive_amplitude_on_2_and_4_elements_against_the_rom():
    """Slow (FEM continuations on two meshes: a mesh study). Peak drive amplitude at 1 V, 300 steps per period (common to both meshes). Against the
    ROM's peak: FEM-ROM differences of orbit extrema are 1e-4 .. 1e-3 of the amplitude (report,
    docs/validation.md): tolerance 2e-3 relative. 2 vs 4 elements: the 2-element mesh error of
    the first frequency is 2e-5 and the amplitude is taken at equal detuning, so the meshes
    agree to far better than the model difference (measured 1.6e-5 / 0.426 at 600 steps):
    tolerance 2e-4 relative. The peak frequencies lie within 1 Hz of the ROM's (the probes'
    span; the amplitude is flat there)."""
    p = DeviceParams()
    f_rom, a_rom = rom_peak(RomOrbitFinder(GyroscopeROM(p)), 1.0)
    rows = fold_study(*p.replace(v_ac_v=1.0).parts, (2, 4), steps_per_period=300, folds=False)
    for r in rows:
        assert r.fold1_hz is None and r.fold2_hz is None
        assert abs(r.peak_drive_amplitude / a_rom - 1) <= 2e-3, (r, a_rom)
        assert abs(r.peak_freq_hz * r.freq_ratio_rom_over_fem - f_rom) <= 1.0, (r, f_rom)
    assert abs(rows[0].peak_drive_amplitude / rows[1].peak_drive_amplitude - 1) <= 2e-4


@pytest.mark.slow
def test_fold_study_rate_on_2_4_8_16_elements():
    """The study (~20 min on 2 shared cores): folds and peak drive amplitude at 1 V on
    2, 4, 8, 16 elements, 600 steps. The cable's first frequencies converge at h^4 (Hermite
    cubics, docs/fem-model.md, fem.convergence); a fold frequency is a first frequency shifted
    by the nonlinearity, so its mesh error converges at that rate: fitted rate in [3, 5]
    (tolerance 1: three meshes, the finest taken as exact; measured 4.22 / 4.07). Target (issue
    10): the 8-element folds within 0.01 Hz of the 16-element ones (measured 0.0031 / 0.0032 Hz)."""
    rows = fold_study(*DeviceParams().replace(v_ac_v=1.0).parts, (2, 4, 8, 16), steps_per_period=600)
    rt = fold_rates(rows)
    for key in ("fold1_hz", "fold2_hz"):
        assert rt[key]["rate"] is not None and 3.0 <= rt[key]["rate"] <= 5.0, rt
        assert abs(rt[key]["errors"]["8"]) <= 0.01, rt
    assert all(r.peak_drive_amplitude is not None and math.isfinite(r.peak_drive_amplitude) for r in rows)
