"""FEM frequency-response continuation (fem.frc, Newton-Picard through the one driver) and
`gyroval frc --model fem`."""

import dataclasses
import json
import subprocess
import sys

import numpy as np
import pytest

from gyroval.fem import modes
from gyroval.fem.frc import N_DOMINANT, fem_frequency_response
from gyroval.rom.frequencies import linear_frequencies
from gyroval.rom.params import DeviceParams

ROM_UPPER_FOLD_HZ = 34683.1386   # ROM fold at 1 V (tests/test_frc.py, collocation)


@pytest.mark.slow
def test_fem_fold_two_elements_against_rom():
    """2 elements, 300 steps per period, 1 V, through the upper fold of the lower branch:
    one fold, within 1.5 Hz of the ROM's at equal detuning (f x f_lin,ROM / f_lin,FEM at
    Omega = 0 about V_DC; the 2-element beam and the single-mode ROM differ in their nonlinear
    coefficients by ~1e-3 of the 36 Hz bistable width per mode shape error, measured: the
    8-element FEM jumps +0.19 Hz from the ROM folds); stable before, unstable after, the leading
    multiplier through 1 (|mu - 1| < 2e-3 at the fold: central differences, step 1e-4)."""
    p = DeviceParams()
    c = fem_frequency_response(*p.replace(v_ac_v=1.0).parts, n_elements=2, steps_per_period=300, freq_min_hz=34675.0,
                               freq_max_hz=34690.0, max_step_hz=1.0, max_points=150)
    assert c.stop_reason == "parameter bound reached", c.stop_reason
    folds = c.folds()
    assert len(folds) >= 1
    ratio = linear_frequencies(dataclasses.replace(p, omega_rad_s=0.0))["drive_hz"] / modes(*p.parts, 2).drive_hz
    f_fold = folds[0]["freq_hz"]
    assert abs(f_fold * ratio - ROM_UPPER_FOLD_HZ) < 1.5
    assert c.points[0].stable and not c.points[-1].stable
    mu = folds[0]["multipliers"][0]
    assert abs(complex(*mu) - 1.0) < 2e-3
    lead = np.array([abs(complex(*pt.multipliers[0])) for pt in c.points])
    assert lead[0] < 1.0 < lead[-1]


@pytest.mark.slow
def test_cli_frc_fem_two_elements(tmp_path):
    """`gyroval frc --model fem --elements 2` over 34 560-34 600 Hz (below the bistable band:
    one stable branch): the ROM's JSON schema, every point stable with N_DOMINANT = 8
    multipliers of modulus < 1, no fold, and the FEM amplitude within 5 % of the ROM's at equal frequency (2 elements
    vs the single-mode ROM off resonance: the linear drive frequencies differ by ~0.1 %, which
    moves the response on this flank by a few %)."""
    out = tmp_path / "frc"
    r = subprocess.run([sys.executable, "-m", "gyroval.validation.cli", "frc", "--model", "fem", "--elements", "2",
                        "--vac", "1", "--freq-min-hz", "34560", "--freq-max-hz", "34600", "--out", str(out)],
                       capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    data = json.loads((out / "frc.json").read_text())
    assert data["model"] == "fem" and data["elements"] == 2
    (curve,) = data["curves"]
    assert curve["stop_reason"] == "parameter bound reached"
    pts = curve["points"]
    assert len(pts) >= 10   # at least (range / 30) steps: fem.frc.MIN_POINTS
    assert all(pt["stable"] for pt in pts)
    assert all(len(pt["multipliers"]) == N_DOMINANT and max(np.hypot(*m) for m in pt["multipliers"]) < 1 for pt in pts)
    assert not [sp for sp in curve["special_points"] if sp["type"] == "fold"]
    rom = data["rom_curves"][0]["points"]
    f_rom = np.array([pt["freq_hz"] for pt in rom])
    q_rom = np.array([pt["q_max"] for pt in rom])
    for pt in pts:
        assert abs(pt["q_max"] / np.interp(pt["freq_hz"], f_rom, q_rom) - 1) < 0.05
    assert (out / "frc.png").stat().st_size > 0 and (out / "frc_vac1.csv").exists()


@pytest.mark.slow
def test_fem_fold_continuation_matches_the_frc_fold():
    """fem.frc.fem_fold (short continuation from the ROM orbit 0.5 Hz before the ROM's upper
    fold, at equal detuning) against the fold of an FEM FRC started elsewhere (34 683.5 Hz,
    from the ROM's lower orbit there): 2 elements, 300 steps, 1 V. Same map, different starts
    and paths: the two fold events agree to their location tolerance plus the map's noise
    (measured 34 683.97603 by fem_fold, 34 683.976 by the FRC of test_fem_fold_two_elements_against_rom;
    tolerance 2e-3 Hz); the multiplier at the fold is 1 to 1e-4 (central differences)."""
    from gyroval.fem.frc import fem_fold, rom_fold_starts
    from gyroval.fem.orbit import rom_state_of
    from gyroval.rom.model import GyroscopeROM

    p = DeviceParams()
    rom = GyroscopeROM(p)
    ratio = linear_frequencies(dataclasses.replace(p, omega_rad_s=0.0))["drive_hz"] / modes(*p.parts, 2).drive_hz
    st = next(s for s in rom_fold_starts(rom, 1.0) if abs(s["rom_fold_hz"] - ROM_UPPER_FOLD_HZ) < 0.01)
    assert st["band_side"] == -1 and st["rom_mu"] < 1.0
    r = fem_fold(*p.replace(v_ac_v=1.0).parts, st["rom_start_hz"] / ratio, rom_state_of(rom, st["x_rom"]), -1,
                 n_elements=2,
                 steps_per_period=300)
    assert r["outcome"] == "fold", r
    assert abs(r["mu_max"] - 1.0) < 1e-4
    # start below the ROM's fold, where its lower orbit (the branch that folds) exists
    c = fem_frequency_response(*p.replace(v_ac_v=1.0).parts, n_elements=2, steps_per_period=300, freq_min_hz=34682.0,
                               freq_max_hz=34684.5, max_step_hz=0.5, max_points=80)
    folds = c.folds()
    assert folds, c.stop_reason
    assert abs(folds[0]["freq_hz"] - r["freq_hz"]) < 2e-3, (folds[0]["freq_hz"], r["freq_hz"])
    # the sense amplitude at the fold (p_pp): the same fold's on both paths, to the q_pp's level
    # (a 2e-3 Hz fold location moves the extrema by ~1e-4 relative next to the fold)
    assert r["p_pp"] == pytest.approx(folds[0]["p_max"] - folds[0]["p_min"], rel=1e-3)
    assert r["q_pp"] == pytest.approx(folds[0]["q_max"] - folds[0]["q_min"], rel=1e-3)
