"""Stepwise frequency sweeps, up and down, with the jump located by bisection.

A sweep is a chain of transient runs: each step starts from the previous step's final state
(``final_state`` of the task result) at the next frequency of a uniform grid. A *jump* is a
step whose drive-axis peak-to-peak amplitude A = q_max - q_min differs from the previous
step's by more than ``jump_rel`` (relative). Where a grid step does, the interval is bisected
from the last state before the change until it is shorter than ``refine_hz`` (see
:func:`_nearer_after` for the side a mid-point run belongs to); it is a jump only if, across
that short interval, the change is still larger than ``jump_rel`` or the far end is still in
transit (a steep continuous branch flattens out under bisection, a jump does not). The jump
frequency is the middle of the final interval (half its width is the uncertainty, before the
protocol's own delay: each step runs at most ``max_periods``, and just past a fold the orbit
lingers near the fold's ghost).

The chain is a generator that yields :class:`validation.tasks.Task` and receives their
results, so every step is cached on disk like any other task (an interrupted sweep replays
its finished steps from the cache and resumes), and several sweeps (up and down, FEM and ROM)
run side by side on one executor (:func:`run_chains`), each chain's next step submitted as
soon as its previous one returns. Task results need ``outcome``,
``q_max``, ``q_min`` and ``final_state`` (None when the run gives none: pull-in, failure).
"""

from __future__ import annotations

import math
from concurrent.futures import FIRST_COMPLETED, Executor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass, field
from typing import Any, Callable, Generator

import numpy as np
from tqdm import tqdm

from gyroval.rom.errors import NumericalFailure

from gyroval.validation.tasks.task import Task
from gyroval.validation.tasks.cache import TaskCache
from gyroval.validation.tasks.executors import execute, stop_pool, worker_pool

#: outcomes after which a sweep can continue from the run's final state
CONTINUABLE = ("steady", "not-converged")


@dataclass(frozen=True)
class SweepPlan:
    """A uniform grid from ``f_start_hz`` to ``f_stop_hz`` (either direction), bisection of
    jumps down to ``refine_hz``, jump threshold ``jump_rel`` on the q peak-to-peak amplitude."""

    f_start_hz: float
    f_stop_hz: float
    step_hz: float
    refine_hz: float
    jump_rel: float = 0.2
    extensions: int = 2     # a step not steady after its task's periods is run on this many times


    def __post_init__(self) -> None:
        for name in ("f_start_hz", "f_stop_hz", "step_hz", "refine_hz", "jump_rel"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v > 0):
                raise ValueError(f"{name} = {v!r}: must be a finite number > 0")
        if self.f_start_hz == self.f_stop_hz:
            raise ValueError(f"f_stop_hz = {self.f_stop_hz!r}: must differ from f_start_hz")
        if not (isinstance(self.extensions, int) and 0 <= self.extensions <= 100):
            raise ValueError(f"extensions = {self.extensions!r}: must be an integer in [0, 100]")
        if self.refine_hz > self.step_hz:
            raise ValueError(f"refine_hz = {self.refine_hz!r}: must be <= step_hz = {self.step_hz!r}")

    @property
    def direction(self) -> str:
        return "up" if self.f_stop_hz > self.f_start_hz else "down"

    def grid(self) -> np.ndarray:
        """Step frequencies, Hz, from start to stop inclusive (the last step may be shorter)."""
        n = int(math.ceil(abs(self.f_stop_hz - self.f_start_hz) / self.step_hz - 1e-9))
        sign = 1.0 if self.direction == "up" else -1.0
        f = self.f_start_hz + sign * self.step_hz * np.arange(n + 1)
        f[-1] = self.f_stop_hz
        return f

    def reversed(self) -> "SweepPlan":
        return SweepPlan(self.f_stop_hz, self.f_start_hz, self.step_hz, self.refine_hz, self.jump_rel,
                         self.extensions)


@dataclass
class SweepResult:
    """One sweep: its steps in the order they ran (grid and bisection), the jumps found."""

    direction: str
    steps: list[dict] = field(default_factory=list)   # freq_hz, kind ('grid'/'refine'), outcome, ...
    jumps: list[dict] = field(default_factory=list)   # from_hz, to_hz, jump_hz, uncertainty_hz, amplitudes
    ended: str = "completed"                           # or 'pull-in', 'failed' (the sweep stopped there)

    @property
    def first_jump_hz(self) -> float | None:
        return self.jumps[0]["jump_hz"] if self.jumps else None

    @property
    def periods(self) -> int:
        return int(sum(s.get("periods") or 0 for s in self.steps))

    @property
    def wall_s(self) -> float:
        return float(sum(s.get("wall_s") or 0.0 for s in self.steps))

    def to_dict(self) -> dict:
        return {"direction": self.direction, "steps": self.steps, "jumps": self.jumps, "ended": self.ended,
                "periods": self.periods, "wall_s": self.wall_s}


def amplitude(result: dict) -> float | None:
    """Drive-axis peak-to-peak amplitude q_max - q_min of a task result (None if missing)."""
    hi, lo = result.get("q_max"), result.get("q_min")
    return None if hi is None or lo is None else float(hi - lo)


def jumped(before: dict, after: dict, jump_rel: float) -> bool:
    """True if ``after`` is no continuation of ``before``: its amplitude differs by more than
    ``jump_rel`` relative, or the run ended without an orbit (pull-in, failure)."""
    if after.get("outcome") not in CONTINUABLE:
        return True
    a0, a1 = amplitude(before), amplitude(after)
    if a0 is None or a1 is None:
        return True
    return abs(a1 - a0) > jump_rel * max(abs(a0), 1e-300)


def _nearer_after(before: dict, mid: dict, after: dict, jump_rel: float) -> bool:
    """Bisection side: True if ``mid`` belongs with ``after``, so that the switch lies between
    ``before`` and ``mid``. A steady mid belongs to the end nearer in log amplitude; a mid
    still moving after all its runs ('not-converged') belongs with ``after`` once it is more
    than jump_rel/2 away from ``before`` (in transit: past a fold the orbit drifts off slowly
    near the fold's ghost), else with ``before`` (slow convergence on the same branch)."""
    a0, am, a1 = amplitude(before), amplitude(mid), amplitude(after)
    if mid.get("outcome") not in CONTINUABLE or am is None or am <= 0:
        return True
    if a1 is None or a1 <= 0 or after.get("outcome") not in CONTINUABLE:
        return False  # mid has an orbit, after has none: the switch lies between them
    if mid.get("outcome") != "steady":
        return abs(am / a0 - 1.0) > 0.5 * jump_rel
    return abs(math.log(am / a0)) > abs(math.log(a1 / am))


def _record(freq_hz: float, kind: str, r: dict) -> dict:
    keep = ("outcome", "periods", "runs", "p_max", "p_min", "q_max", "q_min", "wall_s", "message")
    return {"freq_hz": float(freq_hz), "kind": kind, **{k: r.get(k) for k in keep}, "amplitude": amplitude(r)}


MakeTask = Callable[[float, Any], Task]


def _settle(plan: SweepPlan, make_task: MakeTask, f: float, state: Any) -> Generator[Task, dict, dict]:
    """One step at ``f``: its task, then up to ``plan.extensions`` more from its final state
    while it is 'not-converged' (near a fold the transient crawls: the slowest multiplier -> 1;
    just past one the orbit lingers at the fold's ghost). Periods and wall time add up."""
    r = yield make_task(f, state)
    periods, wall, runs = r.get("periods") or 0, r.get("wall_s") or 0.0, 1
    while r.get("outcome") == "not-converged" and r.get("final_state") is not None and runs <= plan.extensions:
        r = yield make_task(f, r["final_state"])
        periods, wall, runs = periods + (r.get("periods") or 0), wall + (r.get("wall_s") or 0.0), runs + 1
    return {**r, "periods": periods, "wall_s": wall, "runs": runs}


def sweep_chain(plan: SweepPlan, make_task: MakeTask, start: Any = None) -> Generator[Task, dict, SweepResult]:
    """The sweep as a generator: yields each step's Task, receives its result, returns the
    SweepResult. ``make_task(freq_hz, state)`` builds a step from the previous step's
    ``final_state`` (``start`` for the first step)."""
    out = SweepResult(plan.direction)
    state, prev, prev_f = start, None, None
    for f in plan.grid():
        r = yield from _settle(plan, make_task, float(f), state)
        out.steps.append(_record(f, "grid", r))
        if prev is not None and jumped(prev, r, plan.jump_rel):
            fa, sa, ra, fb, rb = prev_f, state, prev, float(f), r
            while abs(fb - fa) > plan.refine_hz:
                fm = 0.5 * (fa + fb)
                rm = yield from _settle(plan, make_task, fm, sa)
                out.steps.append(_record(fm, "refine", rm))
                if _nearer_after(ra, rm, rb, plan.jump_rel):
                    fb, rb = fm, rm
                else:
                    fa, sa, ra = fm, rm["final_state"], rm
            # a jump stays a jump as the interval shrinks (across it: a change > jump_rel, or an
            # orbit still in transit), a steep but continuous branch does not
            if jumped(ra, rb, plan.jump_rel) or rb.get("outcome") != "steady":
                out.jumps.append({"from_hz": fa, "to_hz": fb, "jump_hz": 0.5 * (fa + fb),
                                  "uncertainty_hz": 0.5 * abs(fb - fa), "amplitude_before": amplitude(ra),
                                  "amplitude_edge": amplitude(rb), "outcome_edge": rb.get("outcome"),
                                  "amplitude_after": amplitude(r)})
        if r.get("outcome") not in CONTINUABLE or r.get("final_state") is None:
            out.ended = r.get("outcome") if r.get("outcome") not in CONTINUABLE else "failed"
            break
        state, prev, prev_f = r["final_state"], r, float(f)
    return out


def run_chains(chains: dict[str, Generator[Task, dict, SweepResult]], cache: TaskCache, workers: int = 1,
               executor: Executor | None = None, progress: bool = True,
               desc: str = "sweeps") -> dict[str, SweepResult]:
    """Run several sweep chains side by side: each chain's next step is submitted as soon as its
    previous one returns (one process pool of ``workers`` for the whole run, or ``executor``;
    in this process, one chain after the other, when ``workers == 1``). A step found in
    ``cache`` is not run again; every step is cached as it finishes."""
    done: dict[str, SweepResult] = {}
    bar = tqdm(desc=desc, unit="step", disable=not progress, leave=False)

    def advance(name: str, result: dict | None) -> Task | None:
        """Feed ``result`` to chain ``name`` (None: start it); its next task not in the cache."""
        ch = chains[name]
        try:
            task = next(ch) if result is None else ch.send(result)
            while (hit := cache.get(task)) is not None:
                bar.update()
                task = ch.send(hit)
            return task
        except StopIteration as stop:
            done[name] = stop.value
            return None

    own = executor is None and workers > 1
    ex = worker_pool(workers) if own else executor
    finished_ok = False
    try:
        if ex is None:
            for name in chains:
                task = advance(name, None)
                while task is not None:
                    r = execute(task.func, task.inputs)
                    cache.put(task, r)
                    bar.update()
                    task = advance(name, r)
            return done
        running = {}
        for name in chains:
            task = advance(name, None)
            if task is not None:
                running[ex.submit(execute, task.func, task.inputs)] = (name, task)
        while running:
            finished, _ = wait(running, return_when=FIRST_COMPLETED)
            for fut in finished:
                name, task = running.pop(fut)
                try:
                    r = fut.result()
                except BrokenProcessPool:
                    raise NumericalFailure(f"sweeps: a worker process died (killed, or out of memory) at "
                                           f"{task.label or task.func}; rerun to resume from the cache") from None
                cache.put(task, r)
                bar.update()
                nxt = advance(name, r)
                if nxt is not None:
                    running[ex.submit(execute, nxt.func, nxt.inputs)] = (name, nxt)
        finished_ok = True
        return done
    finally:
        bar.close()
        if own:
            stop_pool(ex, interrupted=not finished_ok)


def hysteresis(up: SweepResult, down: SweepResult) -> dict:
    """Jump frequencies of an up and a down sweep and the hysteresis width (up - down), Hz."""
    fu, fd = up.first_jump_hz, down.first_jump_hz
    u = [j["uncertainty_hz"] for j in up.jumps[:1] + down.jumps[:1]]
    return {"up_jump_hz": fu, "down_jump_hz": fd,
            "width_hz": (fu - fd) if fu is not None and fd is not None else None,
            "width_uncertainty_hz": sum(u) if len(u) == 2 else None}
