"""The report's verdict (validation.report.verdict) on the shipped quick baseline's FEM results
(no FEM run): its rows against the numbers they are made of, the interval rule within / outside /
undecided / missing, and the limiting source (the static deflection: truncation, -2.9e-3 with
one mode against < 1e-5 with three)."""

import json
import math
from pathlib import Path

import pytest

from gyroval.rom.params import DeviceParams
from gyroval.validation.models import model_for
from gyroval.validation.report.verdict import build_verdict, report_verdict, status, verdict_text

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def quick():
    base = json.loads((ROOT / "validation" / "baselines" / "quick.json").read_text())
    ref, params = base["reference"], DeviceParams.from_dict(base["device"])
    frc = {"checks": ref["frc_checks"], "folds": ref["fem_folds"],
           "rom_linear_drive_hz": model_for("rom", params.device).frequencies(params.operating).drive_hz}
    return base, frc, report_verdict(base, ref["linear"], ref["static"], ref["mesh"], frc)


def _rows(verdict, quantity):
    return [r for r in verdict["rows"] if r["quantity"] == quantity]


def test_the_interval_rule():
    # the true error lies in [|e| - r, |e| + r]: within only if all of it is, outside only if none is
    assert status(4e-4, 1e-5, 1e-3) == "within" and status(-9.95e-4, 1e-5, 1e-3) == "undecided"
    assert status(1.2e-3, 1e-4, 1e-3) == "outside" and status(1.05e-3, 1e-4, 1e-3) == "undecided"
    assert status(None, 1e-5, 1e-3) == "missing" and status(math.nan, 0.0, 1e-3) == "missing"


def test_rows_are_the_metrics_they_come_from(quick):
    base, frc, v = quick
    m = base["metrics"]
    assert v["tolerance"] == 1e-3   # the default (the quick baseline's settings predate the field)
    (defl,) = _rows(v, "static deflection (sense CoM)")
    assert defl["rom_error"] == m["static.sense_deflection_rel_diff.vdc30"]["value"]
    assert defl["fem_residual"] == pytest.approx(2 * m["mesh.residual_rel_error"]["value"])
    (pullin,) = _rows(v, "static pull-in voltage")
    assert pullin["rom_error"] == m["static.pullin_rel_diff"]["value"] and pullin["status"] == "outside"
    # the FRC rows' worst over the branches at 1 V is the metric over all stable points there
    frc1 = [r for r in _rows(v, "FRC extrema") if r["where"].startswith("v_ac = 1 V") and "unstable" not in r["where"]]
    assert {r["where"].split(", ")[1] for r in frc1} == {"single branch", "lower branch", "upper branch"}
    assert max(abs(r["rom_error"]) for r in frc1) == pytest.approx(m["frc.max_rel_err.detuning.vac1"]["value"])
    # the fold frequency as the envelope scores it: (ROM - FEM at equal detuning) / (f_fold - f_lin)
    fold = sorted(frc["folds"], key=lambda d: d["rom_fold_hz"])[0]
    c = fold["continuation"]
    shift = fold["rom_fold_hz"] - frc["rom_linear_drive_hz"]
    expect = (fold["rom_fold_hz"] - c["freq_hz"] * fold["freq_ratio_rom_over_fem"]) / shift
    assert _rows(v, "fold frequency (shift from f_lin)")[0]["rom_error"] == pytest.approx(expect, rel=1e-9)
    labels = _rows(v, "stability labels")
    assert [r["status"] for r in labels] == ["within", "within"] and all(r["rom_error"] == 0 for r in labels)


def test_the_limit_is_truncation_of_the_statics(quick):
    # the single-mode ROM's static CoM deflection is 0.23..0.29 % low (docs/rom-derivation.md sec. 6);
    # three modes per plane leave < 1e-5: the sentence names truncation and the cure
    _, _, v = quick
    (defl,) = _rows(v, "static deflection (sense CoM)")
    assert defl["rom_error"] == pytest.approx(-2.92e-3, abs=1e-4) and defl["status"] == "outside"
    assert defl["wider_modes"] == 3 and abs(defl["wider_error"]) < 1e-5
    assert v["limit"].startswith("What limits the ROM here: **truncation** — static deflection")
    assert "`--modes 3` brings it within 0.001" in v["limit"]
    assert sum(r["status"] == "within" for r in v["rows"]) == 15 and len(v["rows"]) == 18
    assert "verdict: 15 of 18 within tolerance 0.001" in verdict_text(v)
    # the upper fold's q_pp at the quick mesh: its error (~7.9e-4) and the direct fold solve's
    # location residual (~6.7e-4) straddle the tolerance, so the row cannot be decided
    (und,) = [r for r in v["rows"] if r["status"] == "undecided"]
    assert und["quantity"] == "fold amplitude q_pp" and und["residual_source"] == "fold location"
    assert abs(und["rom_error"]) < 1e-3 < abs(und["rom_error"]) + und["fem_residual"]


def test_a_missing_fem_value_is_missing_never_within(quick):
    base, frc, _ = quick
    ref = json.loads(json.dumps(base["reference"]))
    ref["static"]["fem_pullin_v"] = None
    ref["static"]["pullin_rel_diff"] = None
    v = build_verdict(base, ref["linear"], ref["static"], ref["mesh"], frc, 1e-3)
    assert {r["quantity"]: r["status"] for r in v["rows"]}["static pull-in voltage"] == "missing"
    assert "missing (not within tolerance)" in v["limit"]


def test_a_looser_tolerance_moves_the_verdict(quick):
    base, frc, _ = quick
    ref = base["reference"]
    v = build_verdict(base, ref["linear"], ref["static"], ref["mesh"], frc, 5e-3)
    assert all(r["status"] == "within" for r in v["rows"]), [r for r in v["rows"] if r["status"] != "within"]
    assert v["limit"].startswith("All within tolerance; the largest error relative to it:")


def test_model_form_sentence_quotes_the_solid_section_and_judges_against_the_tolerance():
    """The verdict's model-form sentence reads the solid section's metrics: the worst |ROM - solid|
    per quantity (frequencies: worst of sense and drive), the beam's part beside it, outside when
    it exceeds the tolerance; no solid metrics, no sentence (a report run with --no-solid)."""
    from gyroval.validation.report.verdict import model_form_sentence

    def v(x):
        return {"kind": "error", "value": x}

    m = {"solid.sense_hz.omega0_vdc0.rom_vs_solid": v(-2.6e-4), "solid.drive_hz.omega0_vdc0.rom_vs_solid": v(-3.1e-4),
         "solid.sense_hz.omega0_vdc0.model_form": v(-2.5e-4), "solid.pullin.rom_vs_solid": v(1.9e-3),
         "solid.frc.max_rel_err.rom_vs_solid.vac1": v(None), "solid.mesh_freq_rel_error": {"kind": "value", "value": 9e-5}}
    s = model_form_sentence(m, 1e-3)
    assert "first frequencies -3.1e-04 (beam model -2.5e-04)" in s
    assert "pull-in +1.9e-03" in s and "FRC" not in s            # a missing value is left out, not scored
    assert s.endswith("outside the tolerance in pull-in.") and "mesh error 9e-05" in s
    assert model_form_sentence(m, 3e-3).endswith(": within the tolerance.")
    assert model_form_sentence({"frc.x": v(1.0)}, 1e-3) is None
    # the folds: ROM - solid at equal detuning over the ROM fold's shift from f_lin, the beam's part beside it
    folds = {"solid.fold1.rom_shift_hz.vac1": v(-200.0), "solid.fold1.rom_vs_solid.detuning.vac1": v(4.0),
             "solid.fold1.model_form.detuning.vac1": v(3.8), "solid.fold2.rom_shift_hz.vac1": v(-170.0),
             "solid.fold2.rom_vs_solid.detuning.vac1": v(1.7), "solid.fold2.model_form.detuning.vac1": v(1.1)}
    s = model_form_sentence(m | folds, 3e-3)
    assert "1 V folds (equal detuning, of their shift from f_lin) -2.0e-02 (beam model -1.9e-02)" in s
    assert s.endswith("outside the tolerance in folds.")
