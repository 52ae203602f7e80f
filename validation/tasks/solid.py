"""The solid section's task function (validation.tasks: JSON in, JSON out, cached, run on the
executors): one reduced solid (validation.models.model_for("solid", ...)) built once per task,
and every protocol analysis the section asks of it on that basis (docs/validation.md, section
"Model form: beam against solid")."""

from __future__ import annotations

import math
import time

import numpy as np

from gyroval.rom.errors import UsageError
from gyroval.validation.models import EXTREMA, task_model
from gyroval.validation.tasks.task import task_result

#: this module, as the Task function prefix
SOLID_TASKS = "gyroval.validation.tasks.solid"


def _finite(x) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


def _solid_freq_hz(o: dict, lin_hz: float | None) -> float:
    """The solid's frequency of request ``o``: its ``freq_hz``, or with ``detune_ref_hz`` (the
    linear drive frequency of the model it is compared with) freq_hz x f_lin,solid / detune_ref_hz,
    the same detuning from the solid's own linear drive frequency ``lin_hz`` at the bias."""
    ref = o.get("detune_ref_hz")
    if ref is None:
        return float(o["freq_hz"])
    if lin_hz is None:
        raise UsageError("detune_ref_hz given but the solid has no linear drive frequency at this bias")
    return float(o["freq_hz"]) * lin_hz / float(ref)


def _orbit(model, op, o: dict, tol: float, max_periods: int, lin_hz: float | None = None) -> dict:
    """One periodic orbit of the solid at ``o`` = {freq_hz, v_ac_v, initial[, detune_ref_hz, multipliers]}
    (the ROM orbit (p, q, dp/dt, dq/dt in 1/s) mapped onto the solid's first modes; the frequency
    by :func:`_solid_freq_hz`); a map or solver failure is the outcome "failed" with its message."""
    from gyroval.fem.states import RomState

    t0 = time.perf_counter()
    f = _solid_freq_hz(o, lin_hz)
    try:
        res = model.periodic_orbit(op.replace(v_ac_v=o["v_ac_v"]), f, initial=RomState(*o["initial"]),
                                   tol=tol, max_periods=max_periods, end_state=False,
                                   multipliers=o.get("multipliers", True))
    except (RuntimeError, FloatingPointError, np.linalg.LinAlgError) as exc:
        return {"freq_hz": f, "v_ac_v": o["v_ac_v"], "outcome": "failed", "error": str(exc),
                **{k: None for k in EXTREMA}, "residual": None, "mu_max": None, "periods": 0,
                "wall_s": time.perf_counter() - t0}
    mu = np.abs(np.asarray(res.multipliers))
    return {"freq_hz": f, "v_ac_v": o["v_ac_v"], "outcome": res.outcome.value,
            **{k: _finite(getattr(res, k)) for k in EXTREMA}, "residual": _finite(res.residual),
            "mu_max": float(mu.max()) if mu.size else None, "periods": int(res.periods_integrated),
            "newton_periods": int(res.newton_periods), "message": res.message, "wall_s": time.perf_counter() - t0}


def _fold(model, op, o: dict, lin_hz: float | None) -> dict:
    """The solid's fold nearest to the start ``o`` = {freq_hz, v_ac_v, initial[, detune_ref_hz]}
    (a ROM fold orbit mapped onto the solid's first modes, at the frequency of :func:`_solid_freq_hz`;
    fem.solid.folds): its SolidFold fields (freq_hz null without a fold) and ``start_freq_hz``."""
    from gyroval.fem.states import RomState

    t0 = time.perf_counter()
    f = _solid_freq_hz(o, lin_hz)
    res = model.fold(op.replace(v_ac_v=o["v_ac_v"]), f, RomState(*o["initial"]))
    d = res.to_dict()
    d.pop("points")
    return {**d, "start_freq_hz": f, "v_ac_v": o["v_ac_v"], "wall_s": time.perf_counter() - t0}


def _frequencies(model, op) -> dict:
    """The first sense / drive frequencies (Hz) at op; without a static equilibrium (a
    UsageError of the protocol) the outcome "no-equilibrium" and null frequencies."""
    try:
        f = model.frequencies(op)
    except UsageError as exc:
        return {"outcome": "no-equilibrium", "sense_hz": None, "drive_hz": None, "message": str(exc)}
    return {"outcome": "ok", "sense_hz": f.sense_hz, "drive_hz": f.drive_hz}


@task_result(nullable=("pullin_v", "linear.*", "static.*", "orbits.*", "folds.*", "linear_drive_hz"))
def solid_analyses(device: dict, solid: dict, steps_per_period: int, modes_vdcs: list[float],
                   static_vdcs: list[float], orbits: list[dict], orbit_tol: float, orbit_max_periods: int,
                   linear: bool = True, folds: list[dict] | None = None, basis_cache: bool = False) -> dict:
    """The reduced solid of ``device`` with ``solid`` (SolidSettings fields), built once; with
    ``linear``: its first frequencies at Omega = 0 for each of ``modes_vdcs`` and the gyroscopic
    pair at the device's Omega and V_DC, the static CoM deflections (Omega = 0) at each of
    ``static_vdcs`` and the common-bias static pull-in; then the periodic orbit at each of
    ``orbits`` (see :func:`_orbit`) and the fold nearest to each of ``folds`` (:func:`_fold`);
    ``linear_drive_hz``: the solid's linear drive frequency at the device's operating point (the
    reference of equal detuning; null when no request is detuned). Frequencies in Hz, deflections in m, extrema / g.
    ``basis_cache``: the basis is read from (or built into) the user's basis cache
    (fem.solid.basis_cache.default_cache_dir; docs/solid-model.md, "The basis cache"), else built."""
    from gyroval.fem.solid.basis_cache import default_cache_dir

    t0, c0 = time.perf_counter(), time.process_time()
    model, op = task_model("solid", device, steps_per_period=steps_per_period,
                           cache_dir=str(default_cache_dir()) if basis_cache else None, **solid)
    basis = model.basis
    out = {"outcome": "ok", "basis_s": time.perf_counter() - t0, "basis_size": int(basis.size),
           "dofs": int(basis.psi.shape[0]), "linear": [], "static": [], "pullin_v": None, "orbits": [],
           "folds": [], "linear_drive_hz": None}
    if linear:
        points = [op.replace(omega_rad_s=0.0, v_dc_v=v) for v in modes_vdcs]
        for o in points + ([op] if op.omega_rad_s != 0.0 else []):
            out["linear"].append({"omega_rad_s": o.omega_rad_s, "v_dc_v": o.v_dc_v, **_frequencies(model, o)})
        for v in static_vdcs:
            st = model.statics(op.replace(omega_rad_s=0.0, v_dc_v=v), pullin=False)
            out["static"].append({"v_dc_v": v, "outcome": st.outcome.value,
                                  "sense_deflection_m": _finite(st.sense_deflection_m),
                                  "drive_deflection_m": _finite(st.drive_deflection_m)})
        pi = model.statics(op.replace(omega_rad_s=0.0))
        out["pullin_v"] = _finite(pi.pullin_voltage_v)
    if any(o.get("detune_ref_hz") is not None for o in [*orbits, *(folds or [])]):
        out["linear_drive_hz"] = _frequencies(model, op)["drive_hz"]
    lin = out["linear_drive_hz"]
    out["orbits"] = [_orbit(model, op, o, orbit_tol, orbit_max_periods, lin) for o in orbits]
    out["folds"] = [_fold(model, op, o, lin) for o in folds or []]
    out["wall_s"], out["cpu_s"] = time.perf_counter() - t0, time.process_time() - c0
    return out
