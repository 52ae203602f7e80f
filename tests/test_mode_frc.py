"""Per-N re-scoring of one report's FEM results (validation.mode_frc)."""

from pathlib import Path

import numpy as np
import pytest

from gyroval.rom.continuation import periodic_orbit
from gyroval.rom.frc import gyroscope_problem
from gyroval.rom.frequencies import linear_frequencies
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams, default_params
from gyroval.rom.simulate import orbit_extrema
from gyroval.rom.statics import static_equilibrium
from gyroval.validation.cli import main
from gyroval.validation.tasks.rom import embed_state
from gyroval.validation.report.mode_counts import metric_name, per_mode
from gyroval.validation.baseline import compare_to_baseline
from gyroval.validation.report.metrics_file import load_json
from gyroval.validation.report.rescore import rom_metrics_against_baseline
from gyroval.validation.report.mode_counts import mode_metrics

P = default_params()


def test_embed_state_keeps_the_coordinates_it_shares():
    x3 = np.arange(1.0, 13.0)   # (p, q, a2, a3, b2, b3, p', q', a2', a3', b2', b3')
    assert list(embed_state(x3, 1)) == [1.0, 2.0, 7.0, 8.0]
    assert list(embed_state(x3, 2)) == [1.0, 2.0, 3.0, 5.0, 7.0, 8.0, 9.0, 11.0]
    assert list(embed_state(embed_state(x3, 2), 3)) == [1, 2, 3, 0, 5, 0, 7, 8, 9, 0, 11, 0]
    assert list(embed_state(x3, 3)) == list(x3)


@pytest.fixture(scope="module")
def reference():
    return _reference()


def _reference():
    """A report's FEM results replaced by the 3-mode ROM's own values (the report's ROM: N = 1):
    the 3-mode ROM must then score 0 and N = 1 its truncation error against N = 3."""
    rom1, rom3 = GyroscopeROM(P), GyroscopeROM(P, n_modes=3)
    lin = {"rows": []}
    for v in (0.0, 20.0):
        p = P.replace(omega_rad_s=0.0, v_dc_v=v)
        f = linear_frequencies(p, GyroscopeROM(p, n_modes=3))
        lin["rows"].append({"omega_rad_s": 0.0, "v_dc_v": v, "fem_sense_hz": f["sense_hz"],
                            "fem_drive_hz": f["drive_hz"], "method": "eigen"})
    stat = {"rows": [{"v_dc_v": v, "fem_sense_deflection_m": static_equilibrium(rom3.at_operating_point(v_dc_v=v)).sense.deflection_m}
                     for v in (10.0, 30.0)], "fem_pullin_v": static_equilibrium(rom3).pullin_voltage_v}
    fem_lin = linear_frequencies(P, rom3)["drive_hz"]
    checks = []
    for f in (0.99 * fem_lin, 1.01 * fem_lin):   # 0.1 V, linear regime, single orbits
        par1, par3 = rom1.par(f, 0.1), rom3.par(f, 0.1)
        x1 = periodic_orbit(gyroscope_problem(rom1), par1)
        x3 = periodic_orbit(gyroscope_problem(rom3), par3, x_guess=embed_state(x1, 3))
        checks.append({"vac_v": 0.1, "freq_hz": f, "role": "arclength", "rom_stable": True, "fem_outcome": "converged",
                       "fem_residual": 1e-9, "rom_x0": list(x1),
                       **{f"fem_{k}": v for k, v in orbit_extrema(rom3, x3, par3).items()}})
    frc = {"curves": [], "checks": checks, "fem_linear_drive_hz": fem_lin, "folds": []}
    return per_mode(P, (1, 3), lin, stat, frc)


def test_the_reference_rom_scores_zero_and_single_mode_its_truncation(reference):
    by = {metric_name(r): r for r in reference["rows"]}
    # N = 3 against its own numbers: zero to the Newton and quadrature tolerances (1e-9)
    for name, r in by.items():
        if r["modes"] == 3:
            assert abs(r["error"]) < 1e-9, name
    # N = 1 against N = 3, the truncation (measured): pull-in +1.11e-3, CoM deflection -2.3e-3 at
    # 10 V, first frequency at 20 V +2.4e-5 (0 at V = 0: both exact), orbit extrema at 0.1 V
    # 4.3e-4 of the orbit scale at equal frequency, 4.3e-4 at equal detuning -- the target's
    # ~4e-4 ROM-FEM floor of the single-mode ROM, here between ROMs alone; bands of 2x
    assert 5e-4 < by["modes.N1.static.pullin_rel_diff"]["error"] < 2e-3
    assert -4e-3 < by["modes.N1.static.sense_deflection_rel_diff.vdc10"]["error"] < -1e-3
    assert 1.2e-5 < by["modes.N1.linear.sense_rel_diff.omega0_vdc20"]["error"] < 5e-5
    assert abs(by["modes.N1.linear.sense_rel_diff.omega0_vdc0"]["error"]) < 1e-11
    for mode in ("abs_freq", "detuning"):
        assert 2e-4 < by[f"modes.N1.frc.max_rel_err.{mode}.vac0.1"]["error"] < 9e-4
    m = mode_metrics(reference)
    assert set(m) == set(by) and all(v["kind"] == "error" for v in m.values())


@pytest.mark.parametrize("argv", [["report", "--modes", "0"], ["report", "--modes", "1", "1"],
                                  ["modes-study", "--frc", "--no-fem", "--out", "X"],
                                  ["modes-study", "--frc", "--modes", "2", "--out", "X"]])
def test_mode_count_usage_errors(capsys, tmp_path, argv):
    argv = [str(tmp_path / a) if a == "X" else a for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert "--modes" in err or "--frc" in err
    assert len(err.strip().splitlines()) == 1


MODES_BASELINE = Path(__file__).resolve().parents[1] / "validation" / "baselines" / "modes.json"


@pytest.mark.slow   # ~40 s of CPU: every check point's orbit per N and the N = 2, 3 FRCs at 1 V
def test_shipped_modes_baseline_passes_and_guards_every_mode_count():
    # `gyroval regress --baseline validation/baselines/modes.json`: the ROM side (N = 1 and the
    # per-N errors for N = 1, 2, 3) recomputed against the baseline's stored FEM results
    base = load_json(str(MODES_BASELINE), "--baseline")
    assert base["modes"] == [1, 2, 3] and base["settings"]["elements"] == 4
    ok = compare_to_baseline(rom_metrics_against_baseline(base), base)
    assert not ok["worse"] and not ok["missing"]
    for n in (1, 2, 3):   # every per-N FRC error is checked: extrema at both levels, both folds
        names = [k for k in ok["checked"] if k.startswith(f"modes.N{n}.frc.")]
        assert len(names) == 8, names


def test_a_regressed_higher_mode_rom_fails_its_per_n_metrics(monkeypatch):
    # the drive stiffness of the N >= 2 ROMs +0.1 % (their frequencies move 5e-4, 100x the N = 3
    # error): the per-N frequency metrics of N = 2, 3 must regress, N = 1's must not
    import gyroval.validation.report.mode_counts as mf

    base = load_json(str(MODES_BASELINE), "--baseline")
    real = mf.GyroscopeROM

    def regressed(params, n_modes=1):
        rom = real(params, n_modes=n_modes)
        return rom if n_modes == 1 else rom.with_coefficients(k_q=rom.coeffs.k_q * 1.001)
    monkeypatch.setattr(mf, "GyroscopeROM", regressed)
    ref = base["reference"]
    per = per_mode(DeviceParams.from_dict(base["device"]), base["modes"], ref["linear"], ref["static"],
                   {"checks": [], "folds": [], "fem_linear_drive_hz": ref["fem_linear_drive_hz"]})
    worse = {w["metric"] for w in compare_to_baseline({"metrics": mode_metrics(per)}, base)["worse"]}
    assert {"modes.N2.linear.drive_rel_diff.omega0_vdc10", "modes.N3.linear.drive_rel_diff.omega0_vdc10"} <= worse
    assert not any(w.startswith("modes.N1.") for w in worse)


def test_report_of_a_two_mode_rom_starts_the_fem_from_it(tmp_path):
    # `report --modes 2` on miniature settings (2 elements, mesh error 2e-5; 120 steps per
    # period, 40 periods; no model-form section): the FEM runs start from the 2-mode ROM orbits
    # (their higher modal coordinates in the task input)
    from gyroval.validation.report.run import Report
    from gyroval.validation.report.settings import ReportSettings

    MINI = ReportSettings(vacs=(0.1,), points=3, elements=2, steps_per_period=120, steady_rtol=1e-3, max_periods=40,
                          static_vdcs=(10.0,), modes_vdcs=(0.0, 10.0), convergence_elements=(2, 4), ringdown=False,
                          quick=True, solid=False)
    metrics = Report(DeviceParams(), MINI, tmp_path, workers=1, progress=False, modes=(2,)).run()
    m = metrics["metrics"]
    assert metrics["modes"] == [2]
    checks = metrics["reference"]["frc_checks"]
    assert all(len(c["rom_x0"]) == 8 for c in checks)        # the 2-mode ROM's states
    # as from the single-mode start (measured): 2 of 3 converge to 1e-8; at 35.9 kHz the solve
    # stalls at 2e-8 .. 4e-8, the noise of MINI's 120 steps per period, for N = 1 as for N = 2
    assert m["frc.fem_orbits_converged.vac0.1"]["value"] >= 2
    assert all(c["fem_residual"] < 1e-7 for c in checks)
    # static CoM deflection at 10 V: the cubic Hermite beam is exact for a tip force and moment, so
    # the FEM has no mesh error here and the ROM's truncation shows: N = 1 -2.3e-3, N = 2 -4.9e-5
    # (measured here: -4.9e-5; the single-mode report -2.3e-3); 2e-4 separates them
    assert abs(m["static.sense_deflection_rel_diff.vdc10"]["value"]) < 2e-4
    # its baseline (8-entry ROM states) loads, and regress recomputes it with the 2-mode ROM
    import json

    from gyroval.validation.jsonutil import jsonable
    from gyroval.validation.baseline import make_baseline

    base = make_baseline(json.loads(json.dumps(jsonable(metrics))))   # as read from metrics.json
    again = compare_to_baseline(rom_metrics_against_baseline(base), base)
    assert not again["worse"] and not again["missing"] and "static.sense_deflection_rel_diff.vdc10" in again["checked"]


def test_report_markdown_has_the_per_mode_table():
    # render_modes lays out validation.mode_frc.per_mode's rows as quantity x N; a synthetic
    # two-quantity input checks names, signs and the floor column without a report run
    from gyroval.validation.report.mode_counts import render_modes

    per = {"modes": [1, 3], "rows": [
        {"quantity": "frc.max_rel_err.detuning", "modes": 1, "vac_v": 0.1, "error": 4.37e-4, "floor": 4.8e-8},
        {"quantity": "frc.max_rel_err.detuning", "modes": 3, "vac_v": 0.1, "error": 6.95e-5, "floor": 4.8e-8},
        {"quantity": "static.pullin_rel_diff", "modes": 1, "error": 1.1e-3, "floor": None},
        {"quantity": "static.pullin_rel_diff", "modes": 3, "error": -8.3e-6, "floor": None}]}
    text = "\n".join(render_modes(per))
    assert "| quantity | N = 1 | N = 3 | floor |" in text
    assert "| frc.max_rel_err.detuning.vac0.1 | +4.37e-04 | +6.95e-05 | 4.8e-08 |" in text
    assert "| static.pullin_rel_diff | +1.10e-03 | -8.30e-06 | — |" in text
    assert render_modes({"modes": [1], "rows": []}) == [] and render_modes(None) == []
