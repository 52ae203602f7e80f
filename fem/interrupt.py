"""An interrupt during an exudyn call reaches the caller as itself, never as a solver result.

exudyn runs the model's Python user functions (constraint, Jacobian, post-step) inside its
C++ solvers and turns any exception they raise into its own ``ModelError`` / ``SolverError``;
a KeyboardInterrupt raised there by the SIGINT handler would then read as a failed solve,
which the analyses map to a physical outcome (pull-in, solver failure). :class:`Interruptible`
wraps every exudyn call of gyroval.fem: while it is active, the handlers of SIGINT and SIGTERM
are the previous ones plus a record of the exception they raise, and on leaving the block that
exception is raised again, whatever exudyn made of it.
"""

from __future__ import annotations

import signal
import threading

#: signals whose Python handlers may raise inside an exudyn user function
SIGNALS = (signal.SIGINT, signal.SIGTERM)


class Interruptible:
    """``with Interruptible(): mbs.SolveDynamic(...)``: an exception raised by a signal handler
    during the block leaves the block as that exception (a KeyboardInterrupt stays one).

    Outside the main thread (where Python runs no signal handlers) it does nothing. Blocks nest:
    the inner one records the exception raised through the outer one's handler."""

    def __enter__(self) -> "Interruptible":
        self.raised: BaseException | None = None
        self._saved: dict[int, object] = {}
        if threading.current_thread() is threading.main_thread():
            for sig in SIGNALS:
                previous = signal.getsignal(sig)
                if callable(previous):    # SIG_DFL / SIG_IGN: no Python code runs on the signal
                    self._saved[sig] = previous
                    signal.signal(sig, self._recording(previous))
        return self

    def _recording(self, previous):
        def handler(signum, frame):
            try:
                previous(signum, frame)
            except BaseException as exc:
                if self.raised is None:
                    self.raised = exc
                raise
        return handler

    def __exit__(self, exc_type, exc, tb) -> bool:
        for sig, previous in self._saved.items():
            signal.signal(sig, previous)
        if self.raised is not None and exc is not self.raised:
            raise self.raised from None
        return False
