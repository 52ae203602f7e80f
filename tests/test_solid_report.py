"""The report's model-form section (validation/report/solid.py) and the solid-calibrated ROM
(rom/calibration.py): physical values with stated tolerances, on coarse solids against the beam
values stored in the shipped default baseline (so no beam FEM runs here)."""

import copy
import json
import os
from pathlib import Path

import numpy as np
import pytest

from gyroval.rom.calibration import Calibration, calibrated_rom
from gyroval.rom.errors import UsageError
from gyroval.rom.interface import RomModel
from gyroval.rom.params import default_params

ROOT = Path(__file__).resolve().parents[1]
BASELINE = json.loads((ROOT / "validation" / "baselines" / "default.json").read_text())
#: the converged solid against the exact beam (docs/solid-model.md): beam/solid - 1 at rest
MODEL_FORM_SENSE, MODEL_FORM_DRIVE = 35179.036 / 35185.0869 - 1, 35187.691 / 35192.2756 - 1
#: the p = 2, 3-layer, 5 um solid's first-frequency error against the converged one (docs table:
#: 35 188.1651 / 35 195.3931 Hz), and Netgen's run-to-run scatter at that setting (0.03 Hz, 1e-6)
P2_MESH_SENSE, P2_MESH_DRIVE, NETGEN_SCATTER = 35188.1651 / 35185.0869 - 1, 35195.3931 / 35192.2756 - 1, 1e-6


def _rom_values(p):
    m = RomModel(p.device)
    op = p.operating.replace(omega_rad_s=0.0)
    return m, m.frequencies(op.replace(v_dc_v=0.0)), m.frequencies(op)


def test_calibration_on_the_roms_own_frequencies_is_the_rom():
    # C1-C4 invert the single-mode ROM's (S1, F1): fitted to its own frequencies at 0 and 10 V
    # they return its k, m, c (to the rounding of the frequencies, amplified 1/r ~ 50x)
    p = default_params()
    m, f0, fv = _rom_values(p)
    rom = calibrated_rom(p, Calibration(f0.sense_hz, f0.drive_hz, fv.sense_hz, fv.drive_hz, p.v_dc_v))
    base = m._base.coeffs
    for k in ("k_p", "k_q", "m_p", "m_q", "c_p", "c_q"):
        assert getattr(rom.coeffs, k) == pytest.approx(getattr(base, k), rel=1e-9), k


def test_calibration_reproduces_what_it_is_fitted_to():
    # arbitrary target frequencies (+2e-4, +1e-4 at rest; 10 V softened 1 % less): the
    # calibrated ROM meets them to 1e-10 (the fit is exact), the default ROM is unchanged
    p = default_params()
    _, f0, fv = _rom_values(p)
    target = Calibration(f0.sense_hz * 1.0002, f0.drive_hz * 1.0001, fv.sense_hz * 1.0004, fv.drive_hz * 1.0003,
                         p.v_dc_v)
    cal = RomModel.of_rom(calibrated_rom(p, target))
    op = p.operating.replace(omega_rad_s=0.0)
    a, b = cal.frequencies(op.replace(v_dc_v=0.0)), cal.frequencies(op)
    for got, want in ((a.sense_hz, target.sense_hz), (a.drive_hz, target.drive_hz),
                      (b.sense_hz, target.sense_biased_hz), (b.drive_hz, target.drive_biased_hz)):
        assert got == pytest.approx(want, rel=1e-10)
    assert RomModel(p.device).frequencies(op).sense_hz == pytest.approx(fv.sense_hz, rel=1e-15)


@pytest.mark.parametrize("bad", [dict(sense_biased_hz=40000.0), dict(drive_hz=float("nan")), dict(v_dc_v=0.0)])
def test_calibration_rejects_what_has_no_rom(bad):
    p = default_params()
    _, f0, fv = _rom_values(p)
    kw = dict(sense_hz=f0.sense_hz, drive_hz=f0.drive_hz, sense_biased_hz=fv.sense_hz, drive_biased_hz=fv.drive_hz,
              v_dc_v=p.v_dc_v) | bad
    with pytest.raises(UsageError):
        calibrated_rom(p, Calibration(**kw))


@pytest.fixture(scope="module")
def coarse_section(tmp_path_factory):
    """The section on the p = 2, 3-layer, 5 um solid with 2 clamped modes at two 1 V check points
    (one task: one basis), against the default baseline's stored beam values."""
    pytest.importorskip("ngsolve")
    from gyroval.validation.report.run import Report
    from gyroval.validation.report.settings import ReportSettings

    from gyroval.rom.frc import FrcOptions, frequency_response

    ref = BASELINE["reference"]
    checks = [r for r in ref["frc_checks"] if r["vac_v"] == 1.0 and r["role"] in ("bistable-lower", "bistable-upper")]
    s = ReportSettings(solid_order=2)
    r = Report(default_params(), s, tmp_path_factory.mktemp("solid"), workers=1, progress=False)
    r.rom_curves[1.0] = frequency_response(r.rom, 1.0, FrcOptions())   # the ROM folds the section starts from
    frc = {"checks": checks, "fem_linear_drive_hz": ref["fem_linear_drive_hz"], "folds": ref["fem_folds"]}
    xdg, saved = tmp_path_factory.mktemp("xdg"), os.environ.get("XDG_CACHE_HOME")
    os.environ["XDG_CACHE_HOME"] = str(xdg)   # the section's basis cache (solid_basis_cache), here
    try:
        section = r.solid(copy.deepcopy(ref["linear"]), copy.deepcopy(ref["static"]), frc)
    finally:
        if saved is None:
            os.environ.pop("XDG_CACHE_HOME")
        else:
            os.environ["XDG_CACHE_HOME"] = saved
    return section, checks, xdg


def test_section_stores_its_basis_in_the_basis_cache(coarse_section):
    """solid_basis_cache (default True): the section's task built its basis into the user's basis
    cache, one checksummed entry under $XDG_CACHE_HOME/gyroval/solid (fem.solid.basis_cache)."""
    from gyroval.validation.report.settings import ReportSettings

    entries = list((coarse_section[2] / "gyroval" / "solid").glob("basis-*.npz"))
    assert ReportSettings().solid_basis_cache is True
    assert len(entries) == 1, entries


def test_section_model_form_is_the_convergence_studys(coarse_section):
    """The section's beam-vs-solid frequency difference at rest is the converged solid's
    (-1.72e-4 sense, -1.30e-4 drive) shifted by this setting's mesh error from the convergence
    table, to Netgen's scatter; the stated mesh error is that error."""
    sol, _, _ = coarse_section
    rows = {r["tag"]: r for r in sol["rows"]}
    mf_s = rows["sense_hz.omega0_vdc0"]["errors"]["model_form"]
    mf_d = rows["drive_hz.omega0_vdc0"]["errors"]["model_form"]
    assert abs(mf_s - (MODEL_FORM_SENSE - P2_MESH_SENSE)) < 2 * NETGEN_SCATTER
    assert abs(mf_d - (MODEL_FORM_DRIVE - P2_MESH_DRIVE)) < 2 * NETGEN_SCATTER
    assert sol["mesh"]["freq_rel"] == pytest.approx(max(P2_MESH_SENSE, P2_MESH_DRIVE), abs=NETGEN_SCATTER)
    # the ROM's truncation against the beam at rest is the beam's mesh error (1e-7): far below
    assert abs(rows["sense_hz.omega0_vdc0"]["errors"]["truncation"]) < 2e-7


def test_section_calibrated_rom_removes_the_frequency_model_form(coarse_section):
    """Fitted rows to 1e-9; predicted: the 5 V frequencies to 1e-6 and the gyroscopic pair at
    100 rad/s to 2e-6 (the fit's structure holds), the orbits at the two bistable check points
    within 3e-3 of the solid's scale where the default ROM is >= 1e-2 off (model form at equal
    frequency); the statics it does not fix: its deflections stay >= 5e-4 from the solid's."""
    sol, _, _ = coarse_section
    rows = {r["tag"]: r for r in sol["rows"]}
    for tag in ("sense_hz.omega0_vdc0", "drive_hz.omega0_vdc10"):
        assert abs(rows[tag]["errors"]["calibrated_vs_solid"]) < 1e-9
    for tag in ("sense_hz.omega0_vdc5", "drive_hz.omega0_vdc5"):
        assert abs(rows[tag]["errors"]["calibrated_vs_solid"]) < 1e-6
    for tag in ("sense_hz.omega100_vdc10", "drive_hz.omega100_vdc10"):
        assert abs(rows[tag]["errors"]["calibrated_vs_solid"]) < 2e-6
    for c in sol["checks"]:
        assert c["solid"]["outcome"] == "converged" and c["solid"]["residual"] <= 1e-8
        assert c["errors"]["calibrated_vs_solid"] < 3e-3 and c["errors"]["rom_vs_solid"] > 1e-2
        assert abs(c["mu_diff"]["calibrated_vs_solid"]) < 1e-4
    assert abs(rows["sense_deflection.vdc10"]["errors"]["calibrated_vs_solid"]) > 5e-4


def test_section_at_equal_detuning_removes_the_linear_offset(coarse_section):
    """Equal detuning (every model at the beam orbit's detuning from its own linear drive
    frequency) takes the solid's +2e-4 frequency offset out of the 1 V orbits: the beam-vs-solid
    extrema difference falls to <= 1/4 of the equal-frequency one at both bistable points
    (measured 4.7e-3 vs 6.1e-2, 2.4e-3 vs 1.8e-2); the ROM-vs-beam part is the FRC section's own
    equal-detuning orbit (the same ROM orbits reused: to 1e-12)."""
    from gyroval.validation.scoring.errors import extrema_errors

    sol, checks, _ = coarse_section
    for c, row in zip(sol["checks"], checks):
        assert c["solid_detuned"]["outcome"] == "converged" and c["solid_detuned"]["residual"] <= 1e-8
        assert c["errors_detuned"]["model_form"] <= 0.25 * c["errors"]["model_form"]
        beam = {k: row[f"fem_{k}"] for k in ("p_max", "p_min", "q_max", "q_min")}
        same = extrema_errors(row["rom_detuned"], beam)["max_rel"]   # relative to the reference's (beam's) scale
        assert c["errors_detuned"]["truncation"] == pytest.approx(same, abs=1e-12)


def test_section_folds_are_the_solids_and_the_calibration_moves_them(coarse_section):
    """Both 1 V folds: the solid's located fold has a real multiplier 1 (to 1e-4); the ROM's, by
    the same locator on its flow, is its continuation's fold (1e-3 Hz); the beam's is its fold
    continuation. At equal frequency the solid's folds lie above the beam's (it is stiffer:
    beam - solid < 0) and the solid-calibrated ROM's folds are nearer the solid's than the
    ROM's (the calibration removes the frequency offset; measured 2.1 / 0.37 Hz against 4.1 /
    6.7 Hz at this setting)."""
    sol, _, _ = coarse_section
    folds = sol["folds"]
    assert [fd["index"] for fd in folds] == [1, 2]
    rom_folds = {1: BASELINE["metrics"]["frc.rom_fold1_hz.vac1"]["value"],
                 2: BASELINE["metrics"]["frc.rom_fold2_hz.vac1"]["value"]}
    for fd in folds:
        assert fd["solid"]["outcome"] == "fold" and abs(fd["solid"]["mu_max"] - 1.0) <= 1e-4
        assert fd["hz"]["rom"] == pytest.approx(rom_folds[fd["index"]], abs=1e-3)
        assert fd["diff_hz"]["model_form"] < 0
        assert abs(fd["diff_hz"]["calibrated_vs_solid"]) < abs(fd["diff_hz"]["rom_vs_solid"])


def test_a_point_between_the_roms_fold_and_the_solids_is_beyond_the_solid_fold():
    """The report's lower near-fold point (34 647.765 Hz, 0.51 Hz inside the ROM's band above its
    fold at 34 647.259 Hz) lies below the solid's lower fold (34 648.437 Hz at the report's
    setting): the solid's upper branch has ended there, a non-converged solid orbit is named
    beyond-solid-fold (0.672 Hz past). A converged one keeps its outcome; so does a point more
    than 1 Hz outside the ROM's band (its ROM branch is another one) or on the band's side."""
    from gyroval.validation.report.solid_folds import name_beyond_solid_fold

    folds = [{"band_side": 1.0, "rom_fold_hz": 34647.259, "solid": {"freq_hz": 34648.437}},
             {"band_side": -1.0, "rom_fold_hz": 34683.139, "solid": {"freq_hz": 34687.070}}]
    pts = [(34647.765, "not-converged"), (34647.765, "converged"), (34645.0, "not-converged"),
           (34660.0, "not-converged"), (34684.0, "pull-in")]
    sol = {"vac_v": 1.0, "folds": folds, "checks": [{"freq_hz": f, "solid": {"outcome": o}} for f, o in pts]}
    name_beyond_solid_fold(sol)
    got = [(c["solid_outcome"], c["solid_beyond_fold_hz"]) for c in sol["checks"]]
    assert got[0][0] == "beyond-solid-fold" and got[0][1] == pytest.approx(0.672)
    assert [g[0] for g in got[1:]] == ["converged", "not-converged", "not-converged", "pull-in"]


def test_section_metrics_and_regress_rescore(coarse_section):
    """The solid.* metrics exist with the baseline format's kinds, and the regress re-score
    (the ROM side against the stored solid and beam values) gives back every value."""
    from gyroval.validation.report.solid import rescore_solid
    from gyroval.validation.report.solid_output import solid_metrics

    sol, checks, _ = coarse_section
    m = solid_metrics(sol)
    assert m["solid.sense_hz.omega0_vdc0.model_form"]["kind"] == "error"
    assert m["solid.frc.orbits_converged.vac1"]["value"] == 2
    assert all(v["kind"] in ("error", "value", "count", "cost") for v in m.values())
    again = solid_metrics(rescore_solid(default_params(), RomModel(default_params().device), copy.deepcopy(sol),
                                        checks))
    for k, v in m.items():
        if v["value"] is None:
            assert again[k]["value"] is None, k
        else:
            assert again[k]["value"] == pytest.approx(v["value"], rel=1e-6, abs=1e-9), k  # Arnoldi multipliers: rounding ~1e-12


def test_solid_gyroscopic_pair_is_linearised_about_the_static_state():
    """At Omega -> 0 the floating frame's linearised pair under 10 V equals the Omega = 0 eigen
    pair of the reduced tangent (to 1e-8: it is linearised about the static state, not about
    the undeformed one, which was 2.9e-4 high)."""
    pytest.importorskip("ngsolve")
    from gyroval.validation.models import model_for

    p = default_params()
    m = model_for("solid", p.device, mesh_size_m=5e-6, order=2, grading_levels=0, solid_modes=2)
    a = m.frequencies(p.operating.replace(omega_rad_s=0.0))
    b = m.frequencies(p.operating.replace(omega_rad_s=1e-3))
    assert b.sense_hz == pytest.approx(a.sense_hz, rel=1e-8)
    assert b.drive_hz == pytest.approx(a.drive_hz, rel=1e-8)
    assert np.isfinite(a.sense_hz)


def test_regress_recomputes_the_solid_metrics_of_a_baseline(coarse_section):
    """gyroval regress's ROM recompute (validation.report.rescore) carries a baseline's stored
    solid section: the solid.* metrics come back with the run's values (the ROM re-solved)."""
    from gyroval.validation.report.rescore import rom_metrics_against_baseline
    from gyroval.validation.report.solid_output import solid_metrics

    sol, checks, _ = coarse_section
    base = copy.deepcopy(BASELINE)
    base["reference"]["frc_checks"] = copy.deepcopy(checks)
    base["reference"]["solid"] = copy.deepcopy(sol)
    got = rom_metrics_against_baseline(base)["metrics"]
    for k, v in solid_metrics(sol).items():
        if v["value"] is not None:
            assert got[k]["value"] == pytest.approx(v["value"], rel=1e-5, abs=1e-9), k
