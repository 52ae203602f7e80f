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
    keeps the order of the tasks. Start method "spawn" (no exudyn state inherited from the
    parent); each worker pays its imports (~1 s) once, at the first task. ``executor``: any
    concurrent.futures.Executor whose workers are processes that import gyroval instead (e.g. a
    Dask cluster's ``Client.get_executor()``; ``workers`` then only sizes ``warm_up``), not
    shut down by :meth:`close`. Close it (or use it as a context manager) when done."""

    def __init__(self, workers: int = 2, start_method: str = "spawn", executor=None):
        if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
            raise ValueError(f"workers = {workers!r}: must be an integer >= 1")
        self.workers = workers
        self._owned = executor is None
        self._pool = executor if executor is not None else ProcessPoolExecutor(
            max_workers=workers, mp_context=mp.get_context(start_method))

    def run(self, tasks: Sequence[tuple[MapSpec, np.ndarray]]) -> list:
        futures = [self._pool.submit(_period, spec, np.asarray(z, dtype=float)) for spec, z in tasks]
        return [f.result() for f in futures]

    def warm_up(self, spec: MapSpec, z: np.ndarray) -> None:
        """One task per worker (imports and the exudyn build of ``spec``), e.g. before timing."""
        self.run([(spec, z)] * (2 * self.workers))

    def close(self) -> None:
        if self._owned:
            self._pool.shutdown(wait=True, cancel_futures=True)

    def __enter__(self) -> "PeriodPool":
        return self

    def __exit__(self, *exc) -> None:
        self.close()
