"""What every report section shares: the run's device, settings, ROM, task cache and timings
(:class:`ReportBase`; each section is a mixin over it, validation.report.run composes them), and
the number format of the report's tables."""

from __future__ import annotations

import time
from pathlib import Path

from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams, default_params
from gyroval.validation.models import model_for
from gyroval.validation.report.settings import ReportSettings
from gyroval.validation.tasks.cache import TaskCache
from gyroval.validation.tasks.executors import execute, run_tasks, stop_pool, worker_pool
from gyroval.validation.tasks.fem import beam_initial
from gyroval.validation.tasks.task import Task


def _default_source(params: DeviceParams) -> str:
    return "built-in Table 1" if params == default_params() else "device parameters given in code"


class ReportBase:
    """One report run's state: ROM results computed in process, every FEM run a cached task
    (validation.tasks); each section returns a plain dict for its metrics and rendering."""

    def __init__(self, params: DeviceParams, settings: ReportSettings, out: Path,
                 workers: int = 1, executor=None, progress: bool = True, device_source: str | None = None,
                 modes: tuple[int, ...] = (1,), envelope_doc: dict | None = None):
        """``device_source`` names where the device came from in the report ("built-in Table 1",
        or a TOML file's path and content hash); default: Table 1 if ``params`` is it, else
        "given in code". ``modes``: ROM modes per plane; the report's ROM has modes[0], the
        others are re-scored against the same FEM results (validation.report.mode_counts)."""
        self.params, self.settings, self.out = params, settings, Path(out)
        self.device_source = device_source or _default_source(params)
        self.workers, self.executor, self.progress = workers, executor, progress
        self.envelope_doc = envelope_doc  # a `gyroval envelope` run's envelope.json (report --envelope)
        self.cache = TaskCache(self.out / "cache")
        self.modes = tuple(int(n) for n in modes)
        self.rom = GyroscopeROM(params, n_modes=self.modes[0])    # the continuation's equations
        self.rom_model = model_for("rom", params.device, n_modes=self.modes[0])
        self.op = params.operating
        self.device = params.to_dict()
        self.timings: dict[str, float] = {}
        self.rom_curves: dict = {}  # v_ac -> rom.frc.FrcCurve, filled by frc()
        self.mesh_residual_rel: float | None = None  # the mesh's first-frequency error, filled by mesh()
        self._prefetched: dict = {}   # task key -> Future of a task started by prefetch()
        self._prefetch_pool = None

    # --- helpers -------------------------------------------------------------------------
    def _run(self, tasks: list[Task], desc: str) -> list[dict]:
        """Results of ``tasks`` in order (validation.tasks.run_tasks); those started by
        :meth:`prefetch` are waited for (one whose worker died runs again here)."""
        t0 = time.perf_counter()
        early = {}
        for i, t in enumerate(tasks):
            fut = self._prefetched.pop(t.key, None)
            if fut is None:
                continue
            try:
                early[i] = fut.result()
            except Exception:   # its worker process died: run_tasks runs it again
                continue
            self.cache.put(t, early[i])
        rest = iter(run_tasks([t for i, t in enumerate(tasks) if i not in early], self.cache, workers=self.workers,
                              executor=self.executor, progress=self.progress, desc=desc))
        res = [early[i] if i in early else next(rest) for i in range(len(tasks))]
        self.timings[desc] = self.timings.get(desc, 0.0) + time.perf_counter() - t0
        return res

    def prefetch(self, tasks: list[Task]) -> None:
        """Start ``tasks`` now in the background (one worker process of its own, or the run's
        executor) so that they run beside the serial work before :meth:`_run` reads them; with
        one worker, or cached, they are left to _run. :meth:`close_prefetch` ends the process."""
        if self.executor is None and self.workers <= 1:
            return
        todo = [t for t in tasks if t.key not in self._prefetched and self.cache.get(t) is None]
        if not todo:
            return
        if self.executor is None and self._prefetch_pool is None:
            self._prefetch_pool = worker_pool(1)
        ex = self.executor if self.executor is not None else self._prefetch_pool
        for t in todo:
            self._prefetched[t.key] = ex.submit(execute, t.func, t.inputs)

    def close_prefetch(self, interrupted: bool = False) -> None:
        """End the prefetch process (killing its task when ``interrupted``); unread tasks are dropped."""
        self._prefetched.clear()
        if self._prefetch_pool is not None:
            stop_pool(self._prefetch_pool, interrupted)
            self._prefetch_pool = None

    def _device_at(self, **changes) -> dict:
        return self.params.replace(**changes).to_dict()

    def _beam_initial(self, x) -> list:
        """A ROM state x (4N,) of the report's ROM as a FEM task's ``initial`` (tasks.fem.beam_initial)."""
        return beam_initial(x, self.rom.kappa_s)


def fmt(v, spec=".3e"):
    return "—" if v is None else format(v, spec)
