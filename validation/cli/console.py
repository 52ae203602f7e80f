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

#: exceptions that are a computation failing, not a bug: gyroval's NumericalFailure (rom/ and
#: fem/ raise it for solver failures), numpy's singular matrices, an integrator failing
#: (FloatingPointError). A plain RuntimeError is a bug and keeps its traceback.
NUMERICAL = (NumericalFailure, np.linalg.LinAlgError, FloatingPointError)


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
        msg = " ".join(str(exc).split()) or type(exc).__name__
        # the innermost gyroval frame, and the type where it is not gyroval's own
        loc = f" in {where(exc)}" + ("" if isinstance(exc, NumericalFailure) else f": {type(exc).__name__}")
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
