"""`gyroval regress` never passes on NaN or missing values; malformed files are one clean line
 (class 1). Uses the shipped default baseline as both baseline and run (it passes
against itself exactly), then breaks one thing at a time."""

import copy
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest

from gyroval.rom.errors import EXIT_FAILURE, EXIT_USAGE
from gyroval.validation.cli import main
from gyroval.validation.baseline import compare_to_baseline, make_baseline

BASELINE = Path(__file__).resolve().parents[1] / "validation" / "baselines" / "default.json"
BASE = json.loads(BASELINE.read_text())
ERROR_KEY = "frc.max_rel_err.abs_freq.vac1"
COUNT_KEY = "frc.stable_points_steady.vac1"


def _regress(tmp_path, capsys, run=None, baseline=None):
    """Exit code, stdout lines and stderr of `gyroval regress --metrics RUN --baseline BASELINE`."""
    files = {}
    for name, doc in (("run.json", run if run is not None else BASE), ("base.json", baseline)):
        if doc is None:
            files[name] = str(BASELINE)
            continue
        files[name] = str(tmp_path / name)
        data = doc if isinstance(doc, (bytes, str)) else json.dumps(doc)  # NaN written as NaN
        (tmp_path / name).write_bytes(data.encode() if isinstance(data, str) else data)
    capsys.readouterr()
    code = main(["regress", "--baseline", files["base.json"], "--metrics", files["run.json"]])
    out, err = capsys.readouterr()
    return code, out.strip().splitlines(), err


def _with(doc, key, value, field="value"):
    d = copy.deepcopy(doc)
    d["metrics"][key][field] = value
    return d


def test_identical_run_passes(tmp_path, capsys):
    code, out, _ = _regress(tmp_path, capsys)
    assert code == 0 and out[0].endswith("0 worse than the baseline")


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_error_metric_fails_and_is_named(tmp_path, capsys, value):
    # before: |nan| > allowed is False, so a NaN error passed with exit 0
    code, out, _ = _regress(tmp_path, capsys, run=_with(BASE, ERROR_KEY, value))
    assert code == EXIT_FAILURE
    assert any(line.startswith(f"WORSE {ERROR_KEY}: ") and "is not finite" in line for line in out), out


def test_all_metrics_nan_fail(tmp_path, capsys):
    run = copy.deepcopy(BASE)
    for m in run["metrics"].values():
        m["value"] = math.nan
    result = compare_to_baseline(run, BASE)
    n_tol = sum("tolerance" in m for m in BASE["metrics"].values())
    assert len(result["worse"]) == n_tol and {w["reason"] for w in result["worse"]} == {"not finite"}
    assert _regress(tmp_path, capsys, run=run)[0] == EXIT_FAILURE


def test_nan_count_fails(tmp_path, capsys):
    # before: nan < baseline is False, so a NaN count passed
    code, out, _ = _regress(tmp_path, capsys, run=_with(BASE, COUNT_KEY, math.nan))
    assert code == EXIT_FAILURE and any(f"WORSE {COUNT_KEY}" in line for line in out)


@pytest.mark.parametrize("value", [math.nan, None])
def test_non_finite_baseline_value_fails_forever_not_passes(tmp_path, capsys, value):
    # before: a NaN baseline allowed |value| <= nan (never true -> ... never worse): it passed forever
    code, out, _ = _regress(tmp_path, capsys, baseline=_with(BASE, ERROR_KEY, value))
    assert code == EXIT_FAILURE
    assert any(f"WORSE {ERROR_KEY}" in line and "baseline's value" in line for line in out), out


def test_missing_metric_fails(tmp_path, capsys):
    run = copy.deepcopy(BASE)
    del run["metrics"][ERROR_KEY]
    code, out, _ = _regress(tmp_path, capsys, run=run)
    assert code == EXIT_FAILURE and f"missing {ERROR_KEY}" in out
    code, out, _ = _regress(tmp_path, capsys, run=_with(BASE, ERROR_KEY, None))
    assert code == EXIT_FAILURE and f"missing {ERROR_KEY}" in out


def test_new_baseline_tolerates_only_finite_metrics():
    # the relative deflection at V_DC = 0 is 0/0 (null): it gets no tolerance, everything else does
    base = make_baseline(BASE)
    m = base["metrics"]
    assert "tolerance" not in m["static.sense_deflection_rel_diff.vdc0"]
    assert all("tolerance" in v for v in m.values() if v["kind"] in ("error", "count") and v["value"] is not None)


def _drop(*path):
    def apply(doc):
        d = copy.deepcopy(doc)
        obj = d
        for p in path[:-1]:
            obj = obj[p]
        del obj[path[-1]]
        return d
    return apply


def _set(value, *path):
    def apply(doc):
        d = copy.deepcopy(doc)
        obj = d
        for p in path[:-1]:
            obj = obj[p]
        obj[path[-1]] = value
        return d
    return apply


MALFORMED = {  # which file, how it is broken, what the one line must say
    "not JSON": ("base", lambda d: b"{not json", "not valid JSON"),
    "binary": ("run", lambda d: bytes(range(256)), "not a text file"),
    "a list": ("run", lambda d: [d], "top level: expected object, got a list"),
    "no metrics table": ("run", _drop("metrics"), "'metrics' is a required property"),
    "metrics a list": ("base", _set([], "metrics"), "metrics: expected object, got a list"),
    "metric a list": ("run", _set([1.0], "metrics", ERROR_KEY), f"metrics/{ERROR_KEY}: expected object, got a list"),
    "value a string": ("run", _set("0.1", "metrics", ERROR_KEY, "value"),
                       f"metrics/{ERROR_KEY}/value: expected number or null, got a string"),
    "unknown kind": ("base", _set("errr", "metrics", ERROR_KEY, "kind"), f"metrics/{ERROR_KEY}/kind"),
    "negative tolerance": ("base", _set({"rel": -0.1}, "metrics", ERROR_KEY, "tolerance"),
                           f"metrics/{ERROR_KEY}/tolerance/rel: -0.1 is less than the minimum of 0"),
    "NaN tolerance": ("base", _set({"rel": math.nan}, "metrics", ERROR_KEY, "tolerance"),
                      f"metrics/{ERROR_KEY}/tolerance/rel: nan is not finite"),
    "unknown tolerance key": ("base", _set({"relative": 0.1}, "metrics", ERROR_KEY, "tolerance"),
                              "'relative' was unexpected"),
    "unknown settings key": ("base", _set(3, "settings", "pointz"), "settings: Additional properties are not "
                                                                   "allowed ('pointz' was unexpected)"),
    "settings of the wrong type": ("base", _set("many", "settings", "points"),
                                   "settings/points: expected integer, got a string"),
    "settings out of range": ("base", _set(1, "settings", "points"), "settings: points = 1: must be >= 2"),
    "no reference table": ("base", _drop("reference"), "'reference' is a required property"),
    "no FEM rows": ("base", _drop("reference", "linear", "rows"), "reference/linear: 'rows' is a required property"),
    "device unknown key": ("base", _set(1.0, "device", "gap"), "device: unknown parameter 'gap'"),
    "device bad value": ("run", _set(-2e-6, "device", "gap_m"), "device: gap_m = -2e-06: out of range"),
}


@pytest.mark.parametrize("name", list(MALFORMED))
def test_malformed_file_is_one_line_naming_file_and_place(tmp_path, capsys, name):
    which, breaker, says = MALFORMED[name]
    doc = breaker(BASE)
    code, out, err = _regress(tmp_path, capsys, **{"run" if which == "run" else "baseline": doc})
    option, path = ("--metrics", tmp_path / "run.json") if which == "run" else ("--baseline", tmp_path / "base.json")
    lines = err.strip().splitlines()
    assert code == EXIT_USAGE and len(lines) == 1, err
    assert f"{option} {path}: " in lines[0] and says in lines[0], lines[0]


def test_malformed_baseline_via_the_cli_has_no_traceback(tmp_path):
    # the recompute path (no --metrics) reads the baseline's reference tables: checked first
    f = tmp_path / "b.json"
    f.write_text(json.dumps(_drop("reference", "frc_checks")(BASE)))
    r = subprocess.run([sys.executable, "-m", "gyroval.validation.cli", "regress", "--baseline", str(f)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == EXIT_USAGE and "Traceback" not in r.stderr
    assert r.stderr.strip().splitlines() == [
        f"gyroval regress: error: --baseline {f}: reference: 'frc_checks' is a required property"]


def test_extrema_max_never_drops_a_missing_or_nan_extremum():
    from gyroval.validation.scoring.errors import extrema_errors, max_abs

    rom = {"p_max": 0.1, "p_min": -0.1, "q_max": 0.5, "q_min": -0.5}
    fem = {"p_max": 0.1001, "p_min": -0.1, "q_max": 0.5, "q_min": -0.5}
    assert extrema_errors(fem, rom)["max_rel"] == pytest.approx(1e-4 / 0.2)  # scale max(|hi|, |lo|, hi - lo)
    assert extrema_errors({**fem, "q_max": None}, rom)["max_rel"] is None
    assert extrema_errors(fem, {**rom, "q_min": math.nan})["max_rel"] is None
    assert max_abs([1e-4, -3e-4]) == 3e-4 and max_abs([]) is None and max_abs([1e-4, None]) is None


def test_a_missing_fem_number_at_a_check_point_makes_the_metric_missing():
    # before: the point was dropped from the max over the points and the metric passed
    from gyroval.validation.report.rescore import rom_metrics_against_baseline

    base = copy.deepcopy(BASE)
    row = next(r for r in base["reference"]["frc_checks"]
               if r["vac_v"] == 1.0 and r["rom_stable"] and r["fem_outcome"] in ("steady", "converged"))
    row["fem_q_max"] = None
    # the beam's reference only: the stored model-form section's re-scoring (70 % of the CPU time)
    # scores no beam FRC metric (test_report.py's shipped-baseline test re-scores it in full)
    base["reference"].pop("solid", None)
    run = rom_metrics_against_baseline(base)
    assert run["metrics"]["frc.max_rel_err.abs_freq.vac1"]["value"] is None
    result = compare_to_baseline(run, BASE)
    assert {"frc.max_rel_err.abs_freq.vac1", "frc.max_rel_err.detuning.vac1"} <= set(result["missing"])
