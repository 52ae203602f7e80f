"""Each task runs with one BLAS thread (validation.tasks.TASK_BLAS_THREADS): parallelism is across
tasks, one per worker. numpy's and scipy's OpenBLAS pools otherwise take both cores for the ROM's
small matrices and two workers oversubscribe them (docs/validation.md, "Envelope")."""

import os
import sys
from pathlib import Path

import pytest

from gyroval.validation.tasks.executors import TASK_BLAS_THREADS, run_tasks
from gyroval.validation.tasks.task import Task
from gyroval.validation.tasks.cache import TaskCache

sys.path.insert(0, str(Path(__file__).parent))


@pytest.mark.parametrize("workers", [1, 2])
def test_tasks_run_with_one_blas_thread(tmp_path, workers):
    # OpenBLAS starts with one thread per core: on a 1-core machine this check could not fail
    if (os.cpu_count() or 1) < 2:
        pytest.skip("one core: OpenBLAS's default is already one thread")
    (res,) = run_tasks([Task("reference.toy_tasks:blas_threads", {})], TaskCache(tmp_path / f"c{workers}"),
                       workers=workers, progress=False)
    assert res["outcome"] == "ok", res
    # numpy's and scipy's own OpenBLAS builds (two libraries on a pip install); a build sharing
    # one BLAS shows one; none would mean the check sees nothing
    assert res["libraries"] >= 1
    assert res["threads"] == [TASK_BLAS_THREADS] * res["libraries"]
