"""`gyroval envelope`: a 2 x 2 miniature end to end through the CLI, its errors
against the report's at the same operating point, resume from the cache, a physical check of
the V_DC = 0 frequency error, a Dask LocalCluster run, the regression baseline."""

import json

import pytest

from gyroval.rom.errors import UsageError
from gyroval.rom.modes import first_frequencies_hz
from gyroval.rom.params import default_params
from gyroval.validation.cli import main
from gyroval.validation.tasks import executors as tasks_module

#: the miniature: V_DC = 10 V (the device's) and 39.3 V (0.5 % below the FEM's static pull-in
#: 39.503 V, where the report test finds no orbit inside the gap), v_ac below and above the cusp
#: (0.906 V at 10 V), N = 1, 2 elements; the FRC's +-3 % window only (--frc-max-span 0.03: the
#: widened FRC is tested under -m slow in tests/test_envelope_capture.py)
ARGS = ["envelope", "--vdc", "10", "39.3", "--vac", "0.1", "1.0", "--modes", "1", "--elements", "2",
        "--frc-max-span", "0.03", "--workers", "1"]


@pytest.fixture(scope="module")
def mini(tmp_path_factory):
    out = tmp_path_factory.mktemp("envelope")
    assert main([*ARGS, "--out", str(out)]) == 0
    return out, json.loads((out / "envelope.json").read_text())


def _point(doc, vdc, vac, n=1):
    return next(p for p in doc["points"] if (p["v_dc_v"], p["v_ac_v"], p["modes"]) == (vdc, vac, n))


def test_cli_json_keys_files_and_outcomes(mini):
    out, doc = mini
    assert {"points", "tolerance", "settings"} <= set(doc)
    assert doc["tolerance"] == 1e-3 and doc["settings"]["elements"] == 2
    assert len(doc["points"]) == 4
    # no cell's corners disagree (N = 1 is outside the tolerance at every biased point): nothing refined
    assert doc["refined_points"] == [] and doc["refinement"]["new_points"] == 0
    assert doc["refinement"]["contour"] == {"N1": []} and not doc["refinement"]["budget_exhausted"]
    for p in doc["points"]:
        assert {"v_dc_v", "v_ac_v", "omega_rad_s", "modes", "errors", "worst_rel_error", "within_tolerance",
                "bistable", "outcome"} <= set(p)
        assert p["outcome"] in ("ok", "dynamic-pull-in", "no-equilibrium", "failed")
    for name in ("envelope.json", "envelope.csv", "envelope_metrics.json", "envelope_1.png", "envelope_modes.png",
                 "envelope_smallest_n.png"):
        assert (out / name).stat().st_size > 0, name
    # 0.5 % below static pull-in: at 1 V the FRC reaches the gap limit, an outcome (not an error, not scored)
    near = _point(doc, 39.3, 1.0)
    assert near["outcome"] == "dynamic-pull-in" and near["worst_rel_error"] is None and not near["within_tolerance"]
    # at 0.1 V the linear frequency has dropped to 14.9 kHz and the softened curve has no peak inside its
    # +-3 % range: statics scored (the single-mode ROM's pull-in margin there is 21 % off: 1 - V/V_pi is
    # small), FRC errors missing, not within tolerance
    weak = _point(doc, 39.3, 0.1)
    assert weak["outcome"] == "ok" and {"peak_drive_amplitude", "peak_sense_amplitude"} <= set(weak["missing"])
    assert weak["frc"]["peak_at"] == "out-of-range" and "lower end" in weak["message"]   # named, never silent
    assert weak["errors"]["pullin_margin"] == pytest.approx(
        (1 - 39.3 / doc["static_pullin_v"]["rom_N1"]) / (1 - 39.3 / doc["static_pullin_v"]["fem"]) - 1, rel=1e-9)
    assert weak["errors"]["pullin_margin"] > 0.1 and not weak["within_tolerance"]
    # every point not scored is named and counted (envelope.json "scoring"): here the one at 39.3 V /
    # 0.1 V, whose peak lies outside the +-3 % window this run allows
    sc = doc["scoring"]["N1"]
    assert (sc["points"], sc["scored"], sc["unscored"]) == (4, 3, 1)
    assert sc["outcomes"]["dynamic-pull-in"] == 1 and sc["within_tolerance"] == 0
    (u,) = sc["unscored_points"]
    assert (u["v_dc_v"], u["v_ac_v"], u["refined"]) == (39.3, 0.1, False) and "peak_drive_amplitude" in u["reason"]
    assert "out-of-range" in u["reason"] or "lower end" in u["reason"]
    # the FEM's Floquet multipliers only where a label is compared: at the peak's centre probe,
    # not at its two neighbours (their orbits serve the parabola fit alone)
    ref = json.loads((out / "envelope_metrics.json").read_text())["reference"]
    peak = next(r for r in ref["points"] if (r["v_dc_v"], r["v_ac_v"]) == (10.0, 0.1))
    assert [pr["check_label"] for pr in peak["rom_ref"]["probes"]] == [False, True, False]
    assert [o["mu_max"] is not None for o in peak["orbits"]] == [False, True, False]
    assert peak["orbits"][1]["mu_max"] < 1 and peak["rom_ref"]["probes"][1]["rom_stable"]
    # at 10 V: 0.1 V lies below the cusp (0.906 V, fold map), 1.0 V above it: two folds, both scored
    lo, hi = _point(doc, 10.0, 0.1), _point(doc, 10.0, 1.0)
    assert lo["outcome"] == hi["outcome"] == "ok" and not lo["bistable"] and hi["bistable"]
    assert not lo["missing"] and not hi["missing"]
    assert {"fold1_freq", "fold2_freq"} <= set(hi["errors"])
    cusp = next(c for c in doc["cusps"] if c["v_dc_v"] == 10.0)["cusp_v_ac_v"]
    assert cusp == pytest.approx(0.906, abs=2e-3)  # the fold map's cusp at the device's V_DC (docs)
    # the N = 1 ROM's static deflection is 0.23 % off at 10 V (its CoM flexibility: docs/validation.md,
    # mode-count study), above the 1e-3 tolerance: the single-mode ROM is not within it there
    assert lo["errors"]["static_deflection"] == pytest.approx(-2.27e-3, rel=0.02)
    assert lo["worst_rel_error"] >= abs(lo["errors"]["static_deflection"]) and not lo["within_tolerance"]
    # peak amplitudes: ROM and FEM peaks agree to ~1e-4 at 0.1 V (the report's max_rel_err at 0.1 V is
    # 1e-4 .. 3e-4 of the orbit scale at 8 elements)
    assert abs(lo["errors"]["peak_drive_amplitude"]) < 1e-3


def test_errors_equal_the_reports_at_the_same_operating_point(mini, tmp_path):
    # one code path: the report's linear and static sections at V_DC = 10 V on the same mesh give
    # the same relative errors as the envelope point (to rounding)
    from gyroval.validation.report.settings import ReportSettings
    from gyroval.validation.report.run import Report as ReportSections

    _, doc = mini
    rs = ReportSections(default_params(), ReportSettings(elements=2, modes_vdcs=(10.0,), static_vdcs=(10.0,),
                                                        ringdown=False), tmp_path, progress=False)
    lin, stat = rs.linear()["rows"][0], rs.static()
    p = _point(doc, 10.0, 0.1)["errors"]
    assert p["sense_freq"] == pytest.approx(lin["sense_rel_diff"], rel=1e-9, abs=1e-15)
    assert p["drive_freq"] == pytest.approx(lin["drive_rel_diff"], rel=1e-9, abs=1e-15)
    assert p["static_deflection"] == pytest.approx(stat["rows"][0]["rel_diff"], rel=1e-9)
    # pull-in margin: (1 - V/V_pi,ROM) / (1 - V/V_pi,FEM) - 1 from the report's pull-in voltages
    margin = (1 - 10 / stat["rom_pullin_v"]) / (1 - 10 / stat["fem_pullin_v"]) - 1
    assert p["pullin_margin"] == pytest.approx(margin, rel=1e-9)


def test_second_run_computes_nothing(mini, monkeypatch, capsys):
    out, doc = mini
    calls = []
    real = tasks_module.execute
    monkeypatch.setattr(tasks_module, "execute", lambda f, i: calls.append(f) or real(f, i))
    assert main([*ARGS, "--out", str(out), "--json"]) == 0
    assert calls == []  # every task (ROM points, cusps, FEM statics and orbits) came from the cache
    again = json.loads(capsys.readouterr().out)  # --json: stdout is the document alone
    assert [p["errors"] for p in again["points"]] == [p["errors"] for p in doc["points"]]


def test_frequency_error_at_zero_bias_is_the_fem_mesh_error():
    # at V_DC = 0 the single-mode ROM's first frequencies are the exact beam + tip-body ones
    # (docs/validation.md, mode-count study), so its error against the FEM is exactly minus the FEM's
    # mesh error: f_exact / f_FEM - 1, with f_FEM from the FEM eigen solve called here directly
    from gyroval.fem import modes
    from gyroval.validation.envelope.fem_points import point_errors
    from gyroval.validation.envelope.points import rom_point
    from gyroval.validation.tasks.fem import fem_modes

    p0 = default_params().replace(v_dc_v=0.0, v_ac_v=0.1)
    rom = rom_point(p0.to_dict(), 1, False)
    fm = fem_modes(p0.replace(omega_rad_s=0.0).to_dict(), 2)
    e = point_errors(rom, rom, fm, {"outcome": "ok", "sense_deflection_m": 0.0}, 39.5, [], 0.0)["errors"]
    exact = first_frequencies_hz(p0, 1)
    fem = modes(*p0.replace(omega_rad_s=0.0).parts, n_elements=2)
    assert e["sense_freq"] == pytest.approx(exact["sense"][0] / fem.sense_hz - 1, rel=1e-6)
    assert e["drive_freq"] == pytest.approx(exact["drive"][0] / fem.drive_hz - 1, rel=1e-6)
    # the 2-element cable mesh is stiff by ~2.3e-5 (docs/fem-model.md convergence table)
    assert -5e-5 < e["sense_freq"] < -1e-5
    assert e["pullin_margin"] == 0.0 and e["static_deflection"] is None  # 0/0 at V_DC = 0: undefined


def test_regress_baseline_from_the_envelope(mini, tmp_path, capsys):
    # the envelope's metrics as a baseline: the ROM recomputed against the stored FEM reference
    # reproduces it (exit 0), and a baseline that demands a smaller error than the run's fails (exit 1)
    out, _ = mini
    base = tmp_path / "base.json"
    assert main(["regress", "--create", "--metrics", str(out / "envelope_metrics.json"), "--baseline", str(base)]) == 0
    capsys.readouterr()
    assert main(["regress", "--baseline", str(base), "--json"]) == 0
    res = json.loads(capsys.readouterr().out)
    assert res["worse"] == [] and res["missing"] == [] and len(res["checked"]) >= 3
    doc = json.loads(base.read_text())
    key = next(k for k, m in doc["metrics"].items() if m["kind"] == "error")
    doc["metrics"][key]["value"] *= 0.5
    tight = tmp_path / "tight.json"
    tight.write_text(json.dumps(doc))
    assert main(["regress", "--baseline", str(tight)]) == 1


def test_report_section_from_the_envelope(mini, tmp_path):
    # gyroval report --envelope DIR: the section's table counts the points per N, its figures are copied
    # and embedded in the HTML
    from gyroval.validation.report.envelope import load_for_report
    from gyroval.validation.report.page import render_html
    from gyroval.validation.report.run import Report as ReportSections
    from gyroval.validation.report.settings import ReportSettings

    out, doc = mini
    rs = ReportSections(default_params(), ReportSettings(), tmp_path, envelope_doc=load_for_report(str(out)))
    lines, figs = rs.envelope(rs.envelope_doc)
    row = next(x for x in lines if x.startswith("| 1 |"))
    n_within = sum(p["within_tolerance"] for p in doc["points"])
    n_dyn = sum(p["outcome"] == "dynamic-pull-in" for p in doc["points"])
    assert row.startswith(f"| 1 | 4 | {n_within} | {4 - n_dyn} | {n_dyn} | 0 | 0 |")
    assert figs == ["envelope_modes.png", "envelope_smallest_n.png"] and (tmp_path / figs[0]).is_file()
    html = render_html("\n".join(lines), {f: tmp_path / f for f in figs})
    assert html.count("data:image/png;base64,") == 2
    with pytest.raises(UsageError, match="--envelope"):
        load_for_report(str(tmp_path / "nothing"))


@pytest.mark.slow
def test_dask_local_cluster_gives_the_same_point(mini, tmp_path):
    # the same point (10 V, 0.1 V, N = 1) through a Dask LocalCluster: the same errors as in process
    distributed = pytest.importorskip("dask.distributed")
    from gyroval.validation.envelope.settings import EnvelopeSettings
    from gyroval.validation.envelope.run import run_envelope

    _, doc = mini
    s = EnvelopeSettings(vdcs=(10.0,), vacs=(0.1,), omegas=(100.0,), modes=(1,), elements=2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        res = run_envelope(default_params(), s, tmp_path, executor=client.get_executor(), progress=False)
    assert res["points"][0]["errors"] == _point(doc, 10.0, 0.1)["errors"]


@pytest.mark.parametrize("args, text", [(["--vdc", "-1"], "--vdc = -1.0: must be >= 0 V"),
                                        (["--modes", "9"], "--modes = [9]"),
                                        (["--tolerance", "2"], "--tolerance = 2.0: must be in (0, 1)"),
                                        (["--vac", "0"], "--vac = 0.0"),
                                        (["--vdc", "10", "10"], "each value at most once")])
def test_bad_options_are_one_line_usage_errors(tmp_path, capsys, args, text):
    # checked before any computation: exit 2, one line naming the option and the value
    assert main(["envelope", *args, "--out", str(tmp_path / "o")]) == 2
    err = capsys.readouterr().err.strip()
    assert text in err and len(err.splitlines()) == 1
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_shipped_envelope_baseline_passes():
    # validation/baselines/envelope_small.json (V_DC 10, 30 V x v_ac 0.1, 1 V, N = 1 and 3, 4 elements):
    # the current ROM recomputed against its stored FEM reference is no worse (2.5 min on a loaded machine)
    from pathlib import Path

    import gyroval.validation as v

    base = Path(v.__path__[0]) / "baselines" / "envelope_small.json"
    assert main(["regress", "--baseline", str(base)]) == 0
