"""Reference forced oscillators (generic, vectorized, analytic Jacobians) for tests and demos.

All use the forcing F cos(omega t) with period 2 pi / omega ("omega" is the frequency name).
"""

from __future__ import annotations

import numpy as np

from .problem import PeriodicForcedProblem

__all__ = ["duffing", "van_der_pol", "gyroscopic_2dof", "duffing_params", "coupled_duffing_map"]


def duffing() -> PeriodicForcedProblem:
    """x'' + c x' + k x + beta x^2 + alpha x^3 = F cos(omega t) + F0;  x = (x, x'), n = 2.

    Parameters ("omega", "F", "c", "k", "alpha", "beta", "F0").  Linear oscillator: alpha =
    beta = 0 (c = 2 zeta w0, k = w0^2); twin well: k < 0; Helmholtz: beta != 0.
    """
    names = ("omega", "F", "c", "k", "alpha", "beta", "F0")

    def f(t, x, p):
        w, F, c, k, a, b, F0 = p
        return np.array([x[1], -c * x[1] - k * x[0] - b * x[0] ** 2 - a * x[0] ** 3
                         + F * np.cos(w * t) + F0])

    def dfdx(t, x, p):
        w, F, c, k, a, b, F0 = p
        z = np.zeros_like(x[0])
        return np.array([[z, z + 1.0], [-k - 2 * b * x[0] - 3 * a * x[0] ** 2, z - c]])

    def dfdp(t, x, p):
        w, F, c, k, a, b, F0 = p
        z = np.zeros_like(x[0]) + np.zeros_like(t)
        return np.array([[z] * 7,
                         [-F * t * np.sin(w * t) + z, np.cos(w * t) + z, -x[1] + z, -x[0] + z,
                          -x[0] ** 3 + z, -x[0] ** 2 + z, z + 1.0]])

    def dfdt(t, x, p):
        w, F = p[0], p[1]
        z = np.zeros_like(x[0])
        return np.array([z, -F * w * np.sin(w * t) + z])

    return PeriodicForcedProblem(f, dfdx, dfdp, 2, names, "omega", dfdt=dfdt, vectorized=True,
                                 name="duffing")


def van_der_pol() -> PeriodicForcedProblem:
    """x'' - mu (1 - x^2) x' + x = F cos(omega t);  parameters ("omega", "F", "mu")."""
    names = ("omega", "F", "mu")

    def f(t, x, p):
        w, F, mu = p
        return np.array([x[1], mu * (1 - x[0] ** 2) * x[1] - x[0] + F * np.cos(w * t)])

    def dfdx(t, x, p):
        w, F, mu = p
        z = np.zeros_like(x[0])
        return np.array([[z, z + 1.0], [-2 * mu * x[0] * x[1] - 1.0, mu * (1 - x[0] ** 2)]])

    def dfdp(t, x, p):
        w, F, mu = p
        z = np.zeros_like(x[0]) + np.zeros_like(t)
        return np.array([[z, z, z], [-F * t * np.sin(w * t) + z, np.cos(w * t) + z,
                                     (1 - x[0] ** 2) * x[1] + z]])

    def dfdt(t, x, p):
        w, F = p[0], p[1]
        z = np.zeros_like(x[0])
        return np.array([z, -F * w * np.sin(w * t) + z])

    return PeriodicForcedProblem(f, dfdx, dfdp, 2, names, "omega", dfdt=dfdt, vectorized=True,
                                 name="van der pol")


def gyroscopic_2dof() -> PeriodicForcedProblem:
    """Two cubic oscillators with skew (gyroscopic) velocity coupling g, drive on y:

        x'' + c1 x' + k1 x + a1 x^3 - g y' = 0
        y'' + c2 y' + k2 y + a2 y^3 + g x' = F cos(omega t)

    state (x, y, x', y'), n = 4; parameters ("omega", "F", "g", "c1", "c2", "k1", "k2", "a1", "a2").
    """
    names = ("omega", "F", "g", "c1", "c2", "k1", "k2", "a1", "a2")

    def f(t, s, p):
        w, F, g, c1, c2, k1, k2, a1, a2 = p
        x, y, u, v = s
        return np.array([u, v, -c1 * u - k1 * x - a1 * x ** 3 + g * v,
                         -c2 * v - k2 * y - a2 * y ** 3 - g * u + F * np.cos(w * t)])

    def dfdx(t, s, p):
        w, F, g, c1, c2, k1, k2, a1, a2 = p
        x, y = s[0], s[1]
        z = np.zeros_like(x)
        o = z + 1.0
        return np.array([[z, z, o, z], [z, z, z, o],
                         [-k1 - 3 * a1 * x ** 2, z, -c1 * o, g * o],
                         [z, -k2 - 3 * a2 * y ** 2, -g * o, -c2 * o]])

    def dfdp(t, s, p):
        w, F, g, c1, c2, k1, k2, a1, a2 = p
        x, y, u, v = s
        z = np.zeros_like(x) + np.zeros_like(t)
        r2 = [z, z, v + z, -u + z, z, -x + z, z, -x ** 3 + z, z]
        r3 = [-F * t * np.sin(w * t) + z, np.cos(w * t) + z, -u + z, z, -v + z, z, -y + z, z,
              -y ** 3 + z]
        return np.array([[z] * 9, [z] * 9, r2, r3])

    def dfdt(t, s, p):
        w, F = p[0], p[1]
        z = np.zeros_like(s[0])
        return np.array([z, z, z, -F * w * np.sin(w * t) + z])

    return PeriodicForcedProblem(f, dfdx, dfdp, 4, names, "omega", dfdt=dfdt, vectorized=True,
                                 name="gyroscopic 2-dof")


def duffing_params(omega: float, force: float = 0.1, zeta: float = 0.03, alpha: float = 0.5) -> np.ndarray:
    """Parameters (7,) of :func:`duffing` for x'' + 2 zeta x' + x + alpha x^3 = F cos(omega t)."""
    return np.array([omega, force, 2 * zeta, 1.0, alpha, 0.0, 0.0])


def coupled_duffing_map(n_fast: int = 6, rate: float = 0.1, seed: int = 3):
    """A black-box period map pmap(y (2 + n_fast,), omega) -> newton_krylov.MapValue for the
    Newton-Picard tests and benchmarks: Duffing's one-period flow (duffing_params(omega),
    rtol 1e-10) extended by n_fast states z that contract at ``rate`` per period (a random
    rotation times rate) and are driven by the Duffing state, z' = rate R z + 0.05 (x0^2 + x1) 1.
    Its fixed points' Duffing part, hence the folds, are those of Duffing alone; the complement
    of the two dominant directions is what the Picard part has to handle."""
    from .newton_krylov import MapValue, flow_period_map

    pr = duffing()
    R = np.linalg.qr(np.random.default_rng(seed).standard_normal((n_fast, n_fast)))[0]

    def pmap(y, omega):
        v = flow_period_map(pr, duffing_params(omega), rtol=1e-10, atol=1e-12)(y[:2])
        if v.outcome != "ok":
            return v
        z = rate * R @ y[2:] + 0.05 * (y[0] ** 2 + y[1]) * np.ones(n_fast)
        return MapValue(np.concatenate([v.state, z]), v.extrema)

    return pmap
