"""One drive period of the reduced solid in exudyn, the map whose fixed point is a periodic
orbit (docs/solid-model.md, "Transient and periodic orbits").

The restart rule is the beam's (fem.period_map, module docstring): the map acts on
z = (q0', v0' / w_e, h^2 w) of the modal coordinates, the start that reproduces exudyn's
generalized-alpha step from the integrator state (q0, v0, x''0, a0) exactly. The frame
coordinates are not part of z: they are prescribed (psi0 = Omega t), and every period starts at
t = 0 with psi0 = 0, so the map is autonomous (the modal coordinates live in the base frame,
which is the body's frame: no rotation of the end state is needed). A patch point reaching
0.9 g is the outcome "pull-in", an exudyn failure "solver-failure".

No Python runs per step but the electrode load (fem.solid.body): the modal coordinates of
every step are recorded by an exudyn sensor (internal storage) and the observed channels, the
extrema and the pull-in test are computed from them after the period (a period that reaches
0.9 g is cut there, as if it had stopped). The steps' modified Newton method takes a fresh
Jacobian when a step needs a third iteration (``maxModifiedNewtonIterations`` = 1, below).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import exudyn as exu
from exudyn.itemInterface import SensorNode

from gyroval.fem import units as U
from gyroval.fem.interrupt import Interruptible
from gyroval.fem.period_map import AlphaStateVector, generalized_alpha_coefficients
from gyroval.fem.settings import DYNAMIC_PULLIN_FRACTION, SPECTRAL_RADIUS, Quiet

from .body import SolidBody

#: Newton tolerances of the map's steps (model units: uN; the modal forces are O(1e-2) uN).
#: rtol 1e-8 against 1e-10 moves the period's end state by 5e-13 of its norm (1 V AC, 10 V
#: DC): far below the orbit solver's 1e-8.
NEWTON_RTOL = 1e-8
NEWTON_ATOL = 1e-12
#: Jacobian refresh of the steps' modified Newton method: exudyn takes a fresh Jacobian for a
#: step's iteration beyond this count. The residual includes the frame's reactions (exudyn
#: starts every step from zero Lagrange multipliers), whose Jacobian rows follow the vibrating
#: body (the mass matrix's coupling terms); a Jacobian k steps old contracts the first
#: iteration by only ~1e-3 k, so that after some 30 steps two iterations no longer reach
#: NEWTON_RTOL under a bias. With 1, the third iteration of such a step uses a fresh Jacobian
#: (2.0 iterations per step and ~8 Jacobians per period instead of 2.75 and 1, at 10 V DC);
#: the end state moves by 3e-13 of its norm (docs/solid-model.md, "Cost of a period").
JACOBIAN_AFTER_ITERATIONS = 1


@dataclass(frozen=True)
class SolidMapValue:
    """One period: ``state`` z (3 n,) or None; ``extrema`` p_max, p_min, q_max, q_min, CoM y
    max/min, CoM z max/min (/ g), shape (8,); ``modal`` (q, v) at the period end (model
    units); ``outcome`` "ok", "pull-in" or "solver-failure"."""

    state: np.ndarray | None
    extrema: np.ndarray
    outcome: str
    modal: tuple[np.ndarray, np.ndarray] | None = None
    message: str = ""
    wall_s: float = 0.0


def dynamic_settings(step: float, n_steps: int, full_newton: bool = False) -> exu.SimulationSettings:
    ss = exu.SimulationSettings()
    ti = ss.timeIntegration
    ti.startTime, ti.numberOfSteps, ti.endTime = 0.0, int(n_steps), n_steps * step
    ti.verboseMode = 0
    ti.adaptiveStep = False
    ti.generalizedAlpha.spectralRadius = SPECTRAL_RADIUS
    ti.generalizedAlpha.computeInitialAccelerations = False
    ti.generalizedAlpha.resetAccelerations = False
    ti.newton.relativeTolerance = NEWTON_RTOL
    ti.newton.absoluteTolerance = NEWTON_ATOL
    ti.newton.useModifiedNewton = not full_newton
    ti.newton.modifiedNewtonContractivity = 0.01
    ti.newton.maxModifiedNewtonIterations = JACOBIAN_AFTER_ITERATIONS
    ss.linearSolver.solverType = exu.LinearSolverType.EigenDense
    ss.solution.file.write = False
    ss.solution.sensors.active = True        # the map's sensor: internal storage, no file
    ss.solution.sensors.writePeriod = 0.0    # every step (and the start)
    ss.show.computationTime = False
    return ss


def extreme_points(points: np.ndarray) -> np.ndarray:
    """Indices of the quadrature points extreme in each coordinate (where a tilted flat patch
    comes closest to its electrode)."""
    return np.unique(np.concatenate([np.argmax(points, axis=0), np.argmin(points, axis=0)]))


def refined_extrema(samples: np.ndarray) -> np.ndarray:
    """[max, min] per channel (flat, 2 k) of samples (N, k), each refined by the vertex of the
    parabola through the extreme sample and its neighbours (fem.observe.PeriodExtrema's rule)."""
    if len(samples) == 0:
        return np.full(2 * samples.shape[1] if samples.ndim == 2 else 8, math.nan)
    out = np.empty((samples.shape[1], 2))
    for j, pick in enumerate((np.argmax, np.argmin)):
        i = pick(samples, axis=0)
        cols = np.arange(samples.shape[1])
        best = samples[i, cols]
        inner = (i > 0) & (i < len(samples) - 1)
        a = samples[np.clip(i - 1, 0, None), cols]
        c = samples[np.clip(i + 1, None, len(samples) - 1), cols]
        curv = a - 2.0 * best + c
        ok = inner & (curv != 0.0)
        vert = best - np.where(ok, (c - a) ** 2 / (8.0 * np.where(ok, curv, 1.0)), 0.0)
        out[:, j] = np.maximum(best, vert) if j == 0 else np.minimum(best, vert)
    return out.reshape(-1)


class SolidPeriodMap(AlphaStateVector):
    """P(z) over one period of ``excitation_hz`` with ``steps_per_period`` steps of the body
    (a SolidBody built for that drive frequency). ``evaluations`` counts periods run."""

    def __init__(self, body: SolidBody, excitation_hz: float, steps_per_period: int):
        if not (math.isfinite(excitation_hz) and excitation_hz > 0):
            raise ValueError(f"freq_hz = {excitation_hz!r}: must be finite and > 0")
        self.body, self.steps_per_period = body, int(steps_per_period)
        self.excitation_hz = float(excitation_hz)
        self.period = U.to_model(1.0 / excitation_hz, "time")
        self.h = self.period / self.steps_per_period
        self.w_e = 2 * math.pi / self.period
        self.n = body.n
        self.dim = 3 * self.n
        self.coefficients = generalized_alpha_coefficients()
        self.settings = dynamic_settings(self.h, self.steps_per_period)
        self.solver = exu.MainSolverImplicitSecondOrder()
        self.evaluations = 0
        sd = body.mbs.systemData
        self.n_ode2 = len(sd.GetODE2Coordinates(exu.ConfigurationType.Initial))
        self.mi = body.modal_index
        shapes = body.point_shapes                     # (k, 3, n), per-unit displacement
        names = body.point_names
        # observed channels per unit zeta: p, q (beam end), CoM y, z (/ g), then the normal
        # displacement / g of each patch's extreme points (the pull-in measure)
        rows = [shapes[names.index("beam_end")][1:], shapes[names.index("com")][1:]]
        if body.load is not None:
            rows.append(body.load.phi[extreme_points(body.load.points)])
        self._observe_t = np.ascontiguousarray((np.vstack(rows) / body.gap).T)   # (n, channels)
        self._sl = slice(self.mi, self.mi + self.n)
        self.sensor = body.mbs.AddSensor(SensorNode(nodeNumber=body.modal_node, storeInternal=True,
                                                    writeToFile=False,
                                                    outputVariableType=exu.OutputVariableType.Coordinates))
        body.mbs.Assemble()

    # --- state <-> vector ---------------------------------------------------------------
    def vector_from_state(self, q, v) -> np.ndarray:
        """z of a start at modal (q, v) (model units, t = 0) with the consistent accelerations
        exudyn computes at the start of a plain transient (x''0 = a0)."""
        q, v = np.asarray(q, float), np.asarray(v, float)
        self._set_start(q, v, np.zeros(self.n))
        return self.consistent_vector(self.body.mbs, dynamic_settings(self.h, 1), q, v, self._sl)

    # --- one period ---------------------------------------------------------------------
    def _samples(self) -> tuple[np.ndarray, bool]:
        """(observed channels p, q, CoM y, z (/ g) at the start and after every step (k, 4),
        pull-in): the sensor's record, cut after the first step with a patch point or the CoM
        at DYNAMIC_PULLIN_FRACTION of the gap."""
        rec = np.asarray(self.body.mbs.GetSensorStoredData(self.sensor))
        if rec.ndim != 2 or len(rec) == 0:
            return np.zeros((0, 4)), False
        obs = rec[:, 1:] @ self._observe_t
        hit = np.flatnonzero(obs[:, 2:].max(axis=1) >= DYNAMIC_PULLIN_FRACTION)
        if len(hit):
            return obs[:hit[0] + 1, :4], True
        return obs[:, :4], False

    def _set_start(self, q0, v0, w0) -> None:
        sd = self.body.mbs.systemData
        n, mi = self.n, self.mi
        q, v, a = np.zeros(self.n_ode2), np.zeros(self.n_ode2), np.zeros(self.n_ode2)
        q[mi:mi + n], v[mi:mi + n], a[mi:mi + n] = q0, v0, w0
        v[self.body.rigid_index + 3] = self.body.omega_model
        sd.SetODE2Coordinates(list(q), exu.ConfigurationType.Initial)
        sd.SetODE2Coordinates_t(list(v), exu.ConfigurationType.Initial)
        sd.SetODE2Coordinates_tt(list(a), exu.ConfigurationType.Initial)

    def __call__(self, z: np.ndarray) -> SolidMapValue:
        q0, v0, w0 = self.unpack(z)
        self._set_start(q0, v0, w0)
        t0 = time.perf_counter()
        message = ""
        try:
            with Quiet(), Interruptible():
                ok = self.solver.SolveSystem(self.body.mbs, self.settings)
        except exu.ExudynError as exc:
            ok, message = False, (str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
        self.evaluations += 1
        wall = time.perf_counter() - t0
        s, pulled_in = self._samples()
        extrema = refined_extrema(s)
        sd = self.body.mbs.systemData
        t_end = sd.GetTime()
        done = ok and not pulled_in and abs(t_end - self.period) <= 1e-6 * self.h
        if not done:
            outcome = "pull-in" if pulled_in else "solver-failure"
            return SolidMapValue(None, extrema, outcome, None, message or "period not completed", wall)
        sl = slice(self.mi, self.mi + self.n)
        q1 = np.array(sd.GetODE2Coordinates())[sl]
        v1 = np.array(sd.GetODE2Coordinates_t())[sl]
        a1 = np.array(sd.GetODE2Coordinates_tt())[sl]
        g1 = np.array(self.solver.GetAAlgorithmic())[sl]
        return SolidMapValue(self.restart_vector(q1, v1, a1, g1), extrema, "ok", (q1, v1), "", wall)
