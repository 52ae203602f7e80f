"""How a CLI command meets the terminal: clean stdout, one-line errors, exit codes.

* While a command computes, everything printed goes to stderr: Python's ``sys.stdout`` is
  pointed at ``sys.stderr`` and file descriptor 1 at descriptor 2 (C-level prints; worker
  processes started meanwhile inherit it). exudyn prints its warnings on stdout; with this
  the command's result, written afterwards, is the only thing on stdout (``--json`` parses).
* Exit codes (gyroval.rom.errors): 0 result (pull-in, not converged included), 1 numerical
  failure or regression, 2 usage error, 130 interrupted. A usage error or a numerical failure
  is one line on stderr; any other exception is a bug and keeps its traceback.
"""

from __future__ import annotations

import contextlib
import os
import sys
import traceback
from typing import Callable, Iterator

import numpy as np

from gyroval.rom.errors import EXIT_FAILURE, EXIT_INTERRUPTED, EXIT_USAGE, NumericalFailure, UsageError

#: exceptions that are a computation failing, not a bug: numpy's singular matrices, an integrator
#: or a nonlinear solve failing (FloatingPointError; a plain RuntimeError only when rom/ or fem/
#: raised it: their solvers report "did not converge" that way, see _raised_by_models)
NUMERICAL = (NumericalFailure, np.linalg.LinAlgError, FloatingPointError, RuntimeError)
#: RuntimeError subclasses that are programming errors
_BUGS = (RecursionError, NotImplementedError)


def _is_model_file(filename: str) -> bool:
    path = filename.replace(os.sep, "/")
    return any(part in path for part in ("/gyroval/rom/", "/gyroval/fem/", "/rom/", "/fem/"))


def _raised_by_models(exc: BaseException) -> bool:
    """The innermost frame of the traceback lies in rom/ or fem/ (or a library they called)."""
    frames = traceback.extract_tb(exc.__traceback__)
    ours = [i for i, f in enumerate(frames) if _is_model_file(f.filename)]
    # raised in a model file, or in a library called from one (exudyn, scipy) rather than from
    # the validation layer
    return bool(ours) and all(not ("/validation/" in f.filename.replace(os.sep, "/")) for f in frames[ours[-1]:])


def _numerical(exc: BaseException) -> bool:
    if isinstance(exc, _BUGS):
        return False
    if isinstance(exc, (NumericalFailure, np.linalg.LinAlgError, FloatingPointError)):
        return True
    return _raised_by_models(exc)  # a plain RuntimeError


@contextlib.contextmanager
def stdout_to_stderr() -> Iterator[None]:
    """Send Python-level and C-level stdout to stderr for the duration of the block."""
    sys.stdout.flush()
    try:
        saved = os.dup(1)
    except OSError:  # no file descriptor 1 (closed): nothing to redirect at the C level
        saved = None
    if saved is not None:
        os.dup2(2, 1)
    try:
        with contextlib.redirect_stdout(sys.stderr):
            yield
    finally:
        sys.stderr.flush()
        if saved is not None:
            os.dup2(saved, 1)
            os.close(saved)


def where(exc: BaseException) -> str:
    """The innermost gyroval frame of a traceback, as ``module.function`` (else the last frame)."""
    frames = traceback.extract_tb(exc.__traceback__)
    ours = [f for f in frames if "gyroval" in f.filename or "/rom/" in f.filename or "/fem/" in f.filename
            or "/validation/" in f.filename]
    f = (ours or frames or [None])[-1]
    if f is None:
        return "?"
    name = os.path.splitext(os.path.basename(f.filename))[0]
    return f"{name}.{f.name} (line {f.lineno})"


def run(command: str, func: Callable[[], None], outputs: list[str]) -> int:
    """Run ``func`` (which appends its stdout text to ``outputs``) and return the exit code."""
    code = 0
    try:
        with stdout_to_stderr():
            func()
    except UsageError as exc:
        print(f"gyroval {command}: error: {exc}", file=sys.stderr)
        code = EXIT_USAGE
    except KeyboardInterrupt:
        print(f"gyroval {command}: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except NUMERICAL as exc:
        if not _numerical(exc):
            raise
        msg = " ".join(str(exc).split()) or type(exc).__name__
        # a NumericalFailure's message says where; other exceptions get their innermost gyroval frame
        loc = "" if isinstance(exc, NumericalFailure) else f" in {where(exc)}: {type(exc).__name__}"
        print(f"gyroval {command}: numerical failure{loc}: {msg}", file=sys.stderr)
        code = EXIT_FAILURE
    except SystemExit as exc:  # a command's own exit status (regress: 1 when worse)
        code = int(exc.code or 0)
    try:
        for text in outputs:
            sys.stdout.write(text)
        sys.stdout.flush()
    except BrokenPipeError:  # e.g. `gyroval params | head`
        with contextlib.suppress(OSError):
            sys.stderr.close()
        os.dup2(os.open(os.devnull, os.O_WRONLY), 1)  # no second error at interpreter exit
    return code
