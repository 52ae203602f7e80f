"""Cache entries tied to their task, results validated, transient failures retried.

Every corrupted or foreign entry below must be recomputed (the marker files count the task's
executions) and announced in one stderr line naming the file; none may raise.
"""

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from gyroval.validation.tasks.task import Task
from gyroval.validation.tasks.cache import TaskCache
from gyroval.validation.tasks.executors import execute, run_tasks

HERE = Path(__file__).parent
REPO = HERE.parent


def _square(x, marker):
    return Task("reference.toy_tasks:square", {"x": float(x), "marker_dir": str(marker)}, label=f"sq{x}")


def _runs(marker) -> int:
    return len(list(Path(marker).glob("ran-*")))


def _entry(cache, task) -> dict:
    return json.loads(cache.path(task).read_text())


@pytest.fixture
def filled(tmp_path):
    """A cache holding the results of x = 1 and x = 2 (one execution each)."""
    marker = tmp_path / "marks"
    marker.mkdir()
    cache = TaskCache(tmp_path / "cache")
    res = run_tasks([_square(1, marker), _square(2, marker)], cache, progress=False)
    assert [r["value"] for r in res] == [1.0, 4.0] and _runs(marker) == 2
    return cache, marker


def test_entry_carries_key_func_inputs_and_code(filled):
    cache, marker = filled
    t = _square(1, marker)
    e = _entry(cache, t)
    assert e["key"] == t.key == cache.path(t).stem
    assert e["func"] == t.func and e["inputs"] == t.inputs and e["result"]["value"] == 1.0


def _replace_with_other_task(cache, t, other):
    shutil.copy(cache.path(other), cache.path(t))


def _edit(mutate):
    def apply(cache, t, other):
        e = _entry(cache, t)
        mutate(e)
        cache.path(t).write_text(json.dumps(e))
    return apply


def _write(data: bytes):
    def apply(cache, t, other):
        cache.path(t).write_bytes(data)
    return apply


def _directory(cache, t, other):
    p = cache.path(t)
    p.unlink()
    (p / "inner").mkdir(parents=True)


CORRUPTIONS = {
    # the example: another task's entry copied over a file (max error 0.000935 -> 3.03)
    "another task's entry": (_replace_with_other_task, "belongs to another task"),
    "empty result": (_write(b'{"result": {}}'), "lacks key, func, inputs, code"),
    "empty result with a valid header": (_edit(lambda e: e.update(result={})), "result has no outcome"),
    "NaN inside the result": (_edit(lambda e: e["result"].update(value=math.nan)), "value = nan is not finite"),
    "null inside the result": (_edit(lambda e: e["result"].update(value=None)), "value is null"),
    "inputs edited": (_edit(lambda e: e["inputs"].update(x=7.0)), "belongs to another task"),
    "key edited": (_edit(lambda e: e.update(key="0" * 24)), "has key '000000000000000000000000'"),
    "other code version": (_edit(lambda e: e.update(code="0123456789abcdef")), "code version 0123456789abcdef"),
    "a transient failure": (_edit(lambda e: e.update(result={"outcome": "failed", "error": "MemoryError",
                                                             "transient": True})), "transient failure"),
    "binary garbage": (_write(bytes(range(256)) * 4), "is not text (binary data)"),
    # the result edited by hand (value x 1.5), identity intact: the checksum no longer verifies
    "result edited": (_edit(lambda e: e["result"].update(value=e["result"]["value"] * 1.5)), "checksum (edited)"),
    # another task's result under this task's identity fields
    "identity copied from another task": (
        lambda cache, t, other: cache.path(t).write_text(json.dumps(
            {**_entry(cache, other), **{k: _entry(cache, t)[k] for k in ("key", "func", "inputs", "label")}})),
        "checksum (edited)"),
    "a failure record": (_edit(lambda e: e.update(result={"outcome": "failed", "error": "solver diverged"})),
                         "holds a failure (solver diverged)"),
    "no checksum": (_edit(lambda e: e.pop("checksum")), "has no checksum"),
    "truncated JSON": (_write(b'{"key": "ab'), "is not valid JSON"),
    "a list": (_write(b"[1, 2, 3]"), "is a list, not an entry object"),
    "result a list": (_edit(lambda e: e.update(result=[1.0])), "result is a list, not an object"),
    "a directory": (_directory, "a directory, not a file"),
}


@pytest.mark.parametrize("name", list(CORRUPTIONS))
def test_bad_entry_is_recomputed_and_named_in_one_line(filled, capsys, name):
    cache, marker = filled
    corrupt, reason = CORRUPTIONS[name]
    t1, t2 = _square(1, marker), _square(2, marker)
    corrupt(cache, t1, t2)
    capsys.readouterr()
    res = run_tasks([t1, t2], cache, progress=False)
    assert [r["value"] for r in res] == [1.0, 4.0]
    assert _runs(marker) == 3  # x = 1 ran again, x = 2 came from the cache
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and str(cache.path(t1)) in err[0] and reason in err[0], err
    # the recomputed entry is valid again: a third run reads it silently
    assert run_tasks([t1], cache, progress=False)[0]["value"] == 1.0 and _runs(marker) == 3
    assert capsys.readouterr().err == ""


def test_invalid_fresh_result_is_a_named_failure():
    # rule: every number finite, no null unless the task function declares it (task_result)
    nan = execute("reference.toy_tasks:returns", {"result": {"outcome": "ok", "value": math.nan}})
    assert nan["outcome"] == "failed" and "value = nan is not finite" in nan["error"]
    nested = execute("reference.toy_tasks:returns", {"result": {"outcome": "ok", "rows": [{"a": 1.0}, {"a": None}]}})
    assert nested["outcome"] == "failed" and "rows.1.a is null" in nested["error"]
    empty = execute("reference.toy_tasks:returns", {"result": {}})
    assert empty["outcome"] == "failed" and "result has no outcome" in empty["error"]
    ok = execute("reference.toy_tasks:returns_declared", {"result": {"outcome": "pull-in", "note": None}})
    assert ok == {"outcome": "pull-in", "note": None}
    steady = execute("reference.toy_tasks:returns_declared", {"result": {"outcome": "steady", "note": None}})
    assert steady["outcome"] == "failed" and "amplitude is missing for outcome 'steady'" in steady["error"]
    undeclared = execute("reference.toy_tasks:returns_declared",
                         {"result": {"outcome": "steady", "amplitude": 1.0, "other": None}})
    assert undeclared["outcome"] == "failed" and "other is null" in undeclared["error"]


def test_gyroval_task_functions_declare_their_nullable_fields():
    # a FEM pull-in has no extrema (null allowed); a steady run without them is invalid
    from gyroval.validation.tasks.task import result_problem

    f = "gyroval.validation.tasks.fem:fem_transient"
    base = {"periods": 3, "wall_s": 0.1, "steps": 10, "message": "", "excitation_hz": None, "history_q_pp": [0.1, None]}
    assert result_problem(f, {"outcome": "pull-in", "p_max": None, "p_min": None, "q_max": None, "q_min": None,
                              **base}) is None
    assert "p_max is null for outcome 'steady'" in result_problem(
        f, {"outcome": "steady", "p_max": None, "p_min": 0.0, "q_max": 0.1, "q_min": -0.1, **base})
    assert "wall_s = inf is not finite" in result_problem(
        f, {"outcome": "pull-in", "p_max": None, "p_min": None, "q_max": None, "q_min": None, **base,
            "wall_s": math.inf})
    # an FEM solver failure is a result of its own (outcome "failed" with a message, no extrema)
    assert result_problem(f, {"outcome": "failed", "p_max": None, "p_min": None, "q_max": None, "q_min": None,
                              **base}) is None
    g = "gyroval.validation.tasks.fem:fem_static"
    assert "sense_deflection_m is null for outcome 'ok'" in result_problem(
        g, {"outcome": "ok", "sense_deflection_m": None, "drive_deflection_m": 1e-9, "reason": ""})


def test_memory_error_is_not_cached_and_is_retried_on_the_next_run(tmp_path):
    cache = TaskCache(tmp_path / "cache")
    t = Task("reference.toy_tasks:out_of_memory_once", {"marker_dir": str(tmp_path)})
    first = run_tasks([t], cache, progress=False)[0]
    assert first["outcome"] == "failed" and first["transient"] and "MemoryError" in first["error"]
    assert not cache.path(t).exists()
    assert run_tasks([t], cache, progress=False)[0] == {"outcome": "ok", "value": 1.0}


def test_a_failure_is_not_cached(tmp_path):
    cache = TaskCache(tmp_path / "cache")
    t = Task("reference.toy_tasks:explode", {"x": 2.0})
    assert run_tasks([t], cache, progress=False)[0]["outcome"] == "failed"
    assert not cache.path(t).exists() and cache.get(t) is None


RESUME = """
import sys
sys.path.insert(0, {tests!r})
from gyroval.validation.tasks.cache import TaskCache
from gyroval.validation.tasks.executors import run_tasks
from gyroval.validation.tasks.task import Task, code_version
import gyroval.validation.tasks as tasks_module
assert tasks_module.__file__.startswith({copy!r}), tasks_module.__file__
tasks = [Task("reference.toy_tasks:square", {{"x": float(i), "marker_dir": {marker!r}}}) for i in range(3)]
run_tasks(tasks, TaskCache({cache!r}), progress=False)
print(code_version())
"""


def test_changing_a_task_module_makes_a_resumed_run_recompute(tmp_path):
    # gyroval's sources copied (rom/, fem/, validation/ as the gyroval package), run, resumed
    # unchanged (nothing recomputed), then one task module edited (a comment in
    # validation/tasks/rom.py): the code version changes and the resumed run recomputes all.
    pkg = tmp_path / "src" / "gyroval"
    for sub in ("rom", "fem", "validation"):
        shutil.copytree(REPO / sub, pkg / sub, ignore=shutil.ignore_patterns("__pycache__"))
    marker, cache = tmp_path / "marks", tmp_path / "cache"
    marker.mkdir()
    script = RESUME.format(tests=str(HERE), copy=str(pkg), marker=str(marker), cache=str(cache))

    def run() -> str:
        r = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120,
                           cwd=tmp_path, env={**__import__("os").environ, "PYTHONPATH": str(tmp_path / "src")})
        assert r.returncode == 0, r.stderr
        return r.stdout.strip()

    v1 = run()
    assert _runs(marker) == 3
    assert run() == v1 and _runs(marker) == 3  # resumed unchanged: all from the cache
    mod = pkg / "validation" / "tasks" / "rom.py"
    mod.write_text(mod.read_text() + "\n# a changed steady-state rule would go here\n")
    v2 = run()
    assert v2 != v1 and _runs(marker) == 6  # every task recomputed


def test_fem_pullin_result_without_pullin_is_an_outcome_not_a_nan():
    """fem_pullin's ResultSpec: 'no-pullin' carries a null voltage; 'ok' needs a finite one."""
    from gyroval.validation.tasks.task import result_problem
    f = "gyroval.validation.tasks.fem:fem_pullin"
    assert result_problem(f, {"outcome": "no-pullin", "pullin_voltage_v": None, "bracket_v": [1e6, None],
                              "message": "no pull-in below 1e+06 V"}) is None
    assert "null" in result_problem(f, {"outcome": "ok", "pullin_voltage_v": None, "bracket_v": [1.0, 2.0]})
    assert "not finite" in result_problem(f, {"outcome": "ok", "pullin_voltage_v": float("nan"),
                                              "bracket_v": [1.0, 2.0]})
