"""One-period integrations of the FEM on worker processes (the engine's batches of independent
periods, rom.continuation.batch; docs/fem-model.md, "Parallel periods").

A task is one drive period of a FemPeriodMap from a given vector z. The map is named by its
inputs (:class:`MapSpec`: device, operating point, frequency, mesh, steps, period correction, Newton
settings); each worker builds the exudyn system of a spec once and keeps it (the last
``KEEP`` specs per worker), and returns the period's value (PeriodMapValue: arrays, extrema,
FemState). A period depends only on z and the spec (the map carries no state between calls:
measured bit for bit), so the pool's values equal the serial ones exactly.

:class:`PeriodPool`'s own workers are spawned processes, each fed through its own pipe by the
calling thread itself: a task is written to the pipe before the caller starts its inline period
and its value is read when the caller next needs it, so no helper thread of the caller competes
for the GIL with the caller's exudyn run (whose user functions are Python, every step). A spec
goes to each worker once and is then named by a number.
"""

from __future__ import annotations

import multiprocessing as mp
import pickle
import signal
import traceback
import weakref
from collections import OrderedDict, deque
from dataclasses import dataclass
from multiprocessing.connection import wait
from typing import Sequence

import numpy as np

from gyroval.rom.device import Device, OperatingPoint

__all__ = ["MapSpec", "PeriodPool", "serial_values"]

#: exudyn systems kept per worker (a continuation alternates between 2-3 frequencies)
KEEP = 4
#: tasks written ahead to each worker process (the next one waits in its pipe, so the worker
#: starts it at once while the caller is still in its own period; a few kB each, far inside a
#: pipe's buffer, so neither side's write ever blocks)
AHEAD = 2


@dataclass(frozen=True)
class MapSpec:
    """The inputs that define a FemPeriodMap (its constructor's arguments; SI)."""

    device: Device
    op: OperatingPoint           # spin, both biases, v_ac
    freq_hz: float
    n_elements: int
    steps_per_period: int
    period_correction: bool
    newton_rtol: float
    full_newton: bool

    def build(self):
        from .period_map import FemPeriodMap

        return FemPeriodMap(self.device, self.op, self.freq_hz, self.n_elements, self.steps_per_period,
                            self.period_correction, self.newton_rtol, self.full_newton)


_MAPS: OrderedDict = OrderedDict()   # per worker process: MapSpec -> FemPeriodMap


def _map_of(spec: MapSpec):
    """This process's map of spec (built on first use, then kept: the last KEEP)."""
    m = _MAPS.get(spec)
    if m is None:
        m = _MAPS[spec] = spec.build()
        while len(_MAPS) > KEEP:
            _MAPS.popitem(last=False)
    else:
        _MAPS.move_to_end(spec)
    return m


def _period(spec: MapSpec, z: np.ndarray):
    """Worker task: one period of spec's map from z."""
    return _map_of(spec)(z)


def _serve(conn) -> None:
    """Worker process loop: ("spec", key, MapSpec) registers a spec, ("build", key) builds its
    map ahead of its tasks; (key, batch, index, z) runs
    one period and answers (batch, index, True, value) or (batch, index, False, traceback text);
    (batch, index, False, (exception, traceback text)); None or a closed pipe ends it. Ctrl-C is
    the caller's to handle (it closes the pool)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    specs: dict = {}
    while True:
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
        if msg is None:
            return
        if msg[0] == "spec":
            specs[msg[1]] = msg[2]
            continue
        if msg[0] == "build":
            try:
                _map_of(specs[msg[1]])
            except Exception:   # the task that needs the map raises it
                pass
            continue
        key, batch, index, z = msg
        try:
            out = (batch, index, True, _period(specs[key], z))
        except Exception as exc:
            out = (batch, index, False, (exc, traceback.format_exc()))
        try:
            try:
                conn.send(out)
            except (pickle.PicklingError, TypeError, AttributeError):   # an exception that does not pickle
                conn.send((batch, index, False, (RuntimeError(out[3][1]), out[3][1])))
        except (BrokenPipeError, OSError):
            return


def _shutdown(procs: list, conns: list, unread: list) -> None:
    """Ends the worker processes: a stop message and a closed pipe (a worker still holding tasks,
    e.g. of a batch interrupted by Ctrl-C, is terminated at once), SIGTERM after 10 s."""
    for p, c, k in zip(procs, conns, unread):
        if k:
            p.terminate()
        try:
            c.send(None)
        except (BrokenPipeError, OSError):
            pass
        c.close()
    for p in procs:
        p.join(timeout=10)
        if p.is_alive():
            p.terminate()
            p.join()


def serial_values(tasks: Sequence[tuple[MapSpec, np.ndarray]]) -> list:
    """The tasks' values in this process (the reference the pool must reproduce)."""
    return [_period(spec, z) for spec, z in tasks]


class PeriodPool:
    """``workers`` periods at a time, one-period tasks (spec, z) -> PeriodMapValue; ``run``
    keeps the order of the tasks. ``inline`` (default): the calling process is one of the
    ``workers`` (``workers - 1`` processes are spawned; :meth:`run` integrates its share of each
    batch here while the processes do the rest), so a batch of ``workers`` periods runs on
    ``workers`` cores without an idle caller, one period less per batch goes through a pipe and
    one worker is never waited for (``workers`` 1: no process at all); False: ``workers``
    processes, the caller waiting. The processes start at once (start method
    "spawn": no exudyn state inherited from the parent; each pays its imports, ~1 s, in the
    background) and run the tasks fed to them by :meth:`run` (module docstring): the tasks of a
    batch are dealt round robin, ``AHEAD`` written ahead per worker, and a slot that runs out
    takes the next unstarted task of another. ``executor``: any concurrent.futures.Executor whose
    workers are processes that import gyroval instead (e.g. a Dask cluster's
    ``Client.get_executor()``; ``workers`` then only sizes the batches and ``warm_up``; no inline
    task), not shut down by :meth:`close`. Close it (or use it as a context manager) when done."""

    def __init__(self, workers: int = 2, start_method: str = "spawn", executor=None, inline: bool = True):
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers = {workers!r}: must be an integer >= 1")
        self.workers = workers
        self._executor = executor
        self.inline = bool(inline) and executor is None
        self._procs: list = []
        self._conns: list = []
        self._keys: dict = {}            # MapSpec -> key
        self._sent: list = []            # per worker: the keys it holds
        self._unread: list = []          # per worker: answers not yet read (of any batch)
        self._batch = 0
        self._broken = ""                # why the pool cannot run (a worker process ended)
        if executor is None:
            ctx = mp.get_context(start_method)
            for _ in range(workers - 1 if self.inline else workers):
                mine, theirs = ctx.Pipe(duplex=True)
                proc = ctx.Process(target=_serve, args=(theirs,), daemon=not mp.current_process().daemon)
                proc.start()
                theirs.close()
                self._procs.append(proc)
                self._conns.append(mine)
                self._sent.append(set())
                self._unread.append(0)
        self._finalizer = weakref.finalize(self, _shutdown, self._procs, self._conns, self._unread)

    @property
    def pids(self) -> tuple[int, ...]:
        """Process ids of the pool's own worker processes (none with an external executor)."""
        return tuple(p.pid for p in self._procs)

    def run(self, tasks: Sequence[tuple[MapSpec, np.ndarray]], local=None) -> list:
        """The tasks' values, in order. ``local``: the caller's own map of the tasks' spec (all
        tasks of one spec; called as local(z)), used for the inline tasks instead of this
        process's cache of maps."""
        tasks = [(spec, np.asarray(z, dtype=float)) for spec, z in tasks]
        if not tasks:
            return []
        if self._executor is not None:
            futures = [self._executor.submit(_period, spec, z) for spec, z in tasks]
            return [f.result() for f in futures]
        if self._broken:
            raise RuntimeError(f"PeriodPool is unusable: {self._broken}")
        return self._run(tasks, local)   # an interrupted batch leaves answers that the next one discards

    def _run(self, tasks: list, local) -> list:
        n, w = len(tasks), len(self._procs)
        self._batch += 1
        out: list = [None] * n
        slots = w + (1 if self.inline else 0)
        plans = [deque(range(j + (1 if self.inline else 0), n, slots)) for j in range(w)]
        own = deque(range(0, n, slots)) if self.inline or w == 0 else deque()
        busy = [0] * w                  # this batch's tasks written to worker j and not yet answered
        left = n

        def give(j, i):
            self._send(j, tasks[i][0], i, tasks[i][1])
            busy[j] += 1

        def top_up():                   # AHEAD tasks of its own share per worker; an idle one takes
            for j in range(w):          # the last unstarted task of the longest other share
                while busy[j] < AHEAD and plans[j]:
                    give(j, plans[j].popleft())
            for j in range(w):
                donors = [q for q in plans if q] + ([own] if len(own) > 1 else [])
                if busy[j] == 0 and donors:
                    give(j, max(donors, key=len).pop())

        def read(j):
            nonlocal left
            batch, i, ok, value = self._recv(j)
            if batch != self._batch:    # an answer of an interrupted batch
                return
            if not ok:                  # the task's exception, as the serial call raises it
                exc, text = value
                exc.add_note(f"in PeriodPool worker process {self._procs[j].pid}:\n{text}")
                raise exc
            busy[j] -= 1
            out[i] = value
            left -= 1

        top_up()
        while left:
            i = None
            if own:
                i = own.popleft()
            elif self.inline or w == 0:
                i = next((q.pop() for q in sorted(plans, key=len, reverse=True) if q), None)
            if i is not None:
                spec, z = tasks[i]
                out[i] = local(z) if local is not None else _period(spec, z)
                left -= 1
                for j in range(w):
                    while self._unread[j] and self._conns[j].poll():
                        read(j)
            else:
                for c in wait([self._conns[j] for j in range(w) if self._unread[j]]):
                    j = self._conns.index(c)
                    read(j)
                    while self._unread[j] and self._conns[j].poll():
                        read(j)
            top_up()
        return out

    def prepare(self, spec: MapSpec) -> None:
        """Each worker process builds spec's map now, in the background, instead of at its first
        task (FemPeriodMap calls it when it is built with this pool: the workers' builds then
        overlap the caller's own build and start)."""
        if self._broken:
            return
        for j in range(len(self._procs)):
            self._send(j, spec, None, None)

    def _send(self, j: int, spec: MapSpec, index: int | None, z: np.ndarray | None) -> None:
        """Task (index, z) of spec to worker j (index None: only spec's map built)."""
        key = self._keys.setdefault(spec, len(self._keys))
        try:
            if key not in self._sent[j]:
                self._conns[j].send(("spec", key, spec))
                self._sent[j].add(key)
            self._conns[j].send(("build", key) if index is None else (key, self._batch, index, z))
        except (BrokenPipeError, OSError) as exc:
            raise self._dead(j, exc) from exc
        if index is not None:
            self._unread[j] += 1

    def _recv(self, j: int):
        try:
            msg = self._conns[j].recv()
        except (EOFError, OSError) as exc:
            raise self._dead(j, exc) from exc
        self._unread[j] -= 1
        return msg

    def _dead(self, j: int, exc: BaseException) -> RuntimeError:
        p = self._procs[j]
        p.join(timeout=1)
        self._broken = f"worker process {p.pid} ended (exit code {p.exitcode})"
        return RuntimeError(f"PeriodPool: {self._broken} ({type(exc).__name__})")

    def warm_up(self, spec: MapSpec, z: np.ndarray) -> None:
        """One task per worker (imports and the exudyn build of ``spec``), e.g. before timing."""
        self.run([(spec, z)] * (2 * self.workers))

    def close(self) -> None:
        """Ends the pool's own worker processes (an external executor is left running)."""
        self._finalizer()

    def __enter__(self) -> "PeriodPool":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
