"""Independent tasks (e.g. one FEM transient), an on-disk result cache, executors.

A :class:`Task` names a top-level function (``"package.module:function"``) and its
JSON-serialisable keyword inputs. Its key hashes the function name, the inputs and the
code version (all of gyroval's sources and the exudyn/numpy/scipy versions), so changed code
never reuses a stale result. Results are JSON files written atomically (temporary file +
``os.replace``) as each task finishes: a run killed at any moment (even SIGKILL) keeps
every finished task, and a restart runs only the missing ones.

Every cache entry carries its key, function, inputs and code version and is verified when
read (docs/validation.md, "Task cache"): the key recomputed from the stored function, inputs
and code version must equal the file's name and the requested task's key, and the result
must pass its function's :class:`ResultSpec` (finite numbers; null only where declared). An
entry that fails is recomputed, and one line on stderr names the file and the reason.
Transient failures (MemoryError, a worker process that died) are never cached.

Executors: a local process pool (default; workers exit when the main process dies) or, for
clusters, any ``concurrent.futures.Executor`` such as a Dask client's (:func:`dask_executor`).
"""

from __future__ import annotations

import fnmatch
import hashlib
import importlib
import importlib.metadata
import json
import math
import os
import sys
import tempfile
import threading
import time
import traceback
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable, Iterable

# loads numpy's and scipy's BLAS here: threadpool_limits limits only the libraries loaded when it is entered
import scipy.linalg  # noqa: F401
from threadpoolctl import threadpool_limits
from tqdm import tqdm

from gyroval.rom.errors import UsageError

#: BLAS/OpenMP threads of one task: parallelism is across tasks (one per worker), and numpy's and
#: scipy's OpenBLAS pools (2 threads each by default) only spin on the ROM's small matrices: a
#: cusp task took 36.5 s wall / 42.6 s CPU with them, 33.8 s / 33.8 s with one thread, a ROM
#: point 10.1 s / 15.2 s against 9.9 s / 9.9 s (docs/validation.md, "Envelope")
TASK_BLAS_THREADS = 1


@dataclass(frozen=True)
class Task:
    """One independent computation: ``func(**inputs)`` must return a JSON-able dict."""

    func: str                         # "package.module:function"
    inputs: dict[str, Any] = field(default_factory=dict)
    label: str = ""

    @property
    def key(self) -> str:
        return task_key(self.func, self.inputs, code_version())


def task_key(func: str, inputs: dict[str, Any], code: str) -> str:
    """The cache key: a hash of the function name, the inputs and the code version."""
    payload = json.dumps({"func": func, "inputs": inputs, "code": code}, sort_keys=True, default=_json_default)
    return hashlib.sha256(payload.encode()).hexdigest()[:24]


def _json_default(obj: Any) -> Any:
    if hasattr(obj, "tolist"):
        return obj.tolist()
    if hasattr(obj, "item"):
        return obj.item()
    raise TypeError(f"task input of type {type(obj).__name__} is not JSON-serialisable")


@lru_cache(maxsize=1)
def code_version() -> str:
    """Hash of all of gyroval's sources (rom, fem, validation) and of the numerical libraries'
    versions (exudyn, numpy, scipy): part of every task key, so any code a task can run, or a
    library upgrade, invalidates cached results."""
    h = hashlib.sha256()
    for pkg in ("gyroval.rom", "gyroval.fem", "gyroval.validation"):
        roots = [Path(p) for p in importlib.import_module(pkg).__path__]
        for root, path in sorted((r, p) for r in roots for p in r.rglob("*.py")):
            h.update(f"{pkg}/{path.relative_to(root)}".encode())
            h.update(path.read_bytes())
    for dist in ("exudyn", "numpy", "scipy"):
        try:
            h.update(f"{dist}=={importlib.metadata.version(dist)}".encode())
        except importlib.metadata.PackageNotFoundError:
            h.update(f"{dist} absent".encode())
    return h.hexdigest()[:16]


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` so that readers see either the old file or the whole new one."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    umask = os.umask(0)
    os.umask(umask)
    os.fchmod(fd, 0o666 & ~umask)  # mkstemp's 0600 would make results private to this user
    try:
        with os.fdopen(fd, "w") as fh:
            fh.write(text)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


@dataclass(frozen=True)
class ResultSpec:
    """What a task function's result must hold; checked when it returns and on every cache read.

    Every result is a non-empty JSON object with a string ``outcome``; a ``"failed"`` record
    of :func:`execute` (with an ``error`` string) needs nothing else. Otherwise every
    number must be finite and no value may be null, except at the dotted paths matching a
    pattern in ``nullable`` (fnmatch: ``"p_max"``, ``"rates.*"``); ``required`` maps an
    outcome to the keys that must then be present and non-null (``{"steady": ("q_max",)}``).
    """

    nullable: tuple[str, ...] = ()
    required: dict[str, tuple[str, ...]] = field(default_factory=dict)

    def problem(self, result: Any) -> str | None:
        """Why ``result`` is not a valid result (None if it is)."""
        if not isinstance(result, dict):
            return f"result is {_type_name(result)}, not an object"
        outcome = result.get("outcome")
        if not isinstance(outcome, str) or not outcome:
            return "result has no outcome"
        if outcome == "failed" and isinstance(result.get("error"), str):
            return None
        for key in self.required.get(outcome, ()):
            if result.get(key) is None:
                return f"{key} is {'null' if key in result else 'missing'} for outcome {outcome!r}"
        return self._bad_value(result, "")

    def _bad_value(self, value: Any, path: str) -> str | None:
        if value is None:
            return None if any(fnmatch.fnmatchcase(path, pat) for pat in self.nullable) else f"{path} is null"
        if isinstance(value, float) and not math.isfinite(value):
            return f"{path} = {value} is not finite"
        items = value.items() if isinstance(value, dict) else enumerate(value) if isinstance(value, list) else ()
        for k, v in items:
            why = self._bad_value(v, f"{path}.{k}" if path else str(k))
            if why:
                return why
        return None


def task_result(nullable: Iterable[str] = (), required: dict[str, Iterable[str]] | None = None):
    """Decorator declaring a task function's :class:`ResultSpec` (undecorated: no nulls at all)."""
    spec = ResultSpec(tuple(nullable), {k: tuple(v) for k, v in (required or {}).items()})

    def mark(fn: Callable[..., dict]) -> Callable[..., dict]:
        fn.result_spec = spec
        return fn
    return mark


def _type_name(obj: Any) -> str:
    return {dict: "an object", list: "a list", str: "a string", type(None): "null"}.get(type(obj), type(obj).__name__)


def _resolve(func: str) -> Callable[..., dict]:
    module, name = func.split(":")
    return getattr(importlib.import_module(module), name)


def result_problem(func: str, result: Any) -> str | None:
    """Why ``result`` is not a valid result of task function ``func`` (None if it is)."""
    try:
        spec = getattr(_resolve(func), "result_spec", ResultSpec())
    except (ImportError, AttributeError, ValueError) as exc:
        return f"task function {func} cannot be imported ({exc})"
    return spec.problem(result)


def _canonical(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, default=_json_default)


class TaskCache:
    """Directory of finished task results, one ``<key>.json`` per task.

    An entry is ``{"key", "func", "inputs", "label", "code", "result"}``. :meth:`get` returns
    a result only if the entry is readable JSON, belongs to the requested task (stored key =
    file name = task key = the key recomputed from the stored func, inputs and code) and its
    result is valid (:class:`ResultSpec`); otherwise it says why in one line on stderr and
    returns None, so the task is recomputed.
    """

    def __init__(self, directory: str | Path):
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)

    def path(self, task: Task) -> Path:
        return self.directory / f"{task.key}.json"

    def get(self, task: Task) -> dict | None:
        p = self.path(task)
        try:
            raw = p.read_bytes()
        except FileNotFoundError:
            return None
        except IsADirectoryError:
            why, result = "is a directory, not a file", None
        except OSError as exc:
            why, result = f"cannot be read ({exc.strerror})", None
        else:
            why, result = self._verify(task, p, raw)
        if why is None:
            return result
        tqdm.write(f"gyroval: cache entry {p} {why}: recomputing {task.label or task.func}", file=sys.stderr)
        return None

    @staticmethod
    def _verify(task: Task, p: Path, raw: bytes) -> tuple[str | None, dict | None]:
        """(None, result) for a valid entry of ``task``, else (the reason, None)."""
        try:
            entry = json.loads(raw.decode("utf-8"))
        except UnicodeDecodeError:
            return "is not text (binary data)", None
        except json.JSONDecodeError as exc:
            return f"is not valid JSON ({exc.msg} at line {exc.lineno})", None
        if not isinstance(entry, dict):
            return f"is {_type_name(entry)}, not an entry object", None
        missing = [k for k in ("key", "func", "inputs", "code", "result") if k not in entry]
        if missing:
            return f"lacks {', '.join(missing)}", None
        if entry["func"] != task.func or _canonical(entry["inputs"]) != _canonical(task.inputs):
            return f"belongs to another task ({entry['func']} with other inputs)", None
        if entry["code"] != code_version():
            return f"was computed by code version {entry['code']}, not {code_version()}", None
        try:
            recomputed = task_key(entry["func"], entry["inputs"], entry["code"])
        except TypeError:
            return "holds inputs that cannot be hashed", None
        if not entry["key"] == recomputed == p.stem == task.key:
            return f"has key {entry['key']!r}, not {task.key!r} (its file name and inputs disagree)", None
        why = result_problem(task.func, entry["result"])
        if why is None and entry["result"].get("transient"):
            why = "holds a transient failure"
        return (f"holds an invalid result ({why})", None) if why else (None, entry["result"])

    def put(self, task: Task, result: dict) -> None:
        """Store ``result`` atomically; a transient failure (``"transient": true``) is not stored."""
        if result.get("transient"):
            return
        p = self.path(task)
        if p.is_dir():  # a directory in the entry's place: moved aside, never deleted
            p.rename(p.with_name(f"{p.name}.invalid-{time.time_ns()}"))
        atomic_write_text(p, json.dumps(
            {"key": task.key, "func": task.func, "inputs": task.inputs, "label": task.label,
             "code": code_version(), "result": result}, default=_json_default, indent=1))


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
        import ctypes
        import signal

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

    Needs the optional extra ``dask`` (``pip install 'gyroval[dask]'``). An address that
    cannot be parsed or reached within ``timeout_s`` is a :class:`UsageError` naming it.
    """
    try:
        from dask.distributed import Client
        from distributed.comm import parse_address, parse_host_port
    except ImportError:
        raise UsageError(f"--scheduler {scheduler}: the Dask executor needs the optional extra 'dask' "
                         "(pip install 'gyroval[dask]')") from None
    try:
        scheme, loc = parse_address(scheduler)
        if scheme in ("tcp", "tls"):  # probe first: a failed Client prints its own errors on exit
            import socket

            host, port = parse_host_port(loc)
            socket.create_connection((host, port), timeout=timeout_s).close()
        return Client(scheduler, timeout=timeout_s).get_executor()
    except (OSError, TimeoutError, ValueError) as exc:
        why = exc.strerror if isinstance(exc, OSError) and exc.strerror else str(exc) or type(exc).__name__
        raise UsageError(f"--scheduler {scheduler}: no Dask scheduler reachable there "
                         f"(tcp://host:port; {why})") from None
    except MemoryError:  # Dask read a garbage length prefix from a server that is not a scheduler
        raise UsageError(f"--scheduler {scheduler}: the server there does not speak the Dask protocol "
                         "(not a Dask scheduler)") from None
