"""`gyroval regress` refuses to pass blind, and its tolerances know each metric's noise
(docs/validation.md, "Regression"): a baseline that checks nothing, holds no tolerances or is
malformed (report, modes and envelope baselines alike) is a one-line usage error naming the key;
a device option regress would ignore is refused; a change within a metric's noise floor passes
and a 10 % change of a metric above ten floors fails."""

import copy
import importlib.util
import json
from pathlib import Path

import pytest

from gyroval.rom.errors import EXIT_FAILURE, EXIT_USAGE
from gyroval.validation.baseline import (MULTIPLIER_ACCURACY, MULTIPLIER_TOL_GAIN, ORBIT_RESIDUAL_GAIN, SOLID_FOLD_FLOOR_HZ,
                                         compare_to_baseline, make_baseline, noise_floor)
from gyroval.validation.cli import main

BASELINES = Path(__file__).resolve().parents[1] / "validation" / "baselines"
QUICK = json.loads((BASELINES / "quick.json").read_text())
ENVELOPE = json.loads((BASELINES / "envelope_small.json").read_text())
MODES = json.loads((BASELINES / "modes.json").read_text())


def _cli(capsys, *argv):
    capsys.readouterr()
    code = main(list(argv))
    out, err = capsys.readouterr()
    return code, out, err.strip().splitlines()


def _regress(tmp_path, capsys, baseline: dict, run: dict | None = None, *extra):
    b = tmp_path / "base.json"
    b.write_text(json.dumps(baseline))
    r = tmp_path / "run.json"
    r.write_text(json.dumps(baseline if run is None else run))
    return _cli(capsys, "regress", "--baseline", str(b), "--metrics", str(r), *extra)


def _first(doc: dict, kind: str | None = None, tol: bool | None = None) -> str:
    return next(k for k, m in doc["metrics"].items()
                if (kind is None or m["kind"] == kind) and (tol is None or ("tolerance" in m) == tol))


def _broken(doc: dict, how: str) -> tuple[dict, str]:
    """``doc`` broken one way; the key the error must name."""
    d = copy.deepcopy(doc)
    key = _first(d, tol=True)
    m = d["metrics"]
    if how == "no kind":
        del m[key]["kind"]
    elif how == "no value":
        del m[key]["value"]
    elif how == "a number":
        m[key] = 1.0
    elif how == "tolerance a string":
        m[key]["tolerance"] = "5%"
    elif how == "tolerance value a string":
        m[key]["tolerance"] = {"rel": "0.05"}
    elif how == "no tolerances":
        for v in m.values():
            v.pop("tolerance", None)
        key = next(k for k, v in m.items() if v["kind"] in ("error", "count") and v["value"] is not None)
    elif how == "empty table":
        d["metrics"], key = {}, "metrics"
    return d, key


@pytest.mark.parametrize("doc_name", ["quick", "modes", "envelope"])
@pytest.mark.parametrize("how", ["no kind", "no value", "a number", "tolerance a string", "tolerance value a string",
                                 "no tolerances", "empty table"])
def test_malformed_baseline_of_every_kind_is_one_line_naming_the_key(tmp_path, capsys, doc_name, how):
    doc = {"quick": QUICK, "modes": MODES, "envelope": ENVELOPE}[doc_name]
    broken, key = _broken(doc, how)
    code, out, err = _regress(tmp_path, capsys, broken, doc)
    assert code == EXIT_USAGE and len(err) == 1 and "Traceback" not in out, err
    assert "--baseline" in err[0] and key in err[0], err[0]


def test_a_run_that_checks_nothing_fails(tmp_path, capsys):
    # a baseline of value metrics only (no error or count metric): nothing to check is a failure
    base = copy.deepcopy(QUICK)
    base["metrics"] = {k: m for k, m in base["metrics"].items() if m["kind"] == "value"}
    code, out, _ = _regress(tmp_path, capsys, base)
    assert code == EXIT_FAILURE and out.startswith("0 metrics checked") and "FAILED: no metric was checked" in out


@pytest.mark.parametrize("option", [["--vdc", "20"], ["--vac", "0.5"], ["--omega", "10"], ["--q", "100"],
                                    ["--vdc-drive", "5"]])
def test_a_device_option_regress_would_ignore_is_a_usage_error(capsys, option):
    code, _, err = _cli(capsys, "regress", "--baseline", str(BASELINES / "quick.json"), *option)
    assert code == EXIT_USAGE and len(err) == 1 and option[0] in err[0] and "ignored" in err[0], err


def test_params_with_metrics_is_refused(tmp_path, capsys):
    code, _, err = _regress(tmp_path, capsys, QUICK, None, "--params", str(BASELINES / "quick.json"))
    assert code == EXIT_USAGE and "--params" in err[0]


def test_noise_floors_come_from_the_runs_own_residuals():
    base = make_baseline({k: v for k, v in QUICK.items()} | {"metrics": {
        k: {kk: vv for kk, vv in m.items() if kk != "tolerance"} for k, m in QUICK["metrics"].items()}})
    m = base["metrics"]
    # the quick report's orbit tolerance (5e-8) moves the leading multiplier more than the Arnoldi
    # accuracy: the floor is MULTIPLIER_TOL_GAIN x orbit_tol there
    tol = QUICK["settings"]["orbit_tol"]
    mult = m["frc.max_multiplier_diff.vac0.1"]["tolerance"]
    assert mult["abs"] == pytest.approx(MULTIPLIER_TOL_GAIN * tol) and "orbit_tol" in mult["floor"]
    # the solid section's multiplier differences: an Arnoldi multiplier on one side at least
    for k in [k for k in m if k.startswith("solid.frc.max_multiplier_diff.")] or pytest.fail("no solid multiplier"):
        assert m[k]["tolerance"]["abs"] == pytest.approx(MULTIPLIER_TOL_GAIN * tol), k
    # a tight orbit tolerance leaves the Arnoldi accuracy as the floor
    assert noise_floor("frc.max_multiplier_diff.vac1", {"metrics": {}, "settings": {"orbit_tol": 1e-9}}) == (
        2 * MULTIPLIER_ACCURACY, "2 x finite-difference Arnoldi multiplier accuracy")
    # a run that does not state its orbit tolerance (or states a non-number) gets the Arnoldi floor, never none
    for settings in ({}, {"orbit_tol": None}, {"orbit_tol": float("nan")}):
        assert noise_floor("frc.max_multiplier_diff.vac1", {"metrics": {}, "settings": settings})[0] == 2 * MULTIPLIER_ACCURACY
    res = QUICK["metrics"]["frc.max_orbit_residual.vac1"]["value"]
    for k in ("frc.max_rel_err.abs_freq.vac1", "frc.max_rel_err_unstable.detuning.vac1"):
        assert m[k]["tolerance"]["abs"] == pytest.approx(ORBIT_RESIDUAL_GAIN * res)
    assert m["frc.transient_vs_orbit_max_rel.vac1"]["tolerance"]["abs"] == QUICK["settings"]["steady_rtol"]
    assert m["linear.sense_rel_diff.omega0_vdc0"]["tolerance"] == {"rel": 0.05, "abs": 1e-8}
    # the modes baseline's per-N FRC errors take the same run's residual
    assert noise_floor("modes.N2.frc.max_rel_err.detuning.vac1", MODES)[0] == pytest.approx(
        ORBIT_RESIDUAL_GAIN * MODES["metrics"]["frc.max_orbit_residual.vac1"]["value"])
    # the model-form section's fold differences (Hz): the fold locator's resolution; its folds themselves none
    floor = noise_floor("solid.fold1.rom_vs_solid.detuning.vac1", QUICK)
    assert floor[0] == SOLID_FOLD_FLOOR_HZ and "fold locator" in floor[1]
    assert noise_floor("solid.fold2.model_form.equal_freq.vac1", QUICK)[0] == SOLID_FOLD_FLOOR_HZ
    assert noise_floor("solid.fold1.solid_hz.vac1", QUICK) is None


def _bumped(base: dict, key: str, value: float) -> dict:
    run = copy.deepcopy(base)
    run["metrics"][key]["value"] = value
    return run


def test_noise_passes_and_a_ten_percent_change_fails():
    """The multiplier difference moved by 1.4e-4 (the spread over OpenBLAS kernels at the quick
    report's orbit tolerance, below its 2.5e-4 floor) passes; every error metric above ten floors
    fails when 10 % larger."""
    base = make_baseline(copy.deepcopy(QUICK))
    key = "frc.max_multiplier_diff.vac0.1"
    b = base["metrics"][key]["value"]
    assert compare_to_baseline(_bumped(base, key, b + 1.4e-4), base)["worse"] == []
    assert compare_to_baseline(_bumped(base, key, b + 3e-4), base)["worse"] != []
    n = 0
    for k, m in base["metrics"].items():
        tol = m.get("tolerance")
        if m["kind"] != "error" or tol is None or abs(m["value"]) <= 10 * tol["abs"]:
            continue
        worse = compare_to_baseline(_bumped(base, k, 1.1 * m["value"]), base)["worse"]
        assert [w["metric"] for w in worse] == [k]
        n += 1
    assert n >= 15   # the linear, static, mesh and FRC errors of the quick report


def test_regenerate_has_a_recipe_for_every_shipped_baseline():
    spec = importlib.util.spec_from_file_location("regenerate", BASELINES / "regenerate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert sorted(mod.RECIPES) == sorted(p.name for p in BASELINES.glob("*.json"))
    for name in mod.RECIPES:
        run, create = mod.commands(name, Path("/w"), 2)
        parsed = __import__("gyroval.validation.cli.main", fromlist=["build_parser"]).build_parser().parse_args(run)
        assert parsed.command in ("report", "envelope")
        assert create[:2] == ["regress", "--create"] and create[-1].endswith(name)
