"""FEM runs as task functions: JSON in, JSON out (for validation.tasks executors and caches).

Each function builds the FEM behind the model protocol (validation.models.task_model) and
calls one protocol method (statics, frequencies, transient, periodic_orbit); its own exudyn
system is built there, so tasks run in parallel processes. Inputs are plain dicts and
floats; the device travels as ``DeviceParams.to_dict()``. The mesh study and the fold
continuation are not protocol analyses (gyroval.fem.convergence, gyroval.fem.frc).
"""

from __future__ import annotations

import math

import numpy as np

from gyroval.rom.params import DeviceParams

from gyroval.validation.jsonutil import jsonable
from gyroval.validation.models import EXTREMA, task_model
from gyroval.validation.tasks.task import Task, task_result


def _finite(x: float) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


@task_result(nullable=(*EXTREMA, "excitation_hz", "final_state", "history_q_pp.*"),
             required={"steady": EXTREMA})
def fem_transient(device: dict, freq_hz: float, v_ac_v: float, n_elements: int,
                  initial: list[float] | None, max_periods: int, steps_per_period: int,
                  steady_rtol: float, min_periods: int = 20, period_correction: bool = True,
                  initial_state: dict | None = None, return_state: bool = False,
                  contraction: float | None = None) -> dict:
    """One forced exudyn transient to steady state (the model's transient, Aitken rule; with
    ``contraction`` < 1, its ratio capped there: fem.transient.simulate's steady_r_max). Start:
    ``initial`` = ROM (p, q, dp/dt, dq/dt) in 1/s mapped onto the beam, or ``initial_state`` =
    a FemState dict (the ``final_state`` of an earlier run with ``return_state``, e.g. the
    previous sweep step); neither: rest."""
    from gyroval.fem import FemState, RomState

    model, op = task_model("fem", device, elements=n_elements, steps_per_period=steps_per_period,
                           period_correction=period_correction)
    if initial_state is not None:
        init = FemState.from_dict(initial_state)
    else:
        init = RomState(*initial) if initial is not None else None
    res = model.transient(op.replace(v_ac_v=v_ac_v), freq_hz, start="rest", max_periods=max_periods, initial=init,
                          min_periods=min_periods, steady_rtol=steady_rtol, steady_estimate="aitken",
                          **({"steady_r_max": contraction} if contraction is not None else {}))
    history = res.history if res.history is not None else ()
    return {"outcome": res.outcome.value, "periods": res.periods,
            **{k: _finite(getattr(res, k)) for k in EXTREMA},
            "wall_s": res.wall_s, "steps": res.details["steps"], "message": res.message,
            "excitation_hz": _finite(res.excitation_hz),
            "history_q_pp": [_finite(h[2] - h[3]) for h in history],
            **({"final_state": res.final_state.to_dict() if res.final_state else None} if return_state else {})}


@task_result()
def fem_modes(device: dict, n_elements: int) -> dict:
    """The model's linear frequencies: eigen solve about the static state (Omega = 0) or
    ring-down fit (Omega != 0; sense / drive paired as the ROM's, rom.interface.pair_sense_drive)."""
    model, op = task_model("fem", device, elements=n_elements)
    res = model.frequencies(op)
    out = {"outcome": "ok", "method": res.details["method"], "sense_hz": res.sense_hz, "drive_hz": res.drive_hz}
    if "quality_factors" in res.details:  # the ring-down fit's
        out.update(quality_factors=[float(q) for q in res.details["quality_factors"]],
                   fit_rms=res.details["fit_rms"], wall_s=res.details["wall_s"])
    return out


@task_result(nullable=("sense_deflection_m", "drive_deflection_m", "reason"),
             required={"ok": ("sense_deflection_m", "drive_deflection_m")})
def fem_static(device: dict, n_elements: int) -> dict:
    """Static CoM deflections under the device's V_DC (Omega = 0; the model's statics without
    the pull-in search)."""
    model, op = task_model("fem", device, elements=n_elements)
    st = model.statics(op, pullin=False)
    return {"outcome": "ok" if st.has_equilibrium else "no-equilibrium",
            "sense_deflection_m": _finite(st.sense_deflection_m),
            "drive_deflection_m": _finite(st.drive_deflection_m), "reason": st.message}


@task_result(nullable=("pullin_voltage_v", "bracket_v.1"), required={"ok": ("pullin_voltage_v",)})
def fem_pullin(device: dict, n_elements: int) -> dict:
    """Static pull-in (the model's statics); a device stable up to the search bound is the
    outcome ``no-pullin`` (voltage and upper bracket null, the message says the bound), never a
    NaN voltage."""
    model, op = task_model("fem", device, elements=n_elements)
    st = model.statics(op)
    if not st.has_pullin:
        return {"outcome": "no-pullin", "pullin_voltage_v": None, "bracket_v": [st.pullin_bracket_v[0], None],
                "message": st.pullin_message}
    return {"outcome": "ok", "pullin_voltage_v": st.pullin_voltage_v, "bracket_v": list(st.pullin_bracket_v)}


@task_result(nullable=("rates.*",))  # a rate is undefined (null) where an error does not vary
def fem_convergence(device: dict, elements: list[int], formulations: list[str]) -> dict:
    from gyroval.fem.convergence import rates, run_study

    rows = run_study(DeviceParams.from_dict(device).device, elements=tuple(elements), formulations=tuple(formulations))
    return {"outcome": "ok", "rows": [r.__dict__ for r in rows], "rates": jsonable(rates(rows))}


def task_initial(state) -> list:
    """A fem.states.RomState as the ``initial`` of fem_transient / fem_orbit (the inverse of
    ``RomState(*initial)``): (p, q, dp/dt, dq/dt in 1/s), plus its higher modal coordinates
    for N > 1 modes."""
    return [state.p, state.q, state.dp_dt, state.dq_dt] + ([list(state.higher)] if state.higher else [])


def beam_initial(x, kappa_s: float) -> list:
    """The one ROM -> beam start map of the FEM tasks: an N-mode ROM state x (4N,) of a ROM with
    time scale ``kappa_s`` (s) as the tasks' ``initial`` (fem.states.RomState.from_rom, all N modes)."""
    from gyroval.fem.states import RomState  # exudyn loads only where a FEM task is planned

    return task_initial(RomState.from_rom(x, kappa_s))


@task_result(nullable=(*EXTREMA, "residual", "mu_max"),
             required={"converged": (*EXTREMA, "residual")})
def fem_orbit(device: dict, freq_hz: float, v_ac_v: float, n_elements: int, initial: list[float],
              steps_per_period: int, tol: float, max_periods: int, multipliers: bool = True) -> dict:
    """The FEM periodic orbit at ``freq_hz`` (the model's periodic_orbit: Newton-Krylov shooting
    on the one-period map with the full-Newton finish, fem.orbit; docs/fem-model.md), started
    from ``initial`` = a ROM orbit (p, q, dp/dt, dq/dt in 1/s) mapped onto the beam, with its 6
    dominant Floquet multipliers (``multipliers`` False: none, ``mu_max`` null). Outcomes:
    "converged", "not-converged" (residual given),
    "pull-in", "failed" (error given). Extrema / g. One-period integrations: ``periods`` =
    ``newton_periods`` + ``multiplier_periods`` (checking and refining the multipliers), and
    ``other_periods`` besides them (e.g. an end state)."""

    from gyroval.fem import RomState

    model, op = task_model("fem", device, elements=n_elements, steps_per_period=steps_per_period)
    res = model.periodic_orbit(op.replace(v_ac_v=v_ac_v), freq_hz, initial=RomState(*initial), tol=tol,
                               max_periods=max_periods, end_state=False, multipliers=multipliers)
    outcome = res.outcome.value
    mu = [[float(m.real), float(m.imag)] for m in res.multipliers]
    out = {"outcome": outcome, **{k: _finite(float(getattr(res, k))) for k in EXTREMA},
           "residual": _finite(res.residual), "multipliers": mu,
           "mu_max": float(np.max(np.abs(res.multipliers))) if mu else None,
           "periods": int(res.periods_integrated), "newton_periods": int(res.newton_periods),
           "multiplier_periods": int(res.multiplier_periods), "other_periods": int(res.other_periods),
           "full_newton": res.full_newton,
           "newton_steps": int(res.newton_steps), "message": res.message, "wall_s": res.wall_s}
    if outcome == "failed":
        out["error"] = res.message or "exudyn solver failed in the period map"
    return out


@task_result(nullable=("freq_hz", "q_pp", "p_pp", "mu_max"), required={"fold": ("freq_hz", "q_pp", "p_pp", "mu_max")})
def fem_fold(device: dict, v_ac_v: float, start_freq_hz: float, initial: list[float], band_side: int,
             n_elements: int, steps_per_period: int, full_newton: bool = False, newton_tol: float | None = None) -> dict:
    """The FEM fold next to a stable FEM orbit at ``start_freq_hz`` by a short Newton-Picard
    continuation towards it (gyroval.fem.frc.fem_fold), from ``initial`` = a ROM orbit (p, q,
    dp/dt, dq/dt in 1/s) mapped onto the beam; ``newton_tol``: its corrector's (and fold
    event's) tolerance instead of fem.frc.NEWTON_TOL. Outcomes "fold" / "no-fold" (message)."""
    from gyroval.fem import RomState
    from gyroval.fem.frc import fem_fold as run_fold

    params = DeviceParams.from_dict(device)
    return run_fold(params.device, params.operating.replace(v_ac_v=v_ac_v), start_freq_hz, RomState(*initial),
                    int(band_side), n_elements=n_elements, steps_per_period=steps_per_period, full_newton=full_newton,
                    options=None if newton_tol is None else {"newton_tol": newton_tol, "event_newton_tol": newton_tol})


@task_result(nullable=("freq_hz", "q_pp", "mu_max", "fit_error_hz", "q_pp_residual_rel", "location_residual_hz"),
             required={"fold": ("freq_hz", "q_pp", "mu_max", "fit_error_hz", "q_pp_residual_rel",
                                "location_residual_hz")})
def fem_fold_direct(device: dict, v_ac_v: float, start_freq_hz: float, initial: list[float], band_side: int,
                    fold_estimate_hz: float, n_elements: int, steps_per_period: int) -> dict:
    """The FEM fold next to ``initial`` = a ROM orbit (p, q, dp/dt, dq/dt in 1/s) mapped onto the
    beam at ``start_freq_hz``, by the direct solve (gyroval.fem.fold_direct: orbits on the branch
    parameterised by the slow Floquet direction, the extremum of the frequency), the first step
    sized by ``fold_estimate_hz`` (FEM Hz). Outcomes "fold" / "no-fold" (message)."""
    from gyroval.fem import RomState
    from gyroval.fem.fold_direct import fem_fold_direct as run_fold

    params = DeviceParams.from_dict(device)
    return run_fold(params.device, params.operating.replace(v_ac_v=v_ac_v), start_freq_hz, RomState(*initial),
                    int(band_side), fold_estimate_hz, n_elements=n_elements, steps_per_period=steps_per_period)


def orbit_task(device: dict, freq_hz: float, v_ac_v: float, n_elements: int, initial: list, steps_per_period: int,
               tol: float, max_periods: int, label: str, multipliers: bool = True) -> Task:
    """The one builder of a :func:`fem_orbit` task: the FEM periodic orbit of ``device`` (a task's
    device dict) at ``freq_hz`` and ``v_ac_v`` on ``n_elements`` elements, started from
    ``initial`` (:func:`beam_initial`), to relative residual ``tol`` within ``max_periods``;
    ``multipliers`` False: without Floquet multipliers (an input only then)."""
    return Task(f"{__name__}:fem_orbit", {
        "device": device, "freq_hz": float(freq_hz), "v_ac_v": float(v_ac_v), "n_elements": int(n_elements),
        "initial": initial, "steps_per_period": int(steps_per_period), "tol": float(tol),
        "max_periods": int(max_periods), **({} if multipliers else {"multipliers": False})}, label)
