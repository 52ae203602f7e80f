"""How a CLI command meets the terminal: clean stdout, one-line errors, exit codes.

* While a command computes, everything printed goes to stderr: Python's ``sys.stdout`` is
  pointed at ``sys.stderr`` and file descriptor 1 at descriptor 2 (C-level prints; worker
  processes started meanwhile inherit it). exudyn prints its warnings on stdout; with this
  the command's result, written afterwards, is the only thing on stdout (``--json`` parses).
* Exit codes (gyroval.rom.errors): 0 result (pull-in, not converged included), 1 numerical
  failure or regression, 2 usage error, 130 interrupted. A usage error or a numerical failure
  is one line on stderr; any other exception is a bug and keeps its traceback.
* A file that cannot be written or read for a reason of the file system is one line naming
  the file: a path the user gave that cannot be used (:data:`PATH_ERRNOS`: too long, no
  permission, read-only file system) is a usage error (2); a full disk or quota
  (:data:`SPACE_ERRNOS`) a failure of the run (1). Every output is written atomically
  (validation.files.atomic_write_bytes), so nothing half-written is left.
"""

from __future__ import annotations

import contextlib
import errno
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

#: file-system errors of a path the user gave: a usage error (exit 2)
PATH_ERRNOS = frozenset({errno.ENAMETOOLONG, errno.EACCES, errno.EPERM, errno.EROFS, errno.ENOTDIR, errno.EISDIR,
                         errno.ELOOP})
#: the file system ran out of room (disk, quota, file-size limit): the run failed (exit 1)
SPACE_ERRNOS = frozenset({errno.ENOSPC, errno.EDQUOT, errno.EFBIG})


def file_system_error(exc: OSError) -> tuple[int, str] | None:
    """(exit code, one line) for a file-system OSError of PATH_ERRNOS or SPACE_ERRNOS, else None."""
    if exc.errno not in PATH_ERRNOS | SPACE_ERRNOS:
        return None
    name = errno.errorcode.get(exc.errno, str(exc.errno))
    where = f"{exc.filename}: " if exc.filename else ""
    code = EXIT_USAGE if exc.errno in PATH_ERRNOS else EXIT_FAILURE
    return code, f"{'error' if code == EXIT_USAGE else 'cannot write'}: {where}{exc.strerror or name} ({name})"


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
    except OSError as exc:
        known = file_system_error(exc)
        if known is None:
            raise
        code, line = known
        print(f"gyroval {command}: {line}", file=sys.stderr)
        return code
    try:
        for text in outputs:
            sys.stdout.write(text)
        sys.stdout.flush()
    except BrokenPipeError:  # e.g. `gyroval params | head`
        with contextlib.suppress(OSError):
            sys.stderr.close()
        os.dup2(os.open(os.devnull, os.O_WRONLY), 1)  # no second error at interpreter exit
    return code
