"""A task: a named top-level function (``"package.module:function"``) and its JSON inputs; its
key (function, inputs, code version) and the result check (:class:`ResultSpec`)."""

from __future__ import annotations

import fnmatch
import hashlib
import importlib
import importlib.metadata
import json
import math
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any, Callable, Iterable

# the one atomic write of every output, used by the cache (and re-exported for the writers)
from gyroval.validation.files import atomic_write_bytes, atomic_write_json, atomic_write_text, save_figure  # noqa: F401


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
