"""A start on the unstable Floquet direction of an unstable ROM orbit: the state from which a
transient departs from that orbit along its unstable eigenvector at a chosen amplitude
(validation's departure check, docs/validation.md, "Plain transients")."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .continuation import Shooting
from .continuation.newton_krylov import flow_period_map
from .frc import gyroscope_problem
from .model import GyroscopeROM

__all__ = ["UnstableStart", "unstable_start"]


@dataclass(frozen=True)
class UnstableStart:
    """``state`` (4N,): x0 + e v; ``multiplier``: the largest real multiplier mu > 1 of the
    orbit x0; ``direction`` (4N,): its unit eigenvector v (sign: the q amplitude grows along
    +v); ``q_pp_rel``: the relative change of the q peak-to-peak amplitude over one period from
    ``state`` against the orbit's (the requested one to first order)."""

    state: np.ndarray
    multiplier: float
    direction: np.ndarray
    q_pp_rel: float


def _q_pp(problem, sh: Shooting, x: np.ndarray, par: np.ndarray) -> float:
    """q peak-to-peak over one period started at x (the shooting's dense extrema)."""
    e_max, e_min = sh.extrema(problem, sh.unknowns_from_orbit(problem, x, par), par)
    return float(e_max[1] - e_min[1])


def unstable_start(rom: GyroscopeROM, freq_hz: float, v_ac_v: float, x0, q_pp_rel: float,
                   fd_rel: float = 1e-6) -> UnstableStart:
    """The start x0 + e v on the unstable orbit x0 (4N,) of ``rom`` at ``freq_hz`` (Hz),
    ``v_ac_v`` (V): v the unit eigenvector of the orbit's monodromy (central differences of the
    one-period flow, step fd_rel ||x0||: truncation O(step^2)) for its largest real multiplier,
    e such that the q peak-to-peak amplitude changes by ``q_pp_rel`` (relative; > 0: larger)
    to first order (its slope along v by central differences at 1e-4 ||x0||). Raises
    ValueError when the orbit has no real multiplier > 1 or q_pp_rel is not finite and nonzero."""
    if not (math.isfinite(q_pp_rel) and q_pp_rel != 0.0):
        raise ValueError(f"q_pp_rel = {q_pp_rel!r}: must be finite and nonzero")
    x0 = np.asarray(x0, dtype=float)
    problem, par = gyroscope_problem(rom), rom.par(freq_hz, v_ac_v)
    fmap = flow_period_map(problem, par)
    h = fd_rel * float(np.linalg.norm(x0))
    m = np.column_stack([(fmap(x0 + h * e).state - fmap(x0 - h * e).state) / (2.0 * h) for e in np.eye(len(x0))])
    w, vecs = np.linalg.eig(m)
    real = [j for j in range(len(w)) if abs(w[j].imag) <= 1e-12 * abs(w[j]) and w[j].real > 1.0]
    if not real:
        raise ValueError(f"the orbit at {freq_hz!r} Hz, {v_ac_v!r} V has no real multiplier > 1: "
                         f"{np.round(w, 6).tolist()}")
    j = max(real, key=lambda i: w[i].real)
    v = np.real(vecs[:, j])
    v = v / np.linalg.norm(v)
    sh = Shooting()
    q0 = _q_pp(problem, sh, x0, par)
    s = 1e-4 * float(np.linalg.norm(x0))
    slope = (_q_pp(problem, sh, x0 + s * v, par) - _q_pp(problem, sh, x0 - s * v, par)) / (2.0 * s * q0)
    if slope < 0:
        v, slope = -v, -slope
    x = x0 + (q_pp_rel / slope) * v
    return UnstableStart(x, float(w[j].real), v, _q_pp(problem, sh, x, par) / q0 - 1.0)
