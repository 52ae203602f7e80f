"""The three kinds of failure every gyroval layer raises (docs/cli.md, "Exit codes").

* :class:`UsageError` - bad input: the message names the field (CLI option or TOML key), the
  value and the allowed range. The CLI prints it as one line and exits with code 2.
* :class:`NumericalFailure` - a computation that should have worked did not (a linear solve, an
  integrator, a solver that cannot start): the message says what failed and where. Exit code 1.
* Physical outcomes (pull-in, no static equilibrium, not converged) are *results*, not
  exceptions: they are returned in the result types with an outcome and the CLI exits 0.

They live in the bottom layer so that the ROM, the FEM and the validation layer raise the same
types; ``ParameterError`` (rom.params) is a ``UsageError``.
"""

from __future__ import annotations

__all__ = ["GyrovalError", "UsageError", "NumericalFailure", "EXIT_USAGE", "EXIT_FAILURE",
           "EXIT_INTERRUPTED"]

#: Exit codes of the CLI: 0 result (outcomes included), 1 numerical failure or regression,
#: 2 usage error, 130 interrupted (Ctrl-C).
EXIT_FAILURE = 1
EXIT_USAGE = 2
EXIT_INTERRUPTED = 130


class GyrovalError(Exception):
    """Base of gyroval's own errors."""


class UsageError(GyrovalError, ValueError):
    """Bad input; the message names the field, the value and the allowed range (exit 2)."""


class NumericalFailure(GyrovalError, RuntimeError):
    """A computation failed; the message says what failed and where (exit 1)."""
