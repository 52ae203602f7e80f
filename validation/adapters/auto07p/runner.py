"""One AUTO run: the Fortran-free user functions, the start, the constants, the conversion of AUTO's
raw points (extrema, physical multipliers), the stop reason, special points and the audit of
unlabelled stability changes."""

from __future__ import annotations

import math
import os
import shutil
import time as _time
from dataclasses import replace
from typing import Mapping, Sequence

import numpy as np

from gyroval.validation.adapters.auto07p.results import (
    AutoOptions, AutoPoint, AutoRunError, AutoRunInfo, SpecialPoint, StartOrbit, UnlabelledCrossing)
from gyroval.validation.adapters.auto07p.system import ForcedODE, PERIOD_INDEX, _TYPE_CODES, _import_auto


def _make_func(system: ForcedODE):
    """func(state, parameters) for bifpy: the n + 2 state extended autonomous system."""
    n = system.n
    idx = system.par_index
    names = tuple(system.parameters)

    def func(state, parameters):
        x = [state[i] for i in range(n)]
        u, v = state[n], state[n + 1]
        p = {k: parameters[idx[k] - 1] for k in names}
        w = p[system.frequency]
        f = list(system.rhs(x, p, v, u))
        if len(f) != n:
            raise ValueError(f"rhs returned {len(f)} values for {n} states")
        r2 = u * u + v * v
        return f + [u + w * v - u * r2, -w * u + v - v * r2]

    return func


def _make_stpnt(system: ForcedODE, start: StartOrbit):
    n = system.n
    idx = system.par_index
    pars = system.params(**dict(start.parameters))
    two_pi = 2.0 * math.pi
    T = two_pi / pars[system.frequency]
    if start.constant is not None:
        c0 = [float(a) for a in start.constant]
        ca = [float(a) for a in start.cos_amp]
        sa = [float(a) for a in start.sin_amp]
    else:
        c0 = ca = sa = None

    def stpnt(state, parameters, t):
        for k, val in pars.items():
            parameters[idx[k] - 1] = val
        parameters[PERIOD_INDEX - 1] = T
        if c0 is not None:
            cs, sn = math.cos(two_pi * t), math.sin(two_pi * t)
            for i in range(n):
                state[i] = c0[i] + ca[i] * cs + sa[i] * sn
            state[n] = sn
            state[n + 1] = cs

    return stpnt


def _settings(system: ForcedODE, opts: AutoOptions, par_idx: int, bounds, direction: int,
              max_steps: int | None):
    lo, hi = float(min(bounds)), float(max(bounds))
    # AUTO stops at once if the start lies outside [RL0, RL1]; restart files carry only 11
    # significant digits, so a start on a bound may round to just outside it.
    margin = 1e-9 * max(abs(lo), abs(hi), hi - lo)
    lo, hi = lo - margin, hi + margin
    s = dict(
        ips=2, ndim=system.n + 2, npar=max(max(system.par_index.values()), 14) + 2,
        ntst=opts.ntst, ncol=opts.ncol, iad=opts.iad, ilp=1, isp=2, mxbf=10, iads=1,
        itmx=opts.itmx, itnw=opts.itnw, nwtn=opts.nwtn, jac=1 if opts.transpile else 0,
        ds=abs(opts.ds) * (1 if direction >= 0 else -1), dsmin=opts.dsmin, dsmax=opts.dsmax,
        rl0=lo, rl1=hi, epsl=opts.epsl, epsu=opts.epsu, epss=opts.epss,
        nmx=int(max_steps if max_steps is not None else opts.nmx),
        npr=int(opts.save_every), iid=2,
    )
    if opts.max_norm is not None:
        s["a1"] = float(opts.max_norm)
    s.update(dict(opts.extra))
    return s


def _interval_extrema(tn: np.ndarray, X: np.ndarray, ncol: int):
    """Max and min (n,) of the piecewise collocation polynomials through the saved values:
    AUTO saves each interval's degree-ncol polynomial at ncol + 1 equally spaced points."""
    k = X.shape[0]
    m = (k - 1) // ncol
    if m * ncol + 1 != k:  # unexpected layout: mesh values only
        return X.max(axis=0), X.min(axis=0)
    nodes = np.linspace(0.0, 1.0, ncol + 1)
    Vinv = np.linalg.inv(np.vander(nodes, ncol + 1, increasing=True))
    blocks = np.stack([X[j * ncol: j * ncol + ncol + 1] for j in range(m)])  # (m, ncol+1, n)
    coef = np.einsum("ab,mbn->man", Vinv, blocks)  # monomial coefficients in local s
    sd = np.linspace(0.0, 1.0, 33)
    Vd = np.vander(sd, ncol + 1, increasing=True)
    dense = np.einsum("sa,man->msn", Vd, coef)  # (m, 33, n)
    xmax, xmin = np.empty(X.shape[1]), np.empty(X.shape[1])
    for i in range(X.shape[1]):
        for sign, out in ((1.0, xmax), (-1.0, xmin)):
            flat = sign * dense[:, :, i]
            j = int(np.unravel_index(np.argmax(flat), flat.shape)[0])
            best = float(flat.max())
            for jj in {(j - 1) % m, j, (j + 1) % m}:  # the extremum may sit in a neighbour
                c = sign * coef[jj, :, i]
                dc = (c[1:] * np.arange(1, ncol + 1))[::-1]  # p'(s), highest power first
                for r in np.roots(dc) if np.any(dc) else ():
                    if abs(r.imag) < 1e-9 and -1e-12 <= r.real <= 1 + 1e-12:
                        sr = min(max(r.real, 0.0), 1.0)
                        best = max(best, float(np.polyval(c[::-1], sr)))
            out[i] = sign * best
    return xmax, xmin


def _physical_multipliers(mults, T: float, n: int):
    """Drop the trivial multiplier (closest to 1) and the oscillator's exp(-2T)."""
    if mults is None:
        return None, None
    allm = np.asarray(mults, dtype=complex)
    if allm.size != n + 2:
        return None, allm
    rest = list(allm)
    rest.pop(int(np.argmin(np.abs(np.asarray(rest) - 1.0))))
    osc = math.exp(-2.0 * T)
    rest.pop(int(np.argmin(np.abs(np.asarray(rest) - osc))))
    return np.asarray(rest), allm


def _convert_point(system: ForcedODE, raw, k: int, fixed: Mapping[str, float],
                   icu: Sequence[int], run: int) -> AutoPoint:
    n = system.n
    inv = {i: name for name, i in system.par_index.items()}
    pars = dict(fixed)
    if raw.all_parameters is not None:
        for name, i in system.par_index.items():
            pars[name] = float(raw.all_parameters[i - 1])
        period = float(raw.all_parameters[PERIOD_INDEX - 1])
    else:
        period = float("nan")
    for j, i in enumerate(icu):
        if i == PERIOD_INDEX:
            period = float(raw.parameters[j])
        elif i in inv:
            pars[inv[i]] = float(raw.parameters[j])
    l2a = float(raw.solution_measure)
    x_max = x_min = orbit = None
    po = raw.periodic_orbit
    if po is not None:
        tn = np.asarray(po.normalized_time, dtype=float)
        Y = np.asarray(po.state, dtype=float)
        X = Y[:, :n]
        x_max, x_min = _interval_extrema(tn, X, int(po.collocation_points_per_interval))
        phase = np.unwrap(np.arctan2(Y[:, n], Y[:, n + 1]))
        orbit = (tn, X, phase)
        period = float(po.period)
    mult, allm = _physical_multipliers(raw.floquet_multipliers, period, n)
    stab = {"STABLE": True, "UNSTABLE": False}.get(raw.stability.name)
    typ = _TYPE_CODES.get(int(raw.point_type_code), raw.point_type.name)
    return AutoPoint(index=k, parameters=pars, period=period,
                     l2_norm=math.sqrt(max(l2a * l2a - 1.0, 0.0)), l2_norm_auto=l2a,
                     x_max=x_max, x_min=x_min,
                     x_max_mesh=np.asarray(raw.state, dtype=float)[:n],
                     stable=stab, multipliers=mult, multipliers_all=allm, type=typ,
                     label=int(raw.label), orbit=orbit, raw=raw, run=run)


def _stop_reason(points: Sequence[AutoPoint], name: str, bounds, nmx: int, max_norm) -> str:
    if not points:
        return "no points"
    last = points[-1]
    lo, hi = min(bounds), max(bounds)
    val = last.parameters[name]
    if last.type == "MX":
        return f"MX: AUTO failed to converge at {name}={val:.10g} (step size below dsmin)"
    if last.type == "UZ":
        return f"UZ: reached the target {name}={val:.10g}"
    tol = 1e-9 * max(1.0, abs(lo), abs(hi))
    if abs(val - lo) <= tol or abs(val - hi) <= tol or val < lo or val > hi:
        return f"EP: reached the bound {name}={val:.10g}"
    if max_norm is not None and last.l2_norm_auto >= max_norm * (1 - 1e-9):
        return f"EP: reached the norm bound {max_norm}"
    if len(points) >= nmx:
        return f"EP: NMX={nmx} steps used up at {name}={val:.10g}"
    return f"{last.type or 'end'}: stopped at {name}={val:.10g}"


def _run_once(system: ForcedODE, parameter: str, bounds, start, direction: int,
              opts: AutoOptions, stop_at: float | None, label_at: Mapping[str, Sequence[float]] | None,
              max_steps: int | None, run_no: int, _retry: bool = True):
    auto = _import_auto()
    idx = system.par_index
    if parameter not in idx:
        raise KeyError(f"unknown parameter {parameter!r}; known: {tuple(idx)}")
    pi_ = idx[parameter]
    icu = [pi_, PERIOD_INDEX]
    settings = _settings(system, opts, pi_, bounds, direction, max_steps)
    func = _make_func(system)
    kw = {}
    if opts.transpile:
        kw = dict(transpile=True, jac=auto.AUTO_JACOBIAN)
    uzr = {idx[k]: list(map(float, v)) for k, v in (label_at or {}).items()} or None
    uzstop = {pi_: [float(stop_at)]} if stop_at is not None else None
    t0 = _time.perf_counter()
    try:
        if isinstance(start, AutoPoint):
            raw = start.raw
            if raw is None or not raw.is_labeled or raw.periodic_orbit is None:
                raise ValueError("restart needs a saved (labelled) AutoPoint with its orbit")
            fixed = dict(start.parameters)
            res = auto.restart(func, settings, restart_point=raw, icu=icu, isw=1,
                               uzr=uzr, uzstop=uzstop, keep_output=opts.keep_output, **kw)
        else:
            fixed = system.params(**dict(start.parameters))
            stpnt = _make_stpnt(system, start)
            dat = None
            if start.times is not None:
                tt = np.asarray(start.times, dtype=float)
                ph = start.phase0 + 2 * math.pi * tt  # forcing phase omega t
                dat = (tt, np.column_stack([np.asarray(start.states, dtype=float),
                                            np.sin(ph), np.cos(ph)]))
            res = auto.run(func, stpnt, settings, icu=icu, uzr=uzr, uzstop=uzstop, dat=dat,
                           keep_output=opts.keep_output, **kw)
    except auto.TranspileError as exc:
        raise AutoRunError(f"the right-hand side cannot be traced into Fortran by bifpy "
                           f"(transpile=True): {exc}") from exc
    except auto.AutoError as exc:
        where = getattr(exc, "output_directory", None)
        if not opts.keep_failed and where:
            shutil.rmtree(where, ignore_errors=True)
            where = None
        raise AutoRunError(f"AUTO-07p run in {parameter} failed: {exc}", where) from exc
    seconds = _time.perf_counter() - t0
    raws = [pt for br in res.branches for pt in br.points]
    if (_retry and len(raws) >= 2 and direction != 0
            and (float(raws[1].parameters[0]) - float(raws[0].parameters[0])) * direction < 0):
        # AUTO chose the tangent's orientation itself (new ICP or a cold start): go again
        # with the opposite sign of DS so that the first step follows ``direction``.
        pts, info = _run_once(system, parameter, bounds, start, -direction, opts, stop_at,
                              label_at, max_steps, run_no, _retry=False)
        return pts, replace(info, direction=direction, seconds=info.seconds + seconds)
    if not isinstance(start, AutoPoint) and raws:
        # A cold start's first point is AUTO's starting data as given (not Newton-corrected):
        # exact for the equilibrium / a linear system, only a guess otherwise.  Drop it.
        raws = raws[1:]
    pts = [_convert_point(system, r, k, fixed, icu, run_no) for k, r in enumerate(raws)]
    stdout = ""
    if res.output_directory:
        try:
            with open(os.path.join(res.output_directory, "stdout.txt")) as fh:
                stdout = fh.read()
        except OSError:
            pass
    nmx = settings["nmx"]
    info = AutoRunInfo(parameter, direction, len(pts), seconds,
                       _stop_reason(pts, parameter, bounds if stop_at is None else (min(bounds), max(bounds)),
                                    nmx, opts.max_norm),
                       res.output_directory, stdout)
    return pts, info


def _specials(points: Sequence[AutoPoint]) -> tuple[SpecialPoint, ...]:
    out = []
    last = len(points) - 1
    for k, pt in enumerate(points):
        if pt.type in ("LP", "PD", "TR", "BP", "MX", "UZ") or (pt.type == "EP" and k in (0, last)):
            out.append(SpecialPoint(pt.type, k, dict(pt.parameters), pt))
    return tuple(out)


def _counts(m, tol=1e-5):
    """(real multipliers < -1, real multipliers > 1, complex multipliers outside |z| = 1)."""
    if m is None:
        return None
    re_ = m[m.imag == 0].real
    cx = m[m.imag != 0]
    return (int(np.sum(re_ < -1 - tol)), int(np.sum(re_ > 1 + tol)),
            int(np.sum(np.abs(cx) > 1 + tol)))


def _audit(points: Sequence[AutoPoint], name: str) -> tuple[UnlabelledCrossing, ...]:
    """Bifurcations between consecutive points that no AUTO label within one point covers."""
    out = []
    vals = np.array([pt.parameters[name] for pt in points])
    types = [pt.type for pt in points]

    def labelled(k, kinds):
        return any(types[j] in kinds for j in range(max(k - 1, 0), min(k + 3, len(points))))

    dv = np.diff(vals)
    folds = set()
    for k in range(1, len(dv)):
        if dv[k - 1] * dv[k] < 0:  # the parameter turns back at point k
            folds.add(k)
            if not labelled(k - 1, ("LP",)):
                out.append(UnlabelledCrossing("LP", k - 1, (float(vals[k - 1]), float(vals[k + 1]))))
    for k in range(len(points) - 1):
        a, b = _counts(points[k].multipliers), _counts(points[k + 1].multipliers)
        br = (float(vals[k]), float(vals[k + 1]))
        found = False
        if a is not None and b is not None:
            if a[0] != b[0]:
                found = True
                if not labelled(k, ("PD",)):
                    out.append(UnlabelledCrossing("PD", k, br))
            if a[2] != b[2]:
                found = True
                if not labelled(k, ("TR",)):
                    out.append(UnlabelledCrossing("TR", k, br))
            if a[1] != b[1]:
                found = True
                near_fold = any(j in folds for j in range(k - 1, k + 3))
                if not near_fold and not labelled(k, ("BP", "LP")):
                    out.append(UnlabelledCrossing("BP", k, br))
        sa, sb = points[k].stable, points[k + 1].stable
        if (not found and sa is not None and sb is not None and sa != sb
                and not labelled(k, ("LP", "PD", "TR", "BP"))
                and not any(j in folds for j in range(k - 1, k + 3))):
            out.append(UnlabelledCrossing("stability", k, br))
    return tuple(out)
