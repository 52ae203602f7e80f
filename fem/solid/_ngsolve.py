"""Lazy access to NGSolve/Netgen (the optional extra ``solid``): ``import gyroval.fem`` and
``import gyroval.fem.solid`` work without it; the first call that needs it raises one
:class:`UsageError` naming the extra."""

from __future__ import annotations

import importlib
from types import ModuleType

from gyroval.rom.errors import UsageError

INSTALL_HINT = "the solid model needs NGSolve: pip install 'gyroval[solid]' (ngsolve>=6.2)"


def _load(name: str) -> ModuleType:
    try:
        return importlib.import_module(name)
    except ImportError as exc:  # one line, naming the extra
        raise UsageError(f"{INSTALL_HINT} ({name} not importable: {exc})") from None


def ngsolve() -> ModuleType:
    """The ``ngsolve`` module (UsageError naming the extra when missing)."""
    return _load("ngsolve")


def occ() -> ModuleType:
    """The ``netgen.occ`` module (UsageError naming the extra when missing)."""
    return _load("netgen.occ")
