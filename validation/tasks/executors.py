"""Running tasks: in this process (:func:`execute`, failures recorded), on a local process pool
(workers exit when the main process dies) or on any ``concurrent.futures.Executor`` such as a
Dask client's (:func:`dask_executor`); finished results go to the cache as they arrive."""

from __future__ import annotations

import asyncio
import ctypes
import os
import signal
import socket
import sys
import threading
import time
import traceback
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Iterable

# loads numpy's and scipy's BLAS here: threadpool_limits limits only the libraries loaded when it is entered
import scipy.linalg  # noqa: F401
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from gyroval.rom.errors import UsageError
from gyroval.validation.tasks.cache import TaskCache
from gyroval.validation.tasks.task import Task, _resolve, result_problem

#: BLAS/OpenMP threads of one task: parallelism is across tasks (one per worker); more BLAS threads
#: only spin on the ROM's small matrices (docs/validation.md, "Workers")
TASK_BLAS_THREADS = 1


def execute(func: str, inputs: dict[str, Any]) -> dict:
    """Run one task in this process; failures become a recorded outcome, never an exception.

    A result that fails the function's :class:`ResultSpec` becomes a failure naming the bad
    field. A MemoryError is marked ``"transient": true`` (not cached: retried on the next run).
    The function runs with :data:`TASK_BLAS_THREADS` BLAS threads.
    """
    try:
        fn = _resolve(func)
        with threadpool_limits(limits=TASK_BLAS_THREADS):
            result = fn(**inputs)
    except MemoryError as exc:
        return {"outcome": "failed", "error": f"MemoryError: {exc}", "transient": True}
    except Exception as exc:  # the sweep goes on; the report lists the failure
        return {"outcome": "failed", "error": f"{type(exc).__name__}: {exc}",
                "traceback": traceback.format_exc(limit=5)}
    why = result_problem(func, result)
    if why:
        return {"outcome": "failed", "error": f"invalid result of {func}: {why}"}
    return result


#: the result of a task whose worker process died twice (not cached: the next run retries it)
WORKER_DIED = {"outcome": "failed", "error": "its worker process died (killed, or out of memory)",
               "transient": True}


def _watch_parent(main_pid: int) -> None:
    """In a pool worker: exit as soon as the main process is gone (Linux: the kernel's parent-death
    signal, which also stops a worker inside a long C++ call; elsewhere: a polling thread)."""
    parent = os.getppid()
    if sys.platform.startswith("linux") and parent == main_pid:
        PR_SET_PDEATHSIG = 1
        ctypes.CDLL(None, use_errno=True).prctl(PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent:  # the parent died before the signal was armed
        os._exit(1)

    def poll() -> None:
        while os.getppid() == parent:
            time.sleep(0.5)
        os._exit(1)

    threading.Thread(target=poll, daemon=True, name="gyroval-parent-watch").start()


def worker_pool(workers: int) -> ProcessPoolExecutor:
    """A process pool whose workers exit when this process dies (even by SIGKILL)."""
    return ProcessPoolExecutor(max_workers=workers, initializer=_watch_parent, initargs=(os.getpid(),))


def stop_pool(pool: ProcessPoolExecutor, interrupted: bool) -> None:
    """Shut ``pool`` down; when ``interrupted`` (an exception, Ctrl-C) kill its running workers
    instead of waiting for their tasks."""
    if interrupted:
        for proc in list((getattr(pool, "_processes", None) or {}).values()):  # no public API for this
            proc.kill()
    pool.shutdown(wait=not interrupted, cancel_futures=True)


def _run_on_pool(tasks: list[Task], todo: list[int], results: list, cache: TaskCache, make_pool,
                 bar, retries: int) -> None:
    """Run ``tasks[i] for i in todo`` on pools from ``make_pool()``, caching each result; when a
    worker dies (BrokenProcessPool) the unfinished tasks run again on a new pool up to
    ``retries`` times, then are reported failed (:data:`WORKER_DIED`, not cached)."""
    pending = list(todo)
    for attempt in range(retries + 1):
        pool = make_pool()
        ok = False
        try:
            futures = {pool.submit(execute, tasks[i].func, tasks[i].inputs): i for i in pending}
            for fut in as_completed(futures):
                try:
                    r = fut.result()
                except BrokenProcessPool:
                    continue
                i = futures[fut]
                results[i] = r
                cache.put(tasks[i], r)
                pending.remove(i)
                bar.update()
            ok = True
        finally:
            stop_pool(pool, interrupted=not ok)
        if not pending:
            return
        again = attempt < retries
        tqdm.write(f"gyroval: a worker process died; {len(pending)} unfinished task(s) "
                   + ("run again on a new pool" if again else "reported failed (not cached: the next run "
                      "retries them)"), file=sys.stderr)
    for i in pending:
        results[i] = dict(WORKER_DIED)
        bar.update()


def run_tasks(tasks: Iterable[Task], cache: TaskCache, workers: int = 1,
              executor: Executor | None = None, progress: bool = True,
              desc: str = "tasks", retries: int = 1) -> list[dict]:
    """Results of ``tasks`` in order, running only those not in ``cache``.

    ``executor``: any concurrent.futures executor (e.g. a Dask client's); by default a
    process pool of ``workers`` (:func:`worker_pool`; in-process when ``workers == 1``) on
    which a dead worker's unfinished tasks run once more (``retries``). Each result is cached
    as soon as it arrives (transient failures are not).
    """
    tasks = list(tasks)
    results: list[dict | None] = [cache.get(t) for t in tasks]
    todo = [i for i, r in enumerate(results) if r is None]
    bar = tqdm(total=len(tasks), initial=len(tasks) - len(todo), desc=desc, disable=not progress,
               unit="task", leave=False)
    try:
        if todo and executor is None and workers <= 1:
            for i in todo:
                results[i] = execute(tasks[i].func, tasks[i].inputs)
                cache.put(tasks[i], results[i])
                bar.update()
        elif todo and executor is None:
            _run_on_pool(tasks, todo, results, cache, lambda: worker_pool(workers), bar, retries)
        elif todo:
            futures = {executor.submit(execute, tasks[i].func, tasks[i].inputs): i for i in todo}
            for fut in as_completed(futures):
                i = futures[fut]
                results[i] = fut.result()
                cache.put(tasks[i], results[i])
                bar.update()
    finally:
        bar.close()
    return results  # type: ignore[return-value]


#: seconds to wait for a Dask scheduler before --scheduler is reported unreachable
SCHEDULER_TIMEOUT_S = 5.0


def dask_executor(scheduler: str, timeout_s: float = SCHEDULER_TIMEOUT_S) -> Executor:
    """A concurrent.futures executor on a Dask cluster at ``scheduler`` (``tcp://host:port``).

    Needs the optional extra ``dask`` (``pip install 'gyroval[dask]'``). Before a Client is made
    the address is probed (:func:`_probe_scheduler`: a TCP connection, then Dask's ``identity``
    call, each within ``timeout_s``): an address that cannot be parsed or reached, or a server
    there that is not a Dask scheduler (an HTTP server), is a :class:`UsageError` naming it.
    """
    try:
        from dask.distributed import Client
        from distributed.comm import parse_address, parse_host_port
    except ImportError:
        raise UsageError(f"--scheduler {scheduler}: the Dask executor needs the optional extra 'dask' "
                         "(pip install 'gyroval[dask]')") from None
    try:
        scheme, loc = parse_address(scheduler)
        start = time.monotonic()   # the probes together within timeout_s
        if scheme in ("tcp", "tls"):  # probe first: a failed Client prints its own errors on exit
            host, port = parse_host_port(loc)
            socket.create_connection((host, port), timeout=timeout_s).close()
        _probe_scheduler(scheduler, max(0.5, timeout_s - (time.monotonic() - start)))
        return Client(scheduler, timeout=timeout_s).get_executor()
    except UsageError:
        raise
    except (OSError, TimeoutError, ValueError) as exc:
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc) or type(exc).__name__
        raise UsageError(f"--scheduler {scheduler}: no Dask scheduler reachable there "
                         f"(tcp://host:port; {' '.join(why.split())})") from None
    except MemoryError:  # Dask read a garbage length prefix from a server that is not a scheduler
        raise UsageError(f"--scheduler {scheduler}: the server there does not speak the Dask protocol "
                         "(not a Dask scheduler)") from None


def _probe_scheduler(scheduler: str, timeout_s: float) -> None:
    """Dask's ``identity`` call on ``scheduler`` in a private event loop, ``timeout_s`` in all:
    a server that does not answer it as a scheduler is a UsageError (a Client on it would wait
    without end)."""
    from distributed.core import rpc

    async def identity():
        async with rpc(scheduler, timeout=timeout_s) as r:
            return await r.identity()

    try:
        info = asyncio.run(asyncio.wait_for(identity(), timeout_s))
    except (asyncio.TimeoutError, TimeoutError):
        raise UsageError(f"--scheduler {scheduler}: no answer to Dask's handshake within {timeout_s:g} s "
                         f"(not a Dask scheduler?)") from None
    except (OSError, EOFError, ValueError, TypeError, KeyError, MemoryError) as exc:
        raise UsageError(f"--scheduler {scheduler}: the server there does not speak the Dask protocol "
                         f"(not a Dask scheduler: {type(exc).__name__})") from None
    if not isinstance(info, dict) or info.get("type") != "Scheduler":
        kind = info.get("type") if isinstance(info, dict) else type(info).__name__
        raise UsageError(f"--scheduler {scheduler}: the server there is a Dask {kind}, not a scheduler")
