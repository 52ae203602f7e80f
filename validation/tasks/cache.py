"""The verified on-disk result cache: one ``<key>.json`` per finished task (docs/validation.md,
"Task cache")."""

from __future__ import annotations

import hashlib
import json
import sys
import time
from pathlib import Path

from tqdm import tqdm

from gyroval.validation.tasks.task import (Task, _canonical, _json_default, _type_name, atomic_write_text, code_version,
                                           result_problem, task_key)


class TaskCache:
    """Directory of finished task results, one ``<key>.json`` per task.

    An entry is ``{"key", "func", "inputs", "label", "code", "result", "checksum"}``. :meth:`get`
    returns a result only if the entry is readable JSON, belongs to the requested task (stored
    key = file name = task key = the key recomputed from the stored func, inputs and code), its
    result is valid (:class:`ResultSpec`) and not a failure, and its checksum (SHA-256 of the
    identity and the result together: :func:`entry_checksum`) verifies; otherwise it says why in
    one line on stderr and returns None, so the task is recomputed. Failures are never stored.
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
        if why:
            return f"holds an invalid result ({why})", None
        if entry["result"]["outcome"] == "failed":
            return f"holds a failure ({entry['result'].get('error', 'no message')})", None
        if entry.get("checksum") != entry_checksum(entry):
            why = "has no checksum" if "checksum" not in entry else "does not match its checksum (edited)"
            return why, None
        return None, entry["result"]

    def put(self, task: Task, result: dict) -> None:
        """Store ``result`` atomically with its checksum; a failure (``outcome`` "failed",
        transient or not) is not stored, so the next run computes it again."""
        if result.get("outcome") == "failed" or result.get("transient"):
            return
        p = self.path(task)
        if p.is_dir():  # a directory in the entry's place: moved aside, never deleted
            p.rename(p.with_name(f"{p.name}.invalid-{time.time_ns()}"))
        entry = json.loads(json.dumps(
            {"key": task.key, "func": task.func, "inputs": task.inputs, "label": task.label,
             "code": code_version(), "result": result}, default=_json_default, allow_nan=False))
        atomic_write_text(p, json.dumps({**entry, "checksum": entry_checksum(entry)}, indent=1, allow_nan=False))


#: the fields an entry's checksum covers: its identity and its result
CHECKSUM_FIELDS = ("key", "func", "inputs", "code", "result")


def entry_checksum(entry: dict) -> str:
    """SHA-256 (hex) of the entry's identity and result, as canonical JSON (sorted keys)."""
    return hashlib.sha256(_canonical({k: entry.get(k) for k in CHECKSUM_FIELDS}).encode()).hexdigest()
