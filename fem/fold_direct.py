"""FEM fold by a direct solve on the one-period map (docs/fem-model.md, "FEM folds by a direct
solve"): orbits on the branch parameterised by a state component, s = c^T x with c the slow
Floquet direction, frequency free,

    P(x, lam) - x = 0,    c^T x = s,                                         (F1)

solved by the engine's Newton-Picard corrector (rom.continuation.newton_picard, p = 8 dominant
directions, the bordered system [[M - I, P_lam], [c^T, 0]], regular at the fold since c^T phi != 0
for the null vector phi); at each solved orbit the same bordered system gives the branch's slope
g(s) = dlam/ds (right-hand side (0, 1)). The fold is the extremum of lam(s): g(s*) = 0, found by
secant steps on g (superlinear: g is linear in s - s* at a quadratic fold) and located on the
cubic Hermite interpolant of (lam, g) at the last two orbits; the quadratic vertex from the same
two orbits bounds the interpolant's error (``fit_error_hz``). Every period of a linearisation is
one batch (the map's map_many: parallel on a fem.parallel.PeriodPool).
"""

from __future__ import annotations

import time

import numpy as np

from gyroval.rom.continuation.driver import STEP_FAILURES, Corrector
from gyroval.rom.continuation.events import multipliers
from gyroval.rom.continuation.newton_picard import MapOrbitProblem, _call_many, _scale
from gyroval.rom.device import Device, OperatingPoint
from gyroval.rom.errors import UsageError

from .frc import FD_STEP, N_DOMINANT, NEWTON_TOL, FemMapInFrequency
from .period_map import FemPeriodMap
from .states import RomState

__all__ = ["fem_fold_direct", "FOLD_DIRECT_OFFSET_HZ"]

#: the start: the ROM orbit this far (Hz, ROM frequency) from the ROM fold on its stable branch
FOLD_DIRECT_OFFSET_HZ = 0.2
#: forward-difference subspace sweeps V <- orth(M V) from a pseudo-random block before the first
#: linearisation (M: 8 multipliers 0.3-1, the rest <= 1e-4; the linearisation makes a third)
SUBSPACE_SWEEPS = 2
#: stop when the last orbit lies within this frequency (Hz) of the located fold
FOLD_FREQ_TOL_HZ = 1e-4
#: orbits on the branch at most
MAX_ORBITS = 7
#: accuracy of the multipliers of S (central differences; at the located fold they are 1 to
#: 1.4e-5 over three start subspaces, docs/fem-model.md): it places the fold on the branch to
#: MU_ACCURACY / |dmu/ds| in s (the slope g and the multipliers come from the same S)
MU_ACCURACY = 2e-5


def _hermite_vertex(s0, l0, g0, s1, l1, g1):
    """Stationary point (s*, lam*) of the cubic with values l0, l1 and slopes g0, g1 at s0, s1,
    nearest to the secant root of g; None if it has none."""
    h = s1 - s0
    # lam(s0 + h u) = l0 + h g0 u + a u^2 + b u^3 (u in [0, 1] between the orbits)
    a = 3 * (l1 - l0) - h * (2 * g0 + g1)
    b = h * (g0 + g1) - 2 * (l1 - l0)
    roots = np.roots([3 * b, 2 * a, h * g0]) if abs(b) > 0 else np.array([-h * g0 / (2 * a)])
    roots = roots[np.isreal(roots)].real
    if not len(roots):
        return None
    u_sec = g0 / (g0 - g1)
    u = roots[np.argmin(np.abs(roots - u_sec))]
    return s0 + h * u, l0 + h * g0 * u + a * u ** 2 + b * u ** 3


def fem_fold_direct(device: Device, op: OperatingPoint, start_freq_hz: float, start: RomState, band_side: float,
                    fold_estimate_hz: float, n_elements: int = 8, steps_per_period: int = 600,
                    full_newton: bool = False, runner=None, seed: int = 12345) -> dict:
    """The FEM fold next to ``start`` (a ROM orbit mapped onto the beam at the FEM frequency
    ``start_freq_hz``, e.g. from fem.frc.rom_fold_starts with FOLD_DIRECT_OFFSET_HZ) by the
    direct solve of the module docstring. ``band_side`` +1: the bistable band lies above the fold
    (lam(s) has a minimum there), -1: below (a maximum); ``fold_estimate_hz``: the fold's FEM
    frequency as estimated (the ROM fold at equal detuning), which sizes the first secant step.
    A solve that fails on the modified-Newton map is repeated once on the full-Newton map.

    Returns a dict as fem.frc.fem_fold: ``outcome`` "fold" / "no-fold" (``message``),
    ``freq_hz``, ``q_pp`` (/ g) and ``mu_max`` at the fold (linear in s between the last two
    orbits), ``fit_error_hz`` (cubic minus quadratic vertex), ``q_pp_residual_rel`` and
    ``location_residual_hz`` (q_pp's relative and the frequency's error from the fold's place on
    the branch, good to MU_ACCURACY / |dmu/ds|), ``orbits`` (per orbit: freq_hz,
    s, slope, q_pp, mu_max), ``points``, ``periods``, ``wall_s``."""
    if band_side not in (1, -1):
        raise UsageError(f"band_side = {band_side!r}: must be +1 or -1")
    out = _solve(device, op, start_freq_hz, start, band_side, fold_estimate_hz, n_elements, steps_per_period,
                 full_newton, runner, seed)
    if out["outcome"] != "fold" and not full_newton:
        again = _solve(device, op, start_freq_hz, start, band_side, fold_estimate_hz, n_elements,
                       steps_per_period, True, runner, seed)
        again.update(periods=again["periods"] + out["periods"], wall_s=again["wall_s"] + out["wall_s"],
                     message=f"{again['message']} (full Newton; modified Newton: {out['message']})")
        out = again
    return out


def _start_subspace(pmap, x, lam, p, seed):
    """SUBSPACE_SWEEPS forward-difference sweeps V <- orth(M V) from a pseudo-random (N, p) block,
    each one batch of p periods (plus P(x) once)."""
    V, _ = np.linalg.qr(np.random.default_rng(seed).standard_normal((len(x), p)))
    px = None
    for _ in range(SUBSPACE_SWEEPS):
        eps = FD_STEP * (1.0 if px is None else _scale(x, px))
        items = [(x + eps * V[:, j], lam) for j in range(p)] + ([(x, lam)] if px is None else [])
        vals = _call_many(pmap, items)
        px = vals[p].state if px is None else px
        V, _ = np.linalg.qr(np.column_stack([(v.state - px) / eps for v in vals[:p]]))
    return V


def _solve(device, op, start_freq_hz, start, band_side, fold_estimate_hz, n_elements, steps_per_period,
           full_newton, runner, seed) -> dict:
    t0 = time.perf_counter()
    out = {"outcome": "no-fold", "freq_hz": None, "q_pp": None, "mu_max": None, "fit_error_hz": None,
           "q_pp_residual_rel": None, "location_residual_hz": None, "orbits": [], "points": 0, "periods": 0, "n_elements": int(n_elements),
           "steps_per_period": int(steps_per_period), "start_freq_hz": float(start_freq_hz), "message": "",
           "full_newton": bool(full_newton), "method": "direct"}
    f_ref = float(start_freq_hz)
    z0 = FemPeriodMap(device, op, f_ref, n_elements=n_elements, steps_per_period=steps_per_period,
                      full_newton=full_newton).vector_from_state(start)
    z_scale = float(np.max(np.abs(z0)))
    pmap = FemMapInFrequency(device, op, f_ref, n_elements, steps_per_period, z_scale, full_newton=full_newton,
                             runner=runner)
    x0 = z0 / z_scale
    try:
        V0 = _start_subspace(pmap, x0, 1.0, N_DOMINANT, seed)
        pb = MapOrbitProblem(pmap, V0, fd_step=FD_STEP, lam_step=1e-8, central=True)
        cor = Corrector(pb)
        y = np.concatenate([x0, [1.0]])
        lin = pb.linearise(y)
        pb.accept(lin)
        # c: the slow direction (real eigenvector of S for the real multiplier nearest 1), in V
        mu, w = np.linalg.eig(lin.S)
        k = int(np.argmin(np.abs(mu - 1.0)))
        cvec = lin.V @ np.real(w[:, k])
        cvec /= np.linalg.norm(cvec)
        cc = np.concatenate([cvec, [0.0]])
        rows, s = [], float(cvec @ x0)
        est = fold_estimate_hz / f_ref
        while len(rows) < MAX_ORBITS:
            y, _ = cor.solve(y, cc, s, NEWTON_TOL, 12, lin0=lin)
            lin = pb.linearise(y)
            pb.accept(lin)
            t = pb.solver(lin, cc).solve(np.concatenate([np.zeros(len(cvec)), [1.0]]))
            mus = multipliers(lin.S)
            rows.append({"s": s, "lam": float(y[-1]), "g": float(t[-1]),
                         "q_pp": float(lin.extrema[2] - lin.extrema[3]), "mu_max": float(np.max(np.abs(mus)))})
            if len(rows) == 1:
                # lam - lam* = a (s - s*)^2 with a's sign from band_side: s* - s = -2 (lam - lam*) / g
                dist = min(max(band_side * (y[-1] - est), 0.02 / f_ref), 1.0 / f_ref)
                step = -2.0 * band_side * dist / t[-1]
            else:
                r0, r1 = rows[-2], rows[-1]
                step = -r1["g"] * (r1["s"] - r0["s"]) / (r1["g"] - r0["g"])
                # distance in lam from the last orbit to the fold: |g step| / 2 at a quadratic fold
                if len(rows) >= 3 and 0.5 * abs(r1["g"] * step) * f_ref <= FOLD_FREQ_TOL_HZ:
                    break
            y = y + t * step
            s = float(s + step)
        else:
            raise RuntimeError(f"fold not located in {MAX_ORBITS} orbits")
    except STEP_FAILURES as exc:
        out.update(message=f"{type(exc).__name__}: {exc}", periods=pmap.evaluations, wall_s=time.perf_counter() - t0,
                   orbits=_orbit_rows(locals().get("rows", []), f_ref))
        return out
    r0, r1 = rows[-2], rows[-1]
    s_q = r1["s"] - r1["g"] * (r1["s"] - r0["s"]) / (r1["g"] - r0["g"])
    lam_q = r1["lam"] + 0.5 * r1["g"] * (s_q - r1["s"])
    vert = _hermite_vertex(r0["s"], r0["lam"], r0["g"], r1["s"], r1["lam"], r1["g"])
    s_f, lam_f = vert if vert is not None else (s_q, lam_q)
    u = (s_f - r0["s"]) / (r1["s"] - r0["s"])
    ds = r1["s"] - r0["s"]
    q_pp = r0["q_pp"] + u * (r1["q_pp"] - r0["q_pp"])
    # the fold's place on the branch is good to ds_mu = MU_ACCURACY / |dmu/ds|: q_pp to |dq_pp/ds| ds_mu,
    # the frequency (quadratic there) to |a| ds_mu^2 with a = dg/ds / 2
    ds_mu = MU_ACCURACY * abs(ds / (r1["mu_max"] - r0["mu_max"])) if r1["mu_max"] != r0["mu_max"] else float("inf")
    out.update(q_pp_residual_rel=float(abs((r1["q_pp"] - r0["q_pp"]) / ds) * ds_mu / q_pp),
               location_residual_hz=float(0.5 * abs((r1["g"] - r0["g"]) / ds) * ds_mu ** 2 * f_ref))
    out.update(outcome="fold", freq_hz=float(lam_f * f_ref), fit_error_hz=float(abs(lam_f - lam_q) * f_ref),
               q_pp=float(q_pp),
               mu_max=float(r0["mu_max"] + u * (r1["mu_max"] - r0["mu_max"])),
               points=len(rows), periods=pmap.evaluations, orbits=_orbit_rows(rows, f_ref),
               message=f"fold located in {len(rows)} orbits", wall_s=time.perf_counter() - t0)
    return out


def _orbit_rows(rows, f_ref) -> list[dict]:
    return [{"freq_hz": r["lam"] * f_ref, "s": r["s"], "slope_hz": r["g"] * f_ref, "q_pp": r["q_pp"],
             "mu_max": r["mu_max"]} for r in rows]
