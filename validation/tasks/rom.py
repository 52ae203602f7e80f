"""ROM runs as task functions (JSON in, JSON out), the counterparts of validation.tasks.fem:
a forced transient behind the model protocol (validation.models.task_model), and the ROM
periodic orbit by shooting from a stored ROM state (the chord method, to Newton's tolerance) (:func:`rom_orbit_from`, the one solve
the report and its re-scoring use; as the task :func:`rom_orbit` it is cached and runs on the
pool beside the FEM tasks)."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from gyroval.rom.calibration import Calibration, calibrated_rom
from gyroval.rom.continuation import Shooting, chord_orbit, periodic_orbit
from gyroval.rom.continuation.newton_krylov import flow_period_map
from gyroval.rom.errors import NumericalFailure
from gyroval.rom.frc import gyroscope_problem
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.rom.simulate import orbit_extrema
from gyroval.validation.models import EXTREMA, task_model
from gyroval.validation.tasks.task import Task, task_result



@task_result(nullable=(*EXTREMA, "final_state"), required={"steady": EXTREMA})
def rom_transient(device: dict, freq_hz: float, v_ac_v: float, initial_state: list[float] | None,
                  max_periods: int, steady_rtol: float, min_periods: int = 20) -> dict:
    """One forced ROM transient (the model's transient, rom.simulate) from ``initial_state`` =
    the ROM state (p, q, dp/dt_hat, dq/dt_hat) at a period start (None: the linear response);
    returns the extrema and the final state (the next sweep step's start). Steady state: the
    Aitken estimate with the first modes' free decay as its ratio floor, as the FEM's."""
    model, op = task_model("rom", device)
    res = model.transient(op.replace(v_ac_v=v_ac_v), freq_hz, start="linear", max_periods=max_periods,
                          initial=initial_state, min_periods=min_periods, steady_rtol=steady_rtol)
    fin = [float(x) for x in res.final_state]
    return {"outcome": res.outcome.value, "periods": res.periods,
            **{k: (float(getattr(res, k)) if math.isfinite(getattr(res, k)) else None) for k in EXTREMA},
            "wall_s": res.wall_s, "message": res.message,
            "final_state": fin if all(math.isfinite(x) for x in fin) else None}


def embed_state(x, n_modes: int) -> np.ndarray:
    """A ROM state x (4M,) = (p, q, a_2..a_M, b_2..b_M, rates) as an n_modes state (4 n_modes,):
    higher coordinates it lacks are 0, ones beyond n_modes dropped (rom.model's layout)."""
    x = np.asarray(x, dtype=float)
    m = len(x) // 4
    out = np.zeros(4 * n_modes)
    k = min(m, n_modes) - 1
    for half in (0, 1):   # positions, then rates
        src, dst = x[2 * m * half:2 * m * (half + 1)], out[2 * n_modes * half:2 * n_modes * (half + 1)]
        dst[:2] = src[:2]
        dst[2:2 + k] = src[2:2 + k]                                  # a_2 ..
        dst[1 + n_modes:1 + n_modes + k] = src[1 + m:1 + m + k]      # b_2 ..
    return out


def rom_orbit_from(rom: GyroscopeROM, problem, freq_hz: float, v_ac_v: float, x_guess) -> tuple[np.ndarray, dict]:
    """The ``rom`` orbit at (``freq_hz``, ``v_ac_v``) by shooting from the stored ROM state
    ``x_guess`` (of any mode count: embed_state), to Newton's tolerance by the chord method
    (chord_orbit_from): (state x (4N,), its extrema p_max .. q_min). Raises RuntimeError or
    FloatingPointError where it finds no orbit."""
    x, ext, _ = chord_orbit_from(rom, problem, freq_hz, v_ac_v, x_guess)
    return x, ext


def chord_orbit_from(rom: GyroscopeROM, problem, freq_hz: float, v_ac_v: float, x_guess,
                     jacobian: np.ndarray | None = None) -> tuple[np.ndarray, dict, np.ndarray]:
    """rom_orbit_from by the chord method from ``jacobian`` (None: the variational equations at
    the start; where the chord method does not converge, Newton: periodic_orbit): (state x (4N,),
    its extrema, the shooting Jacobian (4N, 4N) for a nearby orbit, or None)."""
    par = rom.par(freq_hz, v_ac_v)
    start = embed_state(x_guess, rom.n_modes)
    try:
        x, J = chord_orbit(problem, par, start, jacobian=jacobian)
    except NumericalFailure:   # Newton's own iteration
        x, J = periodic_orbit(problem, par, x_guess=start), None
    return x, orbit_extrema(rom, x, par), J


def orbit_multipliers(problem, x, par) -> np.ndarray:
    """The Floquet multipliers (complex, largest modulus first) of the ROM orbit from x (4N,)
    at ``par``: eigenvalues of its monodromy from the variational equations (one shooting
    flow, rom.continuation.shooting), exact to the integration's accuracy. At the report's fold
    probes they agree with a 4-step central-difference Arnoldi run on the flow to <= 2e-9, at a
    fifth of its cost."""
    sh = Shooting()
    mu = np.linalg.eigvals(sh.evaluate(problem, sh.unknowns_from_orbit(problem, x, par), par, [0]).monodromy())
    return mu[np.argsort(-np.abs(mu))]


#: this module, as the Task function prefix
ROM_TASKS = "gyroval.validation.tasks.rom"


def _task_rom(device: dict, n_modes: int, calibration: dict | None) -> GyroscopeROM:
    """The ``n_modes`` ROM of a task's ``device`` or, with ``calibration`` (rom.calibration.Calibration
    fields), the solid-calibrated single-mode ROM."""
    params = DeviceParams.from_dict(device)
    if calibration is not None:
        return calibrated_rom(params, Calibration(**calibration))
    return GyroscopeROM(params, n_modes=int(n_modes))


@task_result(nullable=("x", "mu_max", *EXTREMA))
def rom_orbit(device: dict, n_modes: int, freq_hz: float, v_ac_v: float, x_guess: list[float],
              multipliers: bool = False, calibration: dict | None = None) -> dict:
    """One ROM periodic orbit at (``freq_hz``, ``v_ac_v``) by shooting from the ROM state
    ``x_guess`` (:func:`rom_orbit_from`, the in-process solve: the same values), of
    the ``n_modes`` ROM of ``device`` or, with ``calibration`` (rom.calibration.Calibration
    fields), of the solid-calibrated single-mode ROM; with ``multipliers`` also its largest
    Floquet multiplier modulus (:func:`orbit_multipliers`). Outcomes
    "converged" (state ``x`` (4N,), extrema / g) or "no-orbit" (``message``: Newton's)."""
    rom = _task_rom(device, n_modes, calibration)
    problem = gyroscope_problem(rom)
    try:
        x, ext = rom_orbit_from(rom, problem, freq_hz, v_ac_v, x_guess)
    except (RuntimeError, FloatingPointError, np.linalg.LinAlgError) as exc:
        return {"outcome": "no-orbit", "message": str(exc), "x": None, "mu_max": None, **{k: None for k in EXTREMA}}
    mu = None
    if multipliers:
        mu = float(np.max(np.abs(orbit_multipliers(problem, x, rom.par(freq_hz, v_ac_v)))))
    return {"outcome": "converged", "x": [float(v) for v in x], "mu_max": mu,
            **{k: float(ext[k]) for k in EXTREMA}}


def rom_orbit_task(device: dict, n_modes: int, freq_hz: float, v_ac_v: float, x_guess, label: str,
                   multipliers: bool = False, calibration: dict | None = None) -> Task:
    """The one builder of a :func:`rom_orbit` task."""
    return Task(f"{ROM_TASKS}:rom_orbit", {
        "device": device, "n_modes": int(n_modes), "freq_hz": float(freq_hz), "v_ac_v": float(v_ac_v),
        "x_guess": [float(v) for v in x_guess], "multipliers": bool(multipliers), "calibration": calibration}, label)


@dataclass(frozen=True)
class _Value:
    """One evaluation of :class:`RomMapInFrequency` (the fields of a period map's value)."""

    state: np.ndarray | None
    extrema: np.ndarray | None
    outcome: str


class RomMapInFrequency:
    """P(x, lam) of a ROM's one-period flow (rom.continuation.newton_krylov.flow_period_map) at
    f = lam f_ref_hz and ``v_ac_v``, extrema as the solid's (p_max, p_min, q_max, q_min), for
    fem.solid.folds.locate_fold."""

    def __init__(self, rom, v_ac_v: float, f_ref_hz: float):
        self.rom, self.v_ac_v, self.f_ref_hz = rom, float(v_ac_v), float(f_ref_hz)
        self.problem = gyroscope_problem(rom)

    def __call__(self, x: np.ndarray, lam: float) -> _Value:
        v = flow_period_map(self.problem, self.rom.par(lam * self.f_ref_hz, self.v_ac_v))(np.asarray(x, float))
        if v.state is None:
            return _Value(None, None, v.outcome)
        n, e = len(x), v.extrema
        return _Value(v.state, np.array([e[0], e[n], e[1], e[n + 1]]), "ok")


def rom_fold(rom, v_ac_v: float, freq_hz: float, x0) -> dict:
    """The fold of ``rom`` nearest to the ROM state x0 (4N,) at freq_hz (fem.solid.folds's
    method on the ROM's flow): {outcome, freq_hz (None without a fold), q_pp, periods, message}."""
    from gyroval.fem.solid.folds import locate_fold

    res = locate_fold(RomMapInFrequency(rom, v_ac_v, freq_hz), np.asarray(x0, float), 1.0, check_multiplier=False)
    return {"outcome": res.outcome, "freq_hz": res.freq_hz, "q_pp": res.q_pp, "periods": res.periods,
            "message": res.message}


@task_result(nullable=("freq_hz", "q_pp"))
def rom_fold_task_fn(device: dict, n_modes: int, freq_hz: float, v_ac_v: float, x0: list[float],
                     calibration: dict | None = None) -> dict:
    """:func:`rom_fold` of the ``n_modes`` ROM of ``device`` or, with ``calibration``
    (rom.calibration.Calibration fields), of the solid-calibrated single-mode ROM."""
    return rom_fold(_task_rom(device, n_modes, calibration), v_ac_v, freq_hz, x0)


def rom_fold_task(device: dict, n_modes: int, freq_hz: float, v_ac_v: float, x0, label: str,
                  calibration: dict | None = None) -> Task:
    """The one builder of a :func:`rom_fold_task_fn` task."""
    return Task(f"{ROM_TASKS}:rom_fold_task_fn", {
        "device": device, "n_modes": int(n_modes), "freq_hz": float(freq_hz), "v_ac_v": float(v_ac_v),
        "x0": [float(v) for v in x0], "calibration": calibration}, label)


def orbit_of(result: dict) -> tuple:
    """(state x (4N,), extrema dict) of a converged :func:`rom_orbit` result; raises RuntimeError
    with Newton's message for "no-orbit" (as the in-process solve raises)."""
    if result.get("outcome") != "converged":
        raise RuntimeError(result.get("message") or result.get("error") or f"ROM orbit {result.get('outcome')}")
    return np.asarray(result["x"], dtype=float), {k: result[k] for k in EXTREMA}
