"""Task cache and executors: atomic results, resume after SIGKILL, failures as outcomes, Dask."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gyroval.validation.tasks.task import Task, atomic_write_text
from gyroval.validation.tasks.cache import TaskCache
from gyroval.validation.tasks.executors import run_tasks

HERE = Path(__file__).parent


def _tasks(n, delay=0.0, marker=""):
    return [Task("reference.toy_tasks:square", {"x": float(i), "delay_s": delay, "marker_dir": marker},
                 label=f"sq{i}") for i in range(n)]


def test_results_in_order_and_cached(tmp_path):
    cache = TaskCache(tmp_path / "cache")
    res = run_tasks(_tasks(5, marker=str(tmp_path)), cache, progress=False)
    assert [r["value"] for r in res] == [0, 1, 4, 9, 16]
    n_runs = len(list(tmp_path.glob("ran-*")))
    res2 = run_tasks(_tasks(5, marker=str(tmp_path)), cache, progress=False)
    assert res2 == res and len(list(tmp_path.glob("ran-*"))) == n_runs == 5  # nothing re-ran


def test_key_depends_on_inputs_and_function():
    a, b = Task("m:f", {"x": 1.0}), Task("m:f", {"x": 1.0 + 1e-12})
    assert a.key != b.key and a.key == Task("m:f", {"x": 1.0}).key != Task("m:g", {"x": 1.0}).key


def test_failure_is_a_recorded_outcome(tmp_path):
    tasks = [Task("reference.toy_tasks:explode", {"x": 2.0}), *_tasks(2)]
    res = run_tasks(tasks, TaskCache(tmp_path), workers=2, progress=False)
    assert res[0]["outcome"] == "failed" and "solver diverged at x = 2.0" in res[0]["error"]
    assert [r["value"] for r in res[1:]] == [0, 1]


def test_process_pool_matches_serial(tmp_path):
    serial = run_tasks(_tasks(6), TaskCache(tmp_path / "a"), workers=1, progress=False)
    pooled = run_tasks(_tasks(6), TaskCache(tmp_path / "b"), workers=2, progress=False)
    assert serial == pooled


def test_atomic_write_leaves_no_partial_file(tmp_path):
    p = tmp_path / "x.json"
    atomic_write_text(p, json.dumps({"a": 1}))
    assert json.loads(p.read_text()) == {"a": 1} and list(tmp_path.iterdir()) == [p]


def test_sigkill_then_resume_loses_no_finished_task(tmp_path):
    cache_dir, marker = tmp_path / "cache", tmp_path / "marks"
    marker.mkdir()
    script = (
        "import sys; sys.path.insert(0, %r)\n"
        "from gyroval.validation.tasks.cache import TaskCache\n"
        "from gyroval.validation.tasks.executors import run_tasks\n"
        "from gyroval.validation.tasks.task import Task\n"
        "tasks = [Task('reference.toy_tasks:square', {'x': float(i), 'delay_s': 0.3, 'marker_dir': %r})"
        " for i in range(12)]\n"
        "run_tasks(tasks, TaskCache(%r), workers=1, progress=False)\n"
    ) % (str(HERE), str(marker), str(cache_dir))
    proc = subprocess.Popen([sys.executable, "-c", script], start_new_session=True)
    deadline = time.time() + 60
    while time.time() < deadline and len(list(cache_dir.glob("*.json"))) < 4:
        time.sleep(0.05)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    finished = {p.name for p in cache_dir.glob("*.json")}
    assert 4 <= len(finished) < 12
    for p in cache_dir.glob("*.json"):
        json.loads(p.read_text())  # every visible result is complete
    ran_before = len(list(marker.iterdir()))
    resumed = run_tasks([Task("reference.toy_tasks:square", {"x": float(i), "delay_s": 0.3,
                                                             "marker_dir": str(marker)}) for i in range(12)],
                        TaskCache(cache_dir), progress=False)
    assert [r["value"] for r in resumed] == [float(i * i) for i in range(12)]
    reran = len(list(marker.iterdir())) - ran_before
    assert reran == 12 - len(finished)  # only the unfinished tasks ran again


def test_dask_local_cluster(tmp_path):
    distributed = pytest.importorskip("dask.distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                  dashboard_address=None) as cluster, distributed.Client(cluster) as client:
        client.run(lambda p=str(HERE): sys.path.insert(0, p))
        res = run_tasks(_tasks(4), TaskCache(tmp_path), executor=client.get_executor(), progress=False)
    assert [r["value"] for r in res] == [0, 1, 4, 9]


def test_report_prefetch_runs_tasks_beside_the_caller_once(tmp_path):
    """validation.report.base.ReportBase.prefetch: tasks started early on a process of their own
    are waited for by _run, in order, run once (one marker file each) and cached; with one
    worker prefetch starts nothing and _run computes them itself."""
    from gyroval.rom.params import default_params
    from gyroval.validation.report.base import ReportBase
    from gyroval.validation.report.settings import ReportSettings

    tasks = _tasks(3, delay=0.2, marker=str(tmp_path))
    rb = ReportBase(default_params(), ReportSettings(), tmp_path / "out", workers=2, progress=False)
    try:
        rb.prefetch(tasks[:2])
        assert len(rb._prefetched) == 2
        res = rb._run(tasks, "toy")
    finally:
        rb.close_prefetch()
    assert [r["value"] for r in res] == [0, 1, 4] and not rb._prefetched
    assert len(list(tmp_path.glob("ran-*"))) == 3
    assert all(rb.cache.get(t) is not None for t in tasks)
    rb.prefetch(tasks)            # cached: nothing to start
    assert not rb._prefetched and rb._prefetch_pool is None
    one = ReportBase(default_params(), ReportSettings(), tmp_path / "one", workers=1, progress=False)
    one.prefetch(tasks)
    assert not one._prefetched and one._prefetch_pool is None


def test_report_prefetch_whose_worker_dies_runs_again_in_run(tmp_path):
    """A prefetched task whose worker process dies (die_once: SIGKILL on its first run) is not
    lost: _run runs it again on its own pool and returns its value; the prefetch process is gone."""
    from gyroval.rom.params import default_params
    from gyroval.validation.report.base import ReportBase
    from gyroval.validation.report.settings import ReportSettings

    task = Task("reference.toy_tasks:die_once", {"x": 3.0, "marker_dir": str(tmp_path)})
    rb = ReportBase(default_params(), ReportSettings(), tmp_path / "out", workers=2, progress=False)
    try:
        rb.prefetch([task])
        (res,) = rb._run([task], "toy")
    finally:
        rb.close_prefetch()
    assert res["value"] == 9.0 and rb.cache.get(task) is not None
