"""The one way every output file is written: atomically (a temporary file in the target's
directory, flushed, synced, then ``os.replace``), so a reader sees the old file or the whole new
one and a failed write (ENOSPC, EFBIG, EACCES, ...) leaves nothing half-written; JSON never holds
``NaN`` (null instead); figures rendered in memory first."""

from __future__ import annotations

import io
import json
import os
import tempfile
from pathlib import Path
from typing import Any

from gyroval.validation.jsonutil import jsonable


def atomic_write_text(path: Path, text: str) -> None:
    """Write ``text`` to ``path`` so that readers see either the old file or the whole new one."""
    atomic_write_bytes(path, text.encode())


def atomic_write_json(path: Path, obj: Any, indent: int = 1) -> None:
    """``obj`` as JSON (numpy values to Python, NaN and inf to null: never a bare ``NaN``), atomically."""
    atomic_write_text(path, json.dumps(jsonable(obj), indent=indent, allow_nan=False))


def save_figure(fig, path: Path, **savefig_kw) -> Path:
    """A matplotlib figure rendered in memory (format from the suffix) and written atomically."""
    buf = io.BytesIO()
    fig.savefig(buf, format=Path(path).suffix.lstrip(".") or "png", **savefig_kw)
    atomic_write_bytes(path, buf.getvalue())
    return Path(path)


def atomic_write_bytes(path: Path, data: bytes) -> None:
    """Every output's one write: a temporary file in the target's directory, flushed and synced,
    then ``os.replace``; on any error (ENOSPC, EFBIG, EACCES, ...) the temporary file is removed
    and the error raised with ``filename`` = ``path``, so nothing half-written is left."""
    path = Path(path)
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name[:200]}.", suffix=".tmp")
        umask = os.umask(0)
        os.umask(umask)
        os.fchmod(fd, 0o666 & ~umask)  # mkstemp's 0600 would make results private to this user
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except OSError as exc:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        if exc.filename is None or exc.filename == tmp:
            exc.filename = str(path)
        raise
    except BaseException:
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)
        raise
