"""FEM runs as task functions: JSON in, JSON out (for validation.tasks executors and caches).

Each function builds its own exudyn system (gyroval.fem does), so tasks run in parallel
processes. Inputs are plain dicts and floats; the device travels as ``DeviceParams.to_dict()``.
"""

from __future__ import annotations

import math

from gyroval.rom.interface import outcome_of  # the models' outcomes under the shared names
from gyroval.rom.params import DeviceParams

from .jsonutil import jsonable
from .tasks import task_result

EXTREMA = ("p_max", "p_min", "q_max", "q_min")

def _finite(x: float) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


@task_result(nullable=(*EXTREMA, "excitation_hz", "final_state", "history_q_pp.*"),
             required={"steady": EXTREMA})
def fem_transient(device: dict, freq_hz: float, v_ac_v: float, n_elements: int,
                  initial: list[float] | None, max_periods: int, steps_per_period: int,
                  steady_rtol: float, min_periods: int = 20, period_correction: bool = True,
                  initial_state: dict | None = None, return_state: bool = False) -> dict:
    """One forced exudyn transient to steady state. Start: ``initial`` = ROM (p, q, dp/dt,
    dq/dt) in 1/s mapped onto the beam, or ``initial_state`` = a FemState dict (the
    ``final_state`` of an earlier run with ``return_state``, e.g. the previous sweep step)."""
    from gyroval.fem import FemState, RomState, simulate

    params = DeviceParams.from_dict(device)
    if initial_state is not None:
        init = FemState.from_dict(initial_state)
    else:
        init = RomState(*initial) if initial is not None else None
    res = simulate(params, freq_hz, v_ac_v=v_ac_v, n_elements=n_elements, initial=init,
                   max_periods=max_periods, min_periods=min_periods, steps_per_period=steps_per_period,
                   steady_rtol=steady_rtol,
                   steady_estimate="aitken", period_correction=period_correction)
    return {"outcome": outcome_of(res.outcome).value, "periods": res.periods,
            "p_max": _finite(res.p_max), "p_min": _finite(res.p_min),
            "q_max": _finite(res.q_max), "q_min": _finite(res.q_min),
            "wall_s": res.wall_s, "steps": res.steps, "message": res.message,
            "excitation_hz": _finite(getattr(res, "excitation_hz", math.nan)),
            "history_q_pp": [_finite(h[2] - h[3]) for h in res.history],
            **({"final_state": res.final_state.to_dict() if res.final_state else None} if return_state else {})}


@task_result()
def fem_modes(device: dict, n_elements: int) -> dict:
    """Eigenfrequencies about the static state (Omega = 0) or ring-down fit (Omega != 0)."""
    from gyroval.fem import modes, ringdown

    params = DeviceParams.from_dict(device)
    if params.omega_rad_s == 0.0:
        r = modes(params, n_elements=n_elements)
        return {"outcome": "ok", "method": "eigen", "sense_hz": r.sense_hz, "drive_hz": r.drive_hz}
    rd = ringdown(params, n_elements=n_elements)
    lo, hi = (float(f) for f in rd.natural_frequencies_hz)  # undamped, integrator error removed
    return {"outcome": "ok", "method": "ring-down", "low_hz": lo, "high_hz": hi,
            "quality_factors": [float(q) for q in rd.quality_factors], "fit_rms": rd.fit_rms,
            "wall_s": rd.wall_s}


@task_result(nullable=("sense_deflection_m", "drive_deflection_m", "reason"),
             required={"ok": ("sense_deflection_m", "drive_deflection_m")})
def fem_static(device: dict, n_elements: int) -> dict:
    """Static CoM deflections under the device's V_DC (Omega = 0)."""
    from gyroval.fem import static_equilibrium

    st = static_equilibrium(DeviceParams.from_dict(device), n_elements=n_elements)
    return {"outcome": "ok" if st.has_equilibrium else "no-equilibrium",
            "sense_deflection_m": _finite(st.sense_deflection_m),
            "drive_deflection_m": _finite(st.drive_deflection_m), "reason": st.reason}


@task_result(nullable=("pullin_voltage_v", "bracket_v.1"), required={"ok": ("pullin_voltage_v",)})
def fem_pullin(device: dict, n_elements: int) -> dict:
    """Static pull-in; a device stable up to the search bound is the outcome ``no-pullin``
    (voltage and upper bracket null, the message says the bound), never a NaN voltage."""
    from gyroval.fem import static_pullin

    r = static_pullin(DeviceParams.from_dict(device), n_elements=n_elements)
    if not r.has_pullin:
        return {"outcome": "no-pullin", "pullin_voltage_v": None, "bracket_v": [r.bracket_v[0], None],
                "message": r.message}
    return {"outcome": "ok", "pullin_voltage_v": r.pullin_voltage_v, "bracket_v": list(r.bracket_v)}


@task_result(nullable=("rates.*",))  # a rate is undefined (null) where an error does not vary
def fem_convergence(device: dict, elements: list[int], formulations: list[str]) -> dict:
    from gyroval.fem.convergence import rates, run_study

    rows = run_study(DeviceParams.from_dict(device), elements=tuple(elements), formulations=tuple(formulations))
    return {"outcome": "ok", "rows": [r.__dict__ for r in rows], "rates": jsonable(rates(rows))}


def task_initial(state) -> list:
    """A fem.states.RomState as the ``initial`` of fem_transient / fem_orbit (the inverse of
    ``RomState(*initial)``): (p, q, dp/dt, dq/dt in 1/s), plus its higher modal coordinates
    for N > 1 modes."""
    return [state.p, state.q, state.dp_dt, state.dq_dt] + ([list(state.higher)] if state.higher else [])


@task_result(nullable=(*EXTREMA, "residual", "mu_max"),
             required={"converged": (*EXTREMA, "residual")})
def fem_orbit(device: dict, freq_hz: float, v_ac_v: float, n_elements: int, initial: list[float],
              steps_per_period: int, tol: float, max_periods: int) -> dict:
    """The FEM periodic orbit at ``freq_hz`` by Newton-Krylov shooting on the one-period map
    (gyroval.fem.period_map, rom.continuation.newton_krylov; docs/fem-model.md), started from
    ``initial`` = a ROM orbit (p, q, dp/dt, dq/dt in 1/s) mapped onto the beam, with its 6
    dominant Floquet multipliers (Arnoldi, central differences). Outcomes: "converged",
    "not-converged" (residual given), "pull-in", "failed" (error given). Extrema / g."""
    import time

    import numpy as np

    from gyroval.fem import RomState
    from gyroval.fem.orbit import solve_fem_orbit
    from gyroval.fem.period_map import FemPeriodMap

    t0 = time.perf_counter()
    fmap = FemPeriodMap(DeviceParams.from_dict(device), freq_hz, v_ac_v=v_ac_v, n_elements=n_elements,
                        steps_per_period=steps_per_period)
    z0 = fmap.vector_from_state(RomState(*initial))
    res, periods, restarted = solve_fem_orbit(fmap, z0, tol, max_periods)
    outcome = outcome_of(res.outcome).value
    ext = res.extrema if res.extrema is not None else [math.nan] * 4
    mu = [[float(m.real), float(m.imag)] for m in res.multipliers]
    out = {"outcome": outcome, **{k: _finite(float(v)) for k, v in zip(EXTREMA, ext[:4])},
           "residual": _finite(res.residual), "multipliers": mu,
           "mu_max": float(np.max(np.abs(res.multipliers))) if mu else None,
           "periods": int(periods), "newton_periods": int(res.newton_periods), "restarted": restarted,
           "full_newton": restarted,
           "newton_steps": int(res.newton_steps), "message": res.message,
           "wall_s": time.perf_counter() - t0}
    if outcome == "failed":
        out["error"] = res.message or "exudyn solver failed in the period map"
    return out


@task_result(nullable=("freq_hz", "q_pp", "mu_max"), required={"fold": ("freq_hz", "q_pp", "mu_max")})
def fem_fold(device: dict, v_ac_v: float, start_freq_hz: float, initial: list[float], band_side: int,
             n_elements: int, steps_per_period: int, full_newton: bool = False) -> dict:
    """The FEM fold next to a stable FEM orbit at ``start_freq_hz`` by a short Newton-Picard
    continuation towards it (gyroval.fem.frc.fem_fold), from ``initial`` = a ROM orbit (p, q,
    dp/dt, dq/dt in 1/s) mapped onto the beam. Outcomes "fold" / "no-fold" (message)."""
    from gyroval.fem import RomState
    from gyroval.fem.frc import fem_fold as run_fold

    return run_fold(DeviceParams.from_dict(device), v_ac_v, start_freq_hz, RomState(*initial), int(band_side),
                    n_elements=n_elements, steps_per_period=steps_per_period, full_newton=full_newton)
