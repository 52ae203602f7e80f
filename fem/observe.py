"""Observers of a running exudyn gyroscope model: p, q and the CoM deflection in the base frame
(:class:`BaseFrameMonitor`), and per-period extrema refined between samples
(:class:`PeriodExtrema`)."""

from __future__ import annotations

import math

from . import units as U
from .model import FemModel


class BaseFrameMonitor:
    """Post-step observer: p, q and the CoM deflection in the base frame; stops the solver."""

    def __init__(self, model: FemModel, record_every: int = 0):
        self.model = model
        mbs = model.mbs
        self.jb = mbs.GetNodeODE2Index(model.beam_nodes[-1])
        self.jr = mbs.GetNodeODE2Index(model.tip_node)
        self.gap_model = model.gap
        self.om = U.to_model(model.omega_rad_s, "rate")
        self.record_every = record_every
        self.samples: list[tuple[float, float, float, float, float]] = []  # t, p, q, dy/g, dz/g
        self.stop_reason = ""
        self.count = 0

    def observe(self, t: float) -> tuple[float, float, float, float]:
        q = self.model.mbs.systemData.GetODE2Coordinates()
        th = self.om * t
        c, s = math.cos(th), math.sin(th)
        uy, uz = q[self.jb + 1], q[self.jb + 2]
        psi0, psi1, psi2 = q[self.jr + 3], q[self.jr + 4], q[self.jr + 5]
        # CoM = r(L) + e t(psi): displacement = u(L) + e (t - e_x)
        s1, c2, s2 = math.sin(psi1), math.cos(psi2), math.sin(psi2)
        c0, s0 = math.cos(psi0), math.sin(psi0)
        e = self.model.ecc
        cy = uy + e * (c0 * s2 + s0 * s1 * c2)
        cz = uz + e * (s0 * s2 - c0 * s1 * c2)
        g = self.gap_model
        return ((c * uy + s * uz) / g, (-s * uy + c * uz) / g, (c * cy + s * cz) / g, (-s * cy + c * cz) / g)


class PeriodExtrema:
    """Running max/min of ``n`` sampled channels over one period, refined between samples:
    where the middle of three consecutive samples (a, b, c) is a local extremum, the vertex
    of the parabola through them, b - (c - a)^2 / (8 (a - 2 b + c)), counts too. Sampling
    alone reads a sinusoid's peak up to (pi/N)^2/2 low at N samples per period (1.4e-5 at
    600); the vertex leaves < (2 pi/N)^4/24 (tests/test_fem_dynamics.py)."""

    def __init__(self, n: int):
        self.n = n
        self.cur = [-math.inf, math.inf] * n  # max, min per channel
        self._a: tuple | None = None
        self._b: tuple | None = None

    def add(self, vals) -> None:
        a, b, cur = self._a, self._b, self.cur
        for i, x in enumerate(vals):
            hi, lo = max(cur[2 * i], x), min(cur[2 * i + 1], x)
            if a is not None:
                curv = a[i] - 2.0 * b[i] + x
                if curv != 0.0 and (b[i] - a[i]) * (b[i] - x) > 0.0:
                    v = b[i] - (x - a[i]) ** 2 / (8.0 * curv)
                    hi, lo = max(hi, v), min(lo, v)
            cur[2 * i], cur[2 * i + 1] = hi, lo
        self._a, self._b = b, tuple(vals)

    def close(self) -> list[float]:
        """This period's [max, min] per channel (flat, 2 n); starts the next period. A peak at
        the period's last sample is refined once the next sample arrives, in the next period."""
        out = self.cur
        self.cur = [-math.inf, math.inf] * self.n
        return out
