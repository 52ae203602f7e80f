"""Observers of a running exudyn gyroscope model: p, q and the CoM deflection in the base frame
(:class:`BaseFrameMonitor`), and per-period extrema refined between samples
(:class:`PeriodExtrema`)."""

from __future__ import annotations

import math

import numpy as np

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
    600); the vertex leaves < (2 pi/N)^4/24 (tests/test_fem_dynamics.py).

    ``add`` only stores the sample (it runs in exudyn's post-step call, once per time step);
    ``close`` evaluates the period at once with numpy: the same operations element by element
    as a sample-by-sample update, so the same values."""

    def __init__(self, n: int):
        self.n = n
        self._samples: list = []
        self._carry: list = []   # the previous period's last two samples (vertices across the boundary)

    def add(self, vals) -> None:
        self._samples.append(vals)

    def close(self) -> list[float]:
        """This period's [max, min] per channel (flat, 2 n); starts the next period. A peak at
        the period's last sample is refined once the next sample arrives, in the next period."""
        x = np.asarray(self._samples, dtype=float).reshape(-1, self.n)
        out = np.empty(2 * self.n)
        if len(x) == 0:
            out[0::2], out[1::2] = -math.inf, math.inf
        else:
            out[0::2], out[1::2] = x.max(axis=0), x.min(axis=0)
        full = np.asarray(self._carry + self._samples, dtype=float).reshape(-1, self.n)
        if len(full) >= 3 and len(x):
            a, b, c = full[:-2], full[1:-1], full[2:]
            k = max(0, len(full) - len(x) - 2)   # triples whose last sample is in this period
            a, b, c = a[k:], b[k:], c[k:]
            curv = a - 2.0 * b + c
            ok = (curv != 0.0) & ((b - a) * (b - c) > 0.0)
            if np.any(ok):
                v = b - (c - a) ** 2 / (8.0 * np.where(ok, curv, 1.0))
                out[0::2] = np.maximum(out[0::2], np.max(np.where(ok, v, -math.inf), axis=0))
                out[1::2] = np.minimum(out[1::2], np.min(np.where(ok, v, math.inf), axis=0))
        self._carry = (self._carry + self._samples)[-2:]
        self._samples = []
        return [float(v) for v in out]
