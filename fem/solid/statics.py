"""Statics of the reduced solid (docs/solid-model.md, "Statics and pull-in"): the equilibrium
K_r zeta = f_el(zeta) of eq. (S4) at Omega = 0 (the equations the exudyn body integrates,
without the spin's centrifugal softening, ~2e-7 here as for the beam), its stability, and the
common-bias static pull-in voltage.

* Equilibrium at (V_s, V_d): Newton on K_r zeta - f_el(zeta) with the analytic tangent
  J = K_r - K_el(zeta), from the last stable state of a voltage march; an equilibrium counts
  only when J is positive definite (Cholesky).
* Pull-in: the largest common bias with a stable equilibrium, by bisection on V to a relative
  bracket of PULLIN_RTOL (each probe a Newton solve of the small reduced system).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .body import ElectrostaticLoad, electrostatic_load
from .reduced import ReducedBasis

#: relative width of the final pull-in bracket
PULLIN_RTOL = 1e-9
#: Newton: step / gap below which an equilibrium is converged
NEWTON_TOL = 1e-13
NEWTON_MAX_IT = 40


@dataclass(frozen=True)
class ReducedStatic:
    """Static state (SI): ``zeta`` (n,) m, ``stable``, CoM and beam-end displacements (3,) m,
    ``tangent`` J (n, n) N/m, ``reason`` when there is no stable equilibrium."""

    v_dc_sense_v: float
    v_dc_drive_v: float
    zeta: np.ndarray
    stable: bool
    com_m: np.ndarray
    beam_end_m: np.ndarray
    tangent: np.ndarray
    reason: str = ""


def si_load(basis: ReducedBasis, electrodes: dict[str, str], gap_m: float, permittivity_f_m: float,
            v_s: float, v_d: float) -> ElectrostaticLoad:
    return electrostatic_load(basis, electrodes, gap_m, permittivity_f_m, v_s, v_d, 0.0, 0.0, scale=1.0)


def _newton(basis: ReducedBasis, load: ElectrostaticLoad, zeta0: np.ndarray) -> tuple[np.ndarray, bool]:
    k, z = basis.stiffness, np.array(zeta0, dtype=float)
    for _ in range(NEWTON_MAX_IT):
        if load.local_gaps(z).min() <= load.gmin * 1.0000001:
            return z, False
        r = k @ z - load.force(z, 0.0)
        dz = np.linalg.solve(k - load.stiffness(z, 0.0), -r)
        z = z + dz
        if np.max(np.abs(dz)) <= NEWTON_TOL * load.gap:
            return z, bool(np.all(np.isfinite(z)))
    return z, False


def _stable(basis: ReducedBasis, load: ElectrostaticLoad, z: np.ndarray) -> tuple[bool, np.ndarray]:
    j = basis.stiffness - load.stiffness(z, 0.0)
    try:
        np.linalg.cholesky(0.5 * (j + j.T))
        return True, j
    except np.linalg.LinAlgError:
        return False, j


def equilibrium(basis: ReducedBasis, electrodes: dict[str, str], gap_m: float, permittivity_f_m: float,
                v_s: float, v_d: float, steps: int = 8) -> ReducedStatic:
    """The stable equilibrium reached by marching both biases from 0 in ``steps`` steps."""
    z = np.zeros(basis.size)
    ok, j = True, basis.stiffness
    for s in range(1, steps + 1):
        load = si_load(basis, electrodes, gap_m, permittivity_f_m, v_s * s / steps, v_d * s / steps)
        z, conv = _newton(basis, load, z)
        ok, j = _stable(basis, load, z) if conv else (False, j)
        if not ok:
            break
    reason = "" if ok else (f"no static equilibrium of the reduced solid at V_DC = {v_s:g} / {v_d:g} V "
                            "(beyond static pull-in)")
    zs = z if ok else np.full(basis.size, math.nan)
    return ReducedStatic(v_s, v_d, zs, ok, basis.points["com"] @ zs, basis.points["beam_end"] @ zs, j, reason)


@dataclass(frozen=True)
class ReducedPullin:
    pullin_voltage_v: float
    bracket_v: tuple[float, float]
    deflection_m: float          # CoM deflection toward the sense electrode at the last stable bias
    message: str = ""

    @property
    def has_pullin(self) -> bool:
        return math.isfinite(self.pullin_voltage_v)


def pullin(basis: ReducedBasis, electrodes: dict[str, str], gap_m: float, permittivity_f_m: float,
           v_guess: float, max_v: float = 1e6) -> ReducedPullin:
    """Common-bias static pull-in: the last stable bias, bracketed to PULLIN_RTOL. ``v_guess``:
    a bias near it (e.g. the ROM's pull-in voltage) to start the bracket."""
    def stable_at(v, z0):
        load = si_load(basis, electrodes, gap_m, permittivity_f_m, v, v)
        z, conv = _newton(basis, load, z0)
        return (conv and _stable(basis, load, z)[0]), z

    lo, z_lo = 0.0, np.zeros(basis.size)
    v = 0.5 * v_guess
    while True:   # march up to the first unstable bias
        ok, z = stable_at(v, z_lo)
        if not ok:
            hi = v
            break
        lo, z_lo = v, z
        if v >= max_v:
            return ReducedPullin(math.nan, (lo, math.inf), float((basis.points["com"] @ z_lo)[1]),
                                 f"no pull-in below {max_v:g} V")
        v = min(max_v, v * 1.05 if v > 0.9 * v_guess else v * 1.3)
    while hi - lo > PULLIN_RTOL * hi:
        mid = 0.5 * (lo + hi)
        ok, z = stable_at(mid, z_lo)
        if ok:
            lo, z_lo = mid, z
        else:
            hi = mid
    return ReducedPullin(lo, (lo, hi), float((basis.points["com"] @ z_lo)[1]))
