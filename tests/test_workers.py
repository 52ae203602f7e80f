"""Pool workers  (class "Tracebacks"): no orphans when the main process is killed, a
dead worker retried once then reported in one line, an unreachable --scheduler in one line."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gyroval.rom.errors import UsageError
from gyroval.validation.tasks.task import Task
from gyroval.validation.tasks.cache import TaskCache
from gyroval.validation.tasks.executors import run_tasks

HERE = Path(__file__).parent


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    # a zombie (exited, not yet reaped by its new parent) is not running
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except FileNotFoundError:
        return False


ORPHANS = """
import sys
sys.path.insert(0, {tests!r})
from gyroval.validation.tasks.cache import TaskCache
from gyroval.validation.tasks.executors import run_tasks
from gyroval.validation.tasks.task import Task
tasks = [Task("reference.toy_tasks:sleep_and_record_pid", {{"seconds": 120.0, "pid_dir": {pids!r}, "i": i}})
         for i in range(2)]
run_tasks(tasks, TaskCache({cache!r}), workers=2, progress=False)
"""


@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGTERM, signal.SIGINT])
def test_killing_the_main_process_stops_its_workers(tmp_path, sig):
    # measured before the fix: workers kept running their task (>= 80 s) after the main
    # process was killed. Now they exit within about a second (parent-death signal); on
    # Ctrl-C (SIGINT: KeyboardInterrupt in the main process) the pool's workers are killed
    # instead of waited for (the tasks here would run 120 s).
    pids = tmp_path / "pids"
    pids.mkdir()
    script = ORPHANS.format(tests=str(HERE), pids=str(pids), cache=str(tmp_path / "cache"))
    # default SIGINT disposition in the child (a background test run may inherit it ignored)
    main = subprocess.Popen([sys.executable, "-c", script], start_new_session=True,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        deadline = time.time() + 60
        while time.time() < deadline and len(list(pids.glob("*.pid"))) < 2:
            time.sleep(0.05)
        workers = [int(p.read_text()) for p in pids.glob("*.pid")]
        assert len(workers) == 2 and main.pid not in workers
        os.kill(main.pid, sig)  # the main process only, not its process group
        main.wait(timeout=10)
        deadline = time.time() + 10
        while time.time() < deadline and any(_alive(w) for w in workers):
            time.sleep(0.1)
        assert not any(_alive(w) for w in workers), "pool workers outlived the main process"
    finally:
        try:
            os.killpg(main.pid, signal.SIGKILL)  # clean up whatever this test started
        except ProcessLookupError:
            pass


def test_a_dead_worker_is_retried_once(tmp_path, capsys):
    cache = TaskCache(tmp_path / "cache")
    tasks = [Task("reference.toy_tasks:die_once", {"x": 3.0, "marker_dir": str(tmp_path)}),
             Task("reference.toy_tasks:square", {"x": 2.0})]
    res = run_tasks(tasks, cache, workers=2, progress=False)
    assert [r["value"] for r in res] == [9.0, 4.0]
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "a worker process died" in err[0] and "run again on a new pool" in err[0]


def test_a_worker_that_dies_twice_is_reported_in_one_line_and_not_cached(tmp_path, capsys):
    cache = TaskCache(tmp_path / "cache")
    t = Task("reference.toy_tasks:die_always", {})
    res = run_tasks([t], cache, workers=2, progress=False)
    assert res[0]["outcome"] == "failed" and "worker process died" in res[0]["error"]
    assert not cache.path(t).exists()  # transient: the next run tries again
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 2 and "run again" in err[0] and "reported failed" in err[1]


def test_unreachable_scheduler_is_a_usage_error_within_seconds():
    pytest.importorskip("dask.distributed")
    from gyroval.validation.tasks.executors import dask_executor

    t0 = time.perf_counter()
    with pytest.raises(UsageError, match=r"--scheduler tcp://127\.0\.0\.1:1: no Dask scheduler reachable"):
        dask_executor("tcp://127.0.0.1:1", timeout_s=2.0)
    assert time.perf_counter() - t0 < 10
    with pytest.raises(UsageError, match="--scheduler nonsense"):
        dask_executor("nonsense")


def test_report_with_unreachable_scheduler_fails_in_one_line(tmp_path):
    pytest.importorskip("dask.distributed")
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "gyroval.validation.cli", "report", "--quick", "--out",
                        str(tmp_path / "r"), "--scheduler", "tcp://127.0.0.1:1"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and time.perf_counter() - t0 < 30
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].count("--scheduler tcp://127.0.0.1:1") == 1, r.stderr  # named once


def test_scheduler_address_of_a_non_dask_server_is_a_usage_error():
    """A TCP server that answers with garbage (here: an HTTP reply) made Dask allocate from a
    garbage length prefix (MemoryError, a traceback): it is a one-line usage error."""
    pytest.importorskip("dask.distributed")
    import socket
    import threading

    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(5)

    def serve():
        while True:
            try:
                c, _ = srv.accept()
            except OSError:
                return
            with c:
                c.sendall(b"HTTP/1.1 200 OK\r\n\r\n" + b"\xff" * 64)
                time.sleep(0.5)

    threading.Thread(target=serve, daemon=True).start()
    from gyroval.validation.tasks.executors import dask_executor
    try:
        with pytest.raises(UsageError, match="not a Dask scheduler"):
            dask_executor(f"tcp://127.0.0.1:{srv.getsockname()[1]}", timeout_s=3)
    finally:
        srv.close()
