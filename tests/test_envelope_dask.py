"""`gyroval envelope --scheduler tcp://...` on a Dask cluster started as docs/validation.md
documents it (`dask scheduler`, then `dask worker` processes, on this machine) scores and
refines the same points as the local process pool, number for number (the refinement depends
on the points' verdicts only; every task runs with one BLAS thread)."""

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gyroval.validation.cli import main

#: a 2 x 2 grid whose cells disagree (N = 1 is within only at V_DC = 0): refined in V_DC once,
#: 2 V -> 1 V, so 2 new points; 2 elements
ARGS = ["envelope", "--vdc", "0", "2", "--vac", "0.05", "0.1", "--modes", "1", "--elements", "2",
        "--resolution", "1V,10%", "--budget", "10", "--json"]


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.slow
def test_dask_cluster_refines_the_same_points_as_the_pool(tmp_path, capsys):
    pytest.importorskip("distributed")
    dask = Path(sys.executable).with_name("dask")
    if not dask.exists():
        pytest.skip("no dask command next to the interpreter")
    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    procs = [subprocess.Popen([str(dask), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                               "--no-dashboard"], env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)]
    try:
        time.sleep(3)
        procs.append(subprocess.Popen([str(dask), "worker", addr, "--nworkers", "2", "--nthreads", "1",
                                       "--no-dashboard"], env=env, stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL))
        time.sleep(5)
        assert main([*ARGS, "--scheduler", addr, "--out", str(tmp_path / "dask")]) == 0
        on_dask = json.loads(capsys.readouterr().out)
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            p.wait(timeout=30)
    assert main([*ARGS, "--workers", "2", "--out", str(tmp_path / "pool")]) == 0
    on_pool = json.loads(capsys.readouterr().out)
    assert on_pool["refinement"]["new_points"] == 2
    assert sorted((p["v_dc_v"], p["v_ac_v"]) for p in on_pool["refined_points"]) == [(1.0, 0.05), (1.0, 0.1)]
    for key in ("points", "refined_points"):
        assert [(p["v_dc_v"], p["v_ac_v"], p["errors"], p["within_tolerance"]) for p in on_dask[key]] == \
            [(p["v_dc_v"], p["v_ac_v"], p["errors"], p["within_tolerance"]) for p in on_pool[key]]
    assert on_dask["refinement"]["contour"] == on_pool["refinement"]["contour"]
    assert all(c["resolved"] for c in on_pool["refinement"]["contour"]["N1"])
