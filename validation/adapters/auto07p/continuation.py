"""Continuation of periodic orbits with AUTO: in any parameter, and the frequency response."""

from __future__ import annotations

import time as _time
from dataclasses import replace
from typing import Mapping, Sequence

from gyroval.validation.adapters.auto07p.results import AutoBranch, AutoOptions, AutoPoint, AutoRunInfo, StartOrbit
from gyroval.validation.adapters.auto07p.runner import _audit, _run_once, _specials
from gyroval.validation.adapters.auto07p.starts import start_from_equilibrium, start_from_linear_response
from gyroval.validation.adapters.auto07p.system import ForcedODE


def continue_orbits(system: ForcedODE, parameter: str, bounds: tuple[float, float], start,
                    direction: int = +1, options: AutoOptions | None = None,
                    stop_at: float | None = None,
                    label_at: Mapping[str, Sequence[float]] | None = None,
                    max_steps: int | None = None) -> AutoBranch:
    """One AUTO-07p run: continue periodic orbits in ``parameter`` (and the period) within
    ``bounds`` from ``start`` (a :class:`StartOrbit`, or a saved :class:`AutoPoint` of an
    earlier branch -- a restart), initially in the ``direction`` (+1/-1) of the parameter.
    ``stop_at`` ends the run at that parameter value (AUTO's UZSTOP, located to EPSS);
    ``label_at`` = {parameter name: values} labels points there (UZR) without stopping."""
    opts = options or AutoOptions()
    t0 = _time.perf_counter()
    pts, info = _run_once(system, parameter, bounds, start, direction, opts, stop_at, label_at,
                          max_steps, 0)
    return AutoBranch(system, parameter, tuple(pts), _specials(pts), info.stop_reason, (info,),
                      _time.perf_counter() - t0, _audit(pts, parameter))


def _set_parameter(system: ForcedODE, point: AutoPoint, name: str, value: float) -> AutoPoint:
    """The saved point with one (non-continued) parameter set exactly (AUTO's UZSTOP locates
    its target only to ~EPSS; the restart's first Newton step absorbs the tiny change)."""
    raw = point.raw
    allp = list(raw.all_parameters)
    allp[system.par_index[name] - 1] = float(value)
    pars = dict(point.parameters)
    pars[name] = float(value)
    return replace(point, raw=replace(raw, all_parameters=tuple(allp)), parameters=pars)


def _reindex(points: Sequence[AutoPoint]) -> list[AutoPoint]:
    return [replace(pt, index=k) for k, pt in enumerate(points)]


def frequency_response(system: ForcedODE, omega_range: tuple[float, float], *,
                       omega_start: float | None = None,
                       amplitude: str | None = None, amplitude_target: float | None = None,
                       start: str | StartOrbit | AutoPoint = "homotopy",
                       x_guess=None, options: AutoOptions | None = None,
                       homotopy_options: AutoOptions | None = None,
                       label_at: Mapping[str, Sequence[float]] | None = None) -> AutoBranch:
    """Frequency-response curve with AUTO-07p: periodic orbits continued in the frequency
    over ``omega_range`` starting at ``omega_start`` (default: the lower end).

    start = "homotopy" (needs ``amplitude``): begin at the unforced equilibrium with the
    amplitude parameter 0 at omega_start, continue the amplitude (IPS=2, ICP=[amp, 11])
    to ``amplitude_target`` (default: the system's value), then restart in the frequency.
    start = "linear": begin from the linearised harmonic response at omega_start.
    Or pass a :class:`StartOrbit` (e.g. from :func:`start_from_time_series`) or a saved
    :class:`AutoPoint`.  If omega_start is inside the range, both directions are run and
    joined into one branch ordered by the path (low end first).  The homotopy points are
    not part of the returned branch; its run is listed in ``runs``.
    """
    opts = options or AutoOptions()
    lo, hi = float(min(omega_range)), float(max(omega_range))
    w0 = lo if omega_start is None else float(omega_start)
    if not lo <= w0 <= hi:
        raise ValueError(f"omega_start={w0} outside {omega_range}")
    wname = system.frequency
    t_start = _time.perf_counter()
    runs: list[AutoRunInfo] = []
    if isinstance(start, str):
        if start == "homotopy":
            if amplitude is None:
                raise ValueError("start='homotopy' needs the amplitude parameter name")
            target = system.parameters[amplitude] if amplitude_target is None else float(amplitude_target)
            p0 = system.params(**{wname: w0, amplitude: 0.0})
            st = start_from_equilibrium(system, p0, x_guess)
            # only the end point is needed: no per-point orbits, steps scaled to the target
            hopts = homotopy_options or replace(
                opts, save_every=0, ds=abs(target) / 50 if target else opts.ds,
                dsmax=abs(target) / 10 if target else opts.dsmax)
            span = abs(target) if target != 0 else 1.0
            hb = (min(0.0, target) - 0.5 * span, max(0.0, target) + 0.5 * span)
            hpts, hinfo = _run_once(system, amplitude, hb, st, 1 if target >= 0 else -1, hopts,
                                    target, None, None, 0)
            runs.append(hinfo)
            ends = [p for p in hpts if p.type == "UZ"]
            if not ends:
                raise RuntimeError(f"amplitude homotopy did not reach {amplitude}={target}: "
                                   f"{hinfo.stop_reason}")
            start_pt = _set_parameter(system, ends[0], amplitude, target)
            start_pt = _set_parameter(system, start_pt, wname, w0)
        elif start == "linear":
            p = system.params(**{wname: w0})
            if amplitude is not None and amplitude_target is not None:
                p[amplitude] = float(amplitude_target)
            start_pt = start_from_linear_response(system, p, amplitude, x_guess)
        else:
            raise ValueError(f"unknown start {start!r}")
    else:
        start_pt = start
        if amplitude is not None and amplitude_target is not None:
            raise ValueError("amplitude_target applies to start='homotopy'/'linear' only")

    directions = []
    tol = 1e-12 * max(1.0, abs(hi))
    if w0 < hi - tol:
        directions.append(+1)
    if w0 > lo + tol:
        directions.append(-1)
    pieces = {}
    for d in directions:
        pts, info = _run_once(system, wname, (lo, hi), start_pt, d, opts, None, label_at, None,
                              len(runs))
        runs.append(info)
        pieces[d] = pts
    if +1 in pieces and -1 in pieces:
        # a restart's first point is the (converged) start itself, in both runs
        skip = 1 if isinstance(start_pt, AutoPoint) else 0
        points = list(reversed(pieces[-1])) + list(pieces[+1][skip:])
        reason = f"low end: {runs[-1].stop_reason}; high end: {runs[-2].stop_reason}"
    else:
        d = directions[0]
        points = pieces[d]
        reason = runs[-1].stop_reason
    points = _reindex(points)
    return AutoBranch(system, wname, tuple(points), _specials(points), reason, tuple(runs),
                      _time.perf_counter() - t_start, _audit(points, wname))
