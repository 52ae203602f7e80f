"""Independent tasks (e.g. one FEM transient), an on-disk result cache, executors.

A :class:`Task` names a top-level function (``"package.module:function"``) and its
JSON-serialisable keyword inputs. Its key hashes the function name, the inputs and the
code version (a hash of the ``rom`` and ``fem`` sources), so a changed model never
reuses a stale result. Results are JSON files written atomically (temporary file +
``os.replace``) as each task finishes: a run killed at any moment (even SIGKILL) keeps
every finished task, and a restart runs only the missing ones.

Executors: a local process pool (default) or, for clusters, any
``concurrent.futures.Executor`` such as ``dask.distributed.Client(...).get_executor()``.
"""

from __future__ import annotations

import hashlib
import importlib
import importlib.metadata
import json
import os
import tempfile
import traceback
from concurrent.futures import Executor, ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable, Iterable

from tqdm import tqdm


@dataclass(frozen=True)
class Task:
    """One independent computation: ``func(**inputs)`` must return a JSON-able dict."""

    func: str                         # "package.module:function"
    inputs: dict[str, Any] = field(default_factory=dict)
    label: str = ""

    @property
    def key(self) -> str:
        payload = json.dumps({"func": self.func, "inputs": self.inputs, "code": code_version()},
                             sort_keys=True, default=_json_default)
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


class TaskCache:
    """Directory of finished task results, one ``<key>.json`` per task."""

    def __init__(self, directory: str | Path):
        self.directory = Path(directory)
        self.directory.mkdir(parents=True, exist_ok=True)

    def path(self, task: Task) -> Path:
        return self.directory / f"{task.key}.json"

    def get(self, task: Task) -> dict | None:
        p = self.path(task)
        if not p.exists():
            return None
        try:
            return json.loads(p.read_text())["result"]
        except (json.JSONDecodeError, KeyError):
            return None  # cannot happen with atomic writes; treat as missing

    def put(self, task: Task, result: dict) -> None:
        atomic_write_text(self.path(task), json.dumps(
            {"func": task.func, "inputs": task.inputs, "label": task.label, "code": code_version(),
             "result": result}, default=_json_default, indent=1))


def execute(func: str, inputs: dict[str, Any]) -> dict:
    """Run one task in this process; failures become a recorded outcome, never an exception."""
    module, name = func.split(":")
    try:
        fn: Callable[..., dict] = getattr(importlib.import_module(module), name)
        return fn(**inputs)
    except Exception as exc:  # the sweep goes on; the report lists the failure
        return {"outcome": "failed", "error": f"{type(exc).__name__}: {exc}",
                "traceback": traceback.format_exc(limit=5)}


def run_tasks(tasks: Iterable[Task], cache: TaskCache, workers: int = 1,
              executor: Executor | None = None, progress: bool = True,
              desc: str = "tasks") -> list[dict]:
    """Results of ``tasks`` in order, running only those not in ``cache``.

    ``executor``: any concurrent.futures executor (e.g. a Dask client's); by default a
    process pool of ``workers`` (in-process when ``workers == 1``). Each result is cached
    as soon as it arrives.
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
        elif todo:
            own = executor is None
            ex = ProcessPoolExecutor(max_workers=workers) if own else executor
            try:
                futures = {ex.submit(execute, tasks[i].func, tasks[i].inputs): i for i in todo}
                for fut in as_completed(futures):
                    i = futures[fut]
                    results[i] = fut.result()
                    cache.put(tasks[i], results[i])
                    bar.update()
            finally:
                if own:
                    ex.shutdown(cancel_futures=True)
    finally:
        bar.close()
    return results  # type: ignore[return-value]


def dask_executor(scheduler: str) -> Executor:
    """A concurrent.futures executor on a Dask cluster at ``scheduler`` (``tcp://host:port``).

    Needs the optional extra ``dask`` (``pip install 'gyroval[dask]'``).
    """
    try:
        from dask.distributed import Client
    except ImportError:
        raise RuntimeError("the Dask executor needs the optional extra 'dask' "
                           "(pip install 'gyroval[dask]')") from None
    return Client(scheduler).get_executor()
