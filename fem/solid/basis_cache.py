"""A disk cache of the reduced basis (fem.solid.reduced.ReducedBasis; docs/solid-model.md,
"The basis cache"): one ``.npz`` file per basis, named by a key that hashes everything the basis
depends on, so a repeated command reads the basis instead of meshing, assembling and solving
again.

* Key: SHA-256 of the canonical JSON of the format version, the device (``Device.to_dict()``),
  every solid setting (``SolidSettings.to_dict()``) and the NGSolve version (another Netgen
  meshes differently).
* Entry: the basis' arrays and a JSON header (the key's payload, the array layout and a SHA-256
  checksum over every array's name, dtype, shape and bytes). On read the payload must equal the
  one asked for and the checksum must match; otherwise the entry is corrupt or foreign: it is
  rebuilt, and the rebuild is said on stderr.
* Write: to a temporary file in the cache directory, then ``os.replace`` onto the entry (atomic
  on one file system: a reader sees the old entry or the new one, never half of one).
* Default location: ``$XDG_CACHE_HOME/gyroval/solid`` (``~/.cache/gyroval/solid`` when
  XDG_CACHE_HOME is unset).
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import sys
import tempfile
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

from .reduced import PatchQuadrature, ReducedBasis

#: version of the entry layout (and of what the basis holds): a change makes every old entry
#: foreign (a different key), never misread
FORMAT_VERSION = 1


def default_cache_dir() -> Path:
    """$XDG_CACHE_HOME/gyroval/solid, or ~/.cache/gyroval/solid."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "gyroval" / "solid"


def _ngsolve_version() -> str:
    from . import _ngsolve

    return str(getattr(_ngsolve.ngsolve(), "__version__", "?"))


def key_payload(device, settings) -> dict:
    """What the basis depends on: format version, device, solid settings, NGSolve version."""
    return {"format": FORMAT_VERSION, "device": device.to_dict(), "settings": settings.to_dict(),
            "ngsolve": _ngsolve_version()}


def _canonical(obj) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=float)


def cache_key(payload: dict) -> str:
    """SHA-256 hex digest of the payload's canonical JSON."""
    return hashlib.sha256(_canonical(payload).encode()).hexdigest()


# --- ReducedBasis <-> named arrays -------------------------------------------------------------
def _to_arrays(basis: ReducedBasis) -> tuple[list[tuple[str, np.ndarray]], dict]:
    arrays = [("psi", basis.psi), ("clamped_hz", basis.clamped_hz), ("stiffness", basis.stiffness),
              ("mass", basis.mass)]
    for name, pq in basis.patches.items():
        arrays += [(f"patch.{name}.points_m", pq.points_m), (f"patch.{name}.weights_m2", pq.weights_m2),
                   (f"patch.{name}.normal", pq.normal)]
    arrays += [(f"shape.{k}", v) for k, v in basis.patch_shapes.items()]
    arrays += [(f"point.{k}", v) for k, v in basis.points.items()]
    arrays += [(f"inv.{k}", v) for k, v in basis.invariants.items()]
    meta = {"n_modes": int(basis.n_modes), "patches": list(basis.patches), "static_dropped": list(basis.static_dropped),
            "eigen_residual": float(basis.eigen_residual), "info": basis.info}
    meta["scalars"] = [k for k, v in arrays if np.ndim(v) == 0]   # e.g. the invariants' mass: a float again
    return [(k, np.asarray(v)) for k, v in arrays], meta


def _from_arrays(arrays: dict[str, np.ndarray], meta: dict) -> ReducedBasis:
    arrays = {k: (float(v) if k in meta["scalars"] else v) for k, v in arrays.items()}

    def group(prefix: str) -> dict[str, np.ndarray]:
        return {k[len(prefix):]: v for k, v in arrays.items() if k.startswith(prefix)}

    patches = {n: PatchQuadrature(n, arrays[f"patch.{n}.points_m"], arrays[f"patch.{n}.weights_m2"],
                                  arrays[f"patch.{n}.normal"]) for n in meta["patches"]}
    return ReducedBasis(int(meta["n_modes"]), arrays["psi"], arrays["clamped_hz"], arrays["stiffness"],
                        arrays["mass"], patches, group("shape."), group("point."), group("inv."),
                        tuple(meta["static_dropped"]), float(meta["eigen_residual"]), dict(meta["info"]))


def _checksum(arrays: list[tuple[str, np.ndarray]]) -> str:
    h = hashlib.sha256()
    for name, a in arrays:
        h.update(f"{name}|{a.dtype.str}|{a.shape}|".encode())
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


# --- read / write ------------------------------------------------------------------------------
class BadEntry(Exception):
    """An entry that cannot be used: unreadable, foreign (another key's payload) or corrupt."""


def write_entry(path: Path, basis: ReducedBasis, payload: dict) -> None:
    """The basis and its header to ``path``, atomically (temporary file + os.replace)."""
    arrays, meta = _to_arrays(basis)
    header = {"payload": payload, "names": [k for k, _ in arrays], "checksum": _checksum(arrays), "meta": meta}
    blob = np.frombuffer(_canonical(header).encode(), dtype=np.uint8)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=path.name + ".", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            np.savez(f, header=blob, **{f"a{i}": a for i, (_, a) in enumerate(arrays)})
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def read_entry(path: Path, payload: dict) -> ReducedBasis:
    """The basis stored at ``path`` if its header's payload equals ``payload`` and its checksum
    matches its arrays; BadEntry (saying which) otherwise."""
    try:
        with np.load(path, allow_pickle=False) as z:
            header = json.loads(bytes(z["header"]).decode())
            names = header["names"]
            arrays = [(n, z[f"a{i}"]) for i, n in enumerate(names)]
    except (OSError, ValueError, KeyError, TypeError, EOFError, UnicodeDecodeError, zipfile.BadZipFile) as exc:
        raise BadEntry(f"unreadable ({type(exc).__name__}: {exc})") from None
    if _canonical(header.get("payload")) != _canonical(payload):
        raise BadEntry("foreign (stored for another device, settings, format or NGSolve version)")
    if _checksum(arrays) != header.get("checksum"):
        raise BadEntry("corrupt (content checksum differs)")
    try:
        return _from_arrays(dict(arrays), header["meta"])
    except (KeyError, TypeError, ValueError) as exc:
        raise BadEntry(f"incomplete ({type(exc).__name__}: {exc})") from None


@dataclass(frozen=True)
class CacheOutcome:
    """How the basis was obtained: ``source`` "cache" (read), "built" (no entry), "rebuilt" (bad
    entry) or "uncached" (no cache directory); the entry's ``path``; ``wall_s`` read or build time."""

    source: str
    path: Path | None
    wall_s: float
    reason: str = ""


def _note(text: str) -> None:
    print(f"gyroval: {text}", file=sys.stderr, flush=True)


def cached_basis(device, settings, cache_dir: str | os.PathLike | None,
                 build: Callable[[], ReducedBasis] | None = None,
                 note: Callable[[str], None] = _note) -> tuple[ReducedBasis, CacheOutcome]:
    """The reduced basis of ``device`` with ``settings`` from ``cache_dir`` (None: no cache, built
    every time), built by ``build`` (default fem.solid.reduced.device_basis) and stored when the
    entry is missing, unreadable, foreign or corrupt. ``note`` (default: one line on stderr)
    says each outcome: read (with its time), built and stored (with its time), a bad entry
    rebuilt, a cache directory that cannot be written (the basis is then returned uncached)."""
    if build is None:
        from .reduced import device_basis

        def build():
            return device_basis(device, settings)

    t0 = time.perf_counter()
    if cache_dir is None:
        return build(), CacheOutcome("uncached", None, time.perf_counter() - t0)
    payload = key_payload(device, settings)
    path = Path(cache_dir) / f"basis-{cache_key(payload)}.npz"
    source, reason = "built", ""
    if path.exists():
        try:
            basis = read_entry(path, payload)
            wall = time.perf_counter() - t0
            note(f"solid basis read from the cache {path} in {wall:.2f} s")
            return basis, CacheOutcome("cache", path, wall)
        except BadEntry as exc:
            source, reason = "rebuilt", str(exc)
            note(f"solid basis cache entry {path} is {reason}: rebuilding it")
    basis = build()
    try:
        write_entry(path, basis, payload)
    except OSError as exc:
        note(f"solid basis not cached: cannot write {path} ({exc.strerror or exc})")
        return basis, CacheOutcome("uncached", None, time.perf_counter() - t0, str(exc))
    wall = time.perf_counter() - t0
    note(f"solid basis built in {wall:.1f} s and cached at {path}")
    return basis, CacheOutcome(source, path, wall, reason)
