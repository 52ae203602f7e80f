"""Identical inputs give identical results on 1 worker (in process), on a pool of 2 and on a
local Dask cluster: the envelope's ROM tasks (statics, linear frequencies, FRC peak and folds)
at two grid points, each run from an empty cache, compared number for number (exact equality:
every task runs with one BLAS thread, validation.tasks.executors.TASK_BLAS_THREADS, so the
summation order does not depend on where it runs)."""

import pytest

from gyroval.rom.params import default_params
from gyroval.validation.tasks.cache import TaskCache
from gyroval.validation.tasks.executors import run_tasks
from gyroval.validation.tasks.task import Task


def _tasks() -> list[Task]:
    base = default_params()
    return [Task("gyroval.validation.envelope.points:rom_point",
                 {"device": base.replace(v_dc_v=vdc, v_ac_v=vac).to_dict(), "n_modes": 1, "probes": False})
            for vdc, vac in ((10.0, 0.1), (30.0, 1.0))]


def _run(tmp_path, name: str, **kw) -> list[dict]:
    return run_tasks(_tasks(), TaskCache(tmp_path / name), progress=False, **kw)


@pytest.mark.slow
def test_one_two_workers_and_dask_give_identical_results(tmp_path):
    one = _run(tmp_path, "one", workers=1)
    assert all(r["outcome"] == "ok" for r in one), one
    assert _run(tmp_path, "two", workers=2) == one
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster, \
            distributed.Client(cluster) as client:
        assert _run(tmp_path, "dask", executor=client.get_executor()) == one
