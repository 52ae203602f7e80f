"""One-period integrations of the FEM on a process pool (the engine's batches of independent
periods, rom.continuation.batch; docs/fem-model.md, "Parallel periods").

A task is one drive period of a FemPeriodMap from a given vector z. The map is named by its
inputs (:class:`MapSpec`: device, operating point, frequency, mesh, steps, period correction, Newton
settings); each worker builds the exudyn system of a spec once and keeps it (the last
``KEEP`` specs per worker), and returns the period's value (PeriodMapValue: arrays, extrema,
FemState). A period depends only on z and the spec (the map carries no state between calls:
measured bit for bit), so the pool's values equal the serial ones exactly.
"""

from __future__ import annotations

import multiprocessing as mp
from collections import OrderedDict
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Sequence

import numpy as np

from gyroval.rom.device import Device, OperatingPoint

__all__ = ["MapSpec", "PeriodPool", "serial_values"]

#: exudyn systems kept per worker (a continuation alternates between 2-3 frequencies)
KEEP = 4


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


def _period(spec: MapSpec, z: np.ndarray):
    """Worker task: one period of spec's map from z (the map built on first use, then kept)."""
    m = _MAPS.get(spec)
    if m is None:
        m = _MAPS[spec] = spec.build()
        while len(_MAPS) > KEEP:
            _MAPS.popitem(last=False)
    else:
        _MAPS.move_to_end(spec)
    return m(z)


def serial_values(tasks: Sequence[tuple[MapSpec, np.ndarray]]) -> list:
    """The tasks' values in this process (the reference the pool must reproduce)."""
    return [_period(spec, z) for spec, z in tasks]


class PeriodPool:
    """``workers`` processes running one-period tasks (spec, z) -> PeriodMapValue. ``run``
    keeps the order of the tasks. ``inline``: the calling process is one of the
    ``workers`` (``workers - 1`` processes are spawned; :meth:`run` integrates the first task of
    each batch here while the processes do the rest), so a batch of ``workers`` periods runs on
    ``workers`` cores without an idle caller, and one period less per batch is pickled (default
    False: ``workers`` processes, the caller waiting). Start
    method "spawn" (no exudyn state inherited from the parent); each process pays its imports
    (~1 s) once, at its first task. ``executor``: any concurrent.futures.Executor whose workers
    are processes that import gyroval instead (e.g. a Dask cluster's ``Client.get_executor()``;
    ``workers`` then only sizes the batches and ``warm_up``; no inline task), not shut down by
    :meth:`close`. Close it (or use it as a context manager) when done."""

    def __init__(self, workers: int = 2, start_method: str = "spawn", executor=None, inline: bool = False):
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers = {workers!r}: must be an integer >= 1")
        self.workers = workers
        self._owned = executor is None
        self.inline = bool(inline) and executor is None
        processes = workers - 1 if self.inline else workers
        self._pool = executor if executor is not None else (ProcessPoolExecutor(
            max_workers=processes, mp_context=mp.get_context(start_method)) if processes > 0 else None)

    def run(self, tasks: Sequence[tuple[MapSpec, np.ndarray]], local=None) -> list:
        """The tasks' values, in order. ``local``: the caller's own map of the tasks' spec (all
        tasks of one spec; called as local(z)), used for the inline tasks instead of this
        process's cache of maps."""
        tasks = [(spec, np.asarray(z, dtype=float)) for spec, z in tasks]
        if not tasks:
            return []
        head = 1 if self.inline else 0
        futures = [self._pool.submit(_period, spec, z) for spec, z in tasks[head:]] if self._pool else []
        first = []
        if head:
            spec, z = tasks[0]
            first = [local(z) if local is not None else _period(spec, z)]
        if self._pool is None:   # one worker: the caller alone
            first += [local(z) if local is not None else _period(spec, z) for spec, z in tasks[1:]]
        return first + [f.result() for f in futures]

    def warm_up(self, spec: MapSpec, z: np.ndarray) -> None:
        """One task per worker (imports and the exudyn build of ``spec``), e.g. before timing."""
        self.run([(spec, z)] * (2 * self.workers))

    def close(self) -> None:
        if self._owned and self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)

    def __enter__(self) -> "PeriodPool":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
