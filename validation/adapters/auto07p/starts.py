"""Start orbits for AUTO: from an equilibrium, from the linear response, from a time series."""

from __future__ import annotations

import math
from typing import Mapping

import numpy as np
from scipy.interpolate import CubicSpline

from gyroval.validation.adapters.auto07p.results import StartOrbit
from gyroval.validation.adapters.auto07p.system import ForcedODE


def _num_jac(fun, x, h=1e-7):
    x = np.asarray(x, dtype=float)
    f0 = fun(x)
    J = np.empty((f0.size, x.size))
    for j in range(x.size):
        dx = h * max(1.0, abs(x[j]))
        xp, xm = x.copy(), x.copy()
        xp[j] += dx
        xm[j] -= dx
        J[:, j] = (fun(xp) - fun(xm)) / (2 * dx)
    return J


def _equilibrium(system: ForcedODE, p: Mapping[str, float], guess) -> np.ndarray:
    """Newton on rhs(x, p, c, s) = 0, which must not depend on the forcing phase."""
    x = np.zeros(system.n) if guess is None else np.asarray(guess, dtype=float).copy()

    def fun(z):
        return system.f_phase(z, p, 1.0, 0.0)

    for _ in range(100):
        r = fun(x)
        J = _num_jac(fun, x)
        dx = np.linalg.solve(J, -r)
        x = x + dx
        if np.linalg.norm(dx) <= 1e-14 * (1 + np.linalg.norm(x)):
            break
    else:
        raise RuntimeError("Newton for the unforced equilibrium did not converge")
    r = max(np.abs(system.f_phase(x, p, c, s)).max() for c, s in ((1, 0), (0, 1), (-1, 0), (0, -1)))
    if r > 1e-10 * (1 + np.abs(x).max()):
        raise ValueError("the right-hand side still depends on the forcing phase at this "
                         "parameter point: the amplitude parameter does not switch the forcing off")
    return x


def start_from_equilibrium(system: ForcedODE, parameters: Mapping[str, float] | None = None,
                           x_guess=None) -> StartOrbit:
    """The unforced equilibrium as a (constant) periodic orbit: valid where the forcing is
    off (amplitude 0) -- the start of an amplitude homotopy."""
    p = system.params(**(parameters or {}))
    x = _equilibrium(system, p, x_guess)
    return StartOrbit(p, constant=x, cos_amp=np.zeros(system.n), sin_amp=np.zeros(system.n))


def start_from_linear_response(system: ForcedODE, parameters: Mapping[str, float] | None = None,
                               amplitude: str | None = None, x_guess=None) -> StartOrbit:
    """The harmonic response of the system linearised about its unforced equilibrium:
    x = x* + Re[(i omega I - A)^-1 (b_c - i b_s) exp(i omega t)], A = df/dx, b_c = df/dc,
    b_s = df/ds (finite differences).  ``amplitude`` names the forcing-amplitude parameter
    (set to 0 to find x*); without it x* is computed with the forcing phase frozen at
    c = s = 0.  Exact for linear systems; a good guess far from resonance otherwise."""
    p = system.params(**(parameters or {}))
    p0 = dict(p)
    if amplitude is not None:
        p0[amplitude] = 0.0
        xs = _equilibrium(system, p0, x_guess)
    else:
        x = np.zeros(system.n) if x_guess is None else np.asarray(x_guess, dtype=float)
        for _ in range(100):
            r = system.f_phase(x, p, 0.0, 0.0)
            dx = np.linalg.solve(_num_jac(lambda z: system.f_phase(z, p, 0.0, 0.0), x), -r)
            x = x + dx
            if np.linalg.norm(dx) <= 1e-14 * (1 + np.linalg.norm(x)):
                break
        xs = x
    A = _num_jac(lambda z: system.f_phase(z, p, 0.0, 0.0), xs)
    bc = _num_jac(lambda cs: system.f_phase(xs, p, cs[0], cs[1]), np.zeros(2))
    b = bc[:, 0] - 1j * bc[:, 1]
    w = p[system.frequency]
    X = np.linalg.solve(1j * w * np.eye(system.n) - A, b)
    return StartOrbit(p, constant=xs, cos_amp=X.real.copy(), sin_amp=-X.imag.copy())


def start_from_time_series(system: ForcedODE, t, x, parameters: Mapping[str, float] | None = None,
                           samples: int = 400) -> StartOrbit:
    """A start from a simulated (or measured) time series x(t) of the forced system, e.g. a
    converged transient (t in the system's time, forcing cos(omega t)): its last full
    forcing period is resampled (cubic interpolation) at ``samples`` points."""

    p = system.params(**(parameters or {}))
    t = np.asarray(t, dtype=float)
    x = np.asarray(x, dtype=float)
    if x.shape[0] != t.size and x.shape[-1] == t.size:
        x = x.T
    if x.shape != (t.size, system.n):
        raise ValueError(f"x must be ({t.size}, {system.n}) or its transpose, got {x.shape}")
    T = 2 * math.pi / p[system.frequency]
    if t[-1] - t[0] < T * (1 - 1e-12):
        raise ValueError("the time series must cover at least one forcing period")
    t0 = t[-1] - T  # the last full period; its forcing phase omega t0 goes with it
    spl = CubicSpline(t, x, axis=0)
    s = np.linspace(0.0, 1.0, samples + 1)
    tt = np.clip(t0 + s * T, t[0], t[-1])
    return StartOrbit(p, times=s, states=spl(tt),
                      phase0=float(math.remainder(p[system.frequency] * t0, 2 * math.pi)))
