"""The one-drive-period map of the exudyn gyroscope model, consistent with a continuous run
(docs/fem-model.md, "The one-period map").

One exudyn system is built once and integrated over one drive period per evaluation. The
map acts on the full state of exudyn's generalized-alpha integrator at a period boundary,
so that iterating it reproduces a continuous transient step for step:

* exudyn's step from (q0, v0, x''0, a0) (positions, velocities, accelerations, algorithmic
  accelerations; CSolverImplicitSecondOrder.cpp, ComputeNewtonUpdate/FinalizeNewton, Arnold &
  Bruls 2007) depends on (x''0, a0) only through the predictor
  q1* = q0 + h v0 + h^2 (1/2 - beta) a0 + h^2 beta a1*,  v1* = v0 + h (1 - gamma) a0 + h gamma a1*,
  a1* = (alpha_f x''0 - alpha_m a0) / (1 - alpha_m).
* A restart can only set one acceleration vector (exudyn 1.13: computeInitialAccelerations =
  False, resetAccelerations = False start from the initial ODE2 accelerations, with
  a0 = x''0). The start (q0', v0', w, w) with
  w = (alpha_f x''0 - alpha_m a0) / (alpha_f - alpha_m),
  v0' = v0 + h (1 - gamma)(a0 - w),  q0' = q0 + h^2 (gamma - beta - 1/2)(a0 - w)
  has the same predictor, hence the same step (to the Newton tolerance): the map's vector is
  z = (q0', v0' / w_e, h^2 w) (3 n,), w_e the applied drive rate, h the time step (model
  units). Each block is weighted by its effect on the next positions (q1 changes by h v0 and
  by ~h^2 w), so that ||P(z) - z|| measures position-size defects; the accelerations
  themselves carry the Newton noise amplified by 1/(beta h^2) and would dominate an
  unweighted norm (1e-8 relative against 1e-12 weighted).
* The twist angle psi0 of the tip body is constrained only at velocity level (psi0' = Omega,
  fem.model), so an offset of psi0 would be a neutral direction (a spurious multiplier 1):
  the map sets psi0 = Omega t exactly (0 after the rotation back) at each period end,
  the position-level form of that constraint.

Each evaluation re-expresses the end state at base angle 0 and drive phase 0 (rotation about
the spin axis, fem.states.rotated_about_spin_axis; the model is invariant under it), so the
map is autonomous. Dynamic pull-in inside a period is an outcome, not an exception.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import exudyn as exu

from gyroval.rom.device import Device, OperatingPoint

from . import units as U
from .interrupt import Interruptible
from .model import FemOptions, build_model
from .observe import BaseFrameMonitor, PeriodExtrema
from .settings import (DYNAMIC_PULLIN_FRACTION, SPECTRAL_RADIUS, STEPS_PER_PERIOD, JacobianRefresh, Quiet,
                       dynamic_settings, integrator_frequency_ratio)
from .states import FemState, RomState, rotated_about_spin_axis, set_initial_from_fem, set_initial_from_rom

#: Newton relative tolerance of the period map's steps (the transient's is 1e-8): with it the
#: map's noise is <= 1e-10 relative of the state (docs/fem-model.md), well below the
#: 1e-8 the orbit solver asks for.
MAP_NEWTON_RTOL = 1e-10
#: Where the absolute Newton tolerance ends the steps' iterations (small forces: 0.1 V) the
#: modified Newton method's last iterate is only just inside it, and the map's noise reaches
#: 1-5e-8 of the state (second differences, 8 elements, 0.1 V; docs/fem-model.md);
#: full Newton (a fresh Jacobian every iteration, quadratic convergence) lowers it to 2-7e-9 at
#: ~4x the cost per period. ``FemPeriodMap.full_newton`` switches between the two.


def generalized_alpha_coefficients(spectral_radius: float = SPECTRAL_RADIUS) -> tuple[float, float, float, float]:
    """(alpha_m, alpha_f, gamma, beta) of exudyn's generalized-alpha scheme (Arnold & Bruls 2007)."""
    rho = float(spectral_radius)
    am, af = (2 * rho - 1) / (rho + 1), rho / (rho + 1)
    gam = 0.5 + af - am
    return am, af, gam, 0.25 * (gam + 0.5) ** 2


@dataclass(frozen=True)
class PeriodMapValue:
    """One evaluation of the period map.

    ``state``: z after one period (3 n,), None unless ``outcome == "ok"``; ``extrema``: this
    period's p_max, p_min, q_max, q_min, CoM y max/min, CoM z max/min (/ g), shape (8,);
    ``fem_state``: the physical end state (base angle 0), for fem.transient.simulate.
    ``outcome``: "ok", "pull-in" or "solver-failure"."""

    state: np.ndarray | None
    extrema: np.ndarray
    outcome: str
    fem_state: FemState | None = None
    message: str = ""
    wall_s: float = 0.0


class AlphaStateVector:
    """The period map's vector z = (q, v / w_e, w h^2) of a generalized-alpha state, the
    restart equivalent to an integrator state (module docstring), the start with consistent
    accelerations and the map's Newton mode; the map provides n (positions), dim = 3 n, w_e
    (velocity scale, 1/s), h (step, s), ``coefficients`` (alpha_m, alpha_f, gamma, beta) and
    ``settings`` (the exudyn SimulationSettings of its periods)."""

    @property
    def full_newton(self) -> bool:
        """Full (True) or modified (False) Newton in the map's steps."""
        return not self.settings.timeIntegration.newton.useModifiedNewton

    @full_newton.setter
    def full_newton(self, value: bool) -> None:
        self.settings.timeIntegration.newton.useModifiedNewton = not bool(value)

    def consistent_vector(self, mbs, settings, q: np.ndarray, v: np.ndarray, coordinates=slice(None)) -> np.ndarray:
        """z of a start at (q, v) with the consistent accelerations exudyn computes at the
        start of a plain transient (x''0 = a0): ``mbs``'s initial ODE2 state must hold the
        start; ``settings``: a one-step SimulationSettings of the map (initial accelerations
        switched on here); ``coordinates``: the map's coordinates among mbs's ODE2 ones."""
        settings.timeIntegration.generalizedAlpha.computeInitialAccelerations = True
        solver = exu.MainSolverImplicitSecondOrder()
        with Quiet(), Interruptible():
            solver.InitializeSolver(mbs, settings)
            acc = np.array(mbs.systemData.GetODE2Coordinates_tt(exu.ConfigurationType.Current))[coordinates]
            solver.FinalizeSolver(mbs, settings)
        return self.pack(q, v, acc)

    def pack(self, q: np.ndarray, v: np.ndarray, w: np.ndarray) -> np.ndarray:
        return np.concatenate([q, v / self.w_e, w * self.h**2])

    def unpack(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        z = np.asarray(z, dtype=float)
        if z.shape != (self.dim,) or not np.all(np.isfinite(z)):
            raise ValueError(f"period-map vector: shape {z.shape} (need ({self.dim},)) or not finite")
        n = self.n
        return z[:n], z[n:2 * n] * self.w_e, z[2 * n:] / self.h**2

    def restart_vector(self, q0, v0, acc0, alg0) -> np.ndarray:
        """z of the restart equivalent to the integrator state (q0, v0, x''0, a0) (module docstring)."""
        am, af, gam, bet = self.coefficients
        w = (af * acc0 - am * alg0) / (af - am)
        d = alg0 - w
        return self.pack(q0 + self.h**2 * (gam - bet - 0.5) * d, v0 + self.h * (1.0 - gam) * d, w)


class FemPeriodMap(AlphaStateVector):
    """P(z): one drive period of the FEM from the integrator state z (see the module docstring).

    Built once for (device, op: spin, both biases and v_ac (V), freq_hz, n_elements,
    steps_per_period); every call reuses
    the exudyn system. ``full_newton``: full instead of modified Newton in every step (lower
    noise, ~4x the cost; settable later, see MAP_NEWTON_RTOL). ``period_correction`` as in fem.transient.simulate (drive applied at
    freq_hz * integrator_frequency_ratio). ``evaluations`` counts the periods integrated.
    ``runner``: a fem.parallel.PeriodPool (or None, serial) on which :meth:`map_many` runs
    batches of independent periods.
    """

    def __init__(self, device: Device, op: OperatingPoint, freq_hz: float, n_elements: int = 8,
                 steps_per_period: int = STEPS_PER_PERIOD, period_correction: bool = True,
                 newton_rtol: float = MAP_NEWTON_RTOL, full_newton: bool = False, runner=None):
        if not (math.isfinite(freq_hz) and freq_hz > 0):
            raise ValueError(f"freq_hz = {freq_hz!r}: must be finite and > 0")
        if int(steps_per_period) != steps_per_period or steps_per_period < 8:
            raise ValueError(f"steps_per_period = {steps_per_period!r}: must be an integer >= 8")
        self.device, self.op, self.freq_hz = device, op, float(freq_hz)
        self.n_elements, self.steps_per_period = int(n_elements), int(steps_per_period)
        self.v_ac_v, self.period_correction = float(op.v_ac_v), bool(period_correction)
        self.newton_rtol = float(newton_rtol)
        self.runner = runner
        self.excitation_hz = self.freq_hz * (integrator_frequency_ratio(steps_per_period)
                                             if period_correction else 1.0)
        self.model = build_model(device, op,
                                 FemOptions(n_elements=n_elements, drive_freq_hz=self.excitation_hz))
        self.period_model = U.to_model(1.0 / self.excitation_hz, "time")
        self.h = self.period_model / self.steps_per_period
        self.w_e = 2.0 * math.pi / self.period_model
        self.theta = U.to_model(self.model.omega_rad_s, "rate") * self.period_model
        self.n = len(self.model.mbs.systemData.GetODE2Coordinates(exu.ConfigurationType.Initial))
        self.psi0_index = self.model.mbs.GetNodeODE2Index(self.model.tip_node) + 3
        self.dim = 3 * self.n
        self.coefficients = generalized_alpha_coefficients()
        self.settings = dynamic_settings(n_elements, self.h, self.steps_per_period)
        self.settings.timeIntegration.newton.relativeTolerance = float(newton_rtol)
        # no adaptive step: a period is exactly steps_per_period steps (a failed step is an outcome)
        self.settings.timeIntegration.adaptiveStep = False
        ga = self.settings.timeIntegration.generalizedAlpha
        ga.computeInitialAccelerations = False
        ga.resetAccelerations = False
        self.full_newton = full_newton
        self.solver = exu.MainSolverImplicitSecondOrder()
        self.model.mbs.sys["dynamicSolver"] = self.solver   # read by JacobianRefresh
        self.evaluations = 0
        self._run: dict = {}
        self.model.mbs.SetPostStepUserFunction(self._post_step)
        if hasattr(runner, "prepare"):
            runner.prepare(self.spec())   # the workers build their copies meanwhile

    # --- state <-> vector -------------------------------------------------------------
    def vector_from_state(self, state: FemState | RomState) -> np.ndarray:
        """z for a start at ``state`` (velocities and positions), with the consistent initial
        accelerations that exudyn computes at the start of a plain transient (x''0 = a0)."""
        if isinstance(state, FemState):
            set_initial_from_fem(self.model, state)
        else:
            set_initial_from_rom(self.model, state)
        sd = self.model.mbs.systemData
        q = np.array(sd.GetODE2Coordinates(exu.ConfigurationType.Initial))
        v = np.array(sd.GetODE2Coordinates_t(exu.ConfigurationType.Initial))
        ss = dynamic_settings(self.n_elements, self.h, 1)
        # EXUdense: the only solver with which exudyn adds the (C_q v)_q v term of moving constraints
        ss.linearSolver.solverType = exu.LinearSolverType.EXUdense
        return self.consistent_vector(self.model.mbs, ss, q, v)

    # --- one period -------------------------------------------------------------------------
    def _post_step(self, mbs, t) -> bool:
        r = self._run
        k = round(t / self.h)
        if k != 0:
            r["refresh"](mbs)
        vals = r["monitor"].observe(t)
        r["extrema"].add(vals)
        if max(vals[2], vals[3]) >= DYNAMIC_PULLIN_FRACTION:
            r["outcome"] = "pull-in"
            return False
        if k != 0 and k % self.steps_per_period == 0 and abs(t - k * self.h) <= 0.1 * self.h:
            sd = mbs.systemData
            r["ends"].append((np.array(sd.GetODE2Coordinates()), np.array(sd.GetODE2Coordinates_t()),
                              np.array(sd.GetODE2Coordinates_tt()), np.array(self.solver.GetAAlgorithmic()), t,
                              np.array(r["extrema"].close(), dtype=float)))
        return True

    def _end_value(self, end, wall: float) -> PeriodMapValue:
        q1, v1, a1, g1, t_end, extrema = end
        theta = U.to_model(self.model.omega_rad_s, "rate") * t_end
        rot = lambda v: rotated_about_spin_axis(self.model, np.zeros_like(v), v, theta)[1]  # noqa: E731
        qr, vr = rotated_about_spin_axis(self.model, q1, v1, theta)
        qr[self.psi0_index] = 0.0   # psi0 = Omega t (module docstring)
        z1 = self.restart_vector(qr, vr, rot(a1), rot(g1))
        fem = FemState(self.n_elements, tuple(float(x) for x in qr), tuple(float(x) for x in vr))
        return PeriodMapValue(z1, extrema, "ok", fem, "", wall)

    def continuous(self, z: np.ndarray, periods: int = 1) -> list[PeriodMapValue]:
        """``periods`` drive periods in one continuous exudyn run from z: the value at each
        period end (the run stops at the first failed period, whose value is the last)."""
        q0, v0, w0 = self.unpack(z)
        mbs = self.model.mbs
        sd = mbs.systemData
        sd.SetODE2Coordinates(list(q0), exu.ConfigurationType.Initial)
        sd.SetODE2Coordinates_t(list(v0), exu.ConfigurationType.Initial)
        sd.SetODE2Coordinates_tt(list(w0), exu.ConfigurationType.Initial)
        ti = self.settings.timeIntegration
        ti.numberOfSteps = int(periods) * self.steps_per_period
        ti.endTime = ti.numberOfSteps * self.h
        self._run = {"monitor": BaseFrameMonitor(self.model), "extrema": PeriodExtrema(4),
                     "refresh": JacobianRefresh(), "outcome": "", "ends": []}
        t0 = time.perf_counter()
        message = ""
        try:
            with Quiet(), Interruptible():
                ok = self.solver.SolveSystem(mbs, self.settings)
        except exu.ExudynError as exc:
            ok, message = False, (str(exc).splitlines()[0] if str(exc) else type(exc).__name__)
        r = self._run
        self.evaluations += len(r["ends"]) + (0 if len(r["ends"]) == periods else 1)
        wall = (time.perf_counter() - t0) / max(1, periods)
        out = [self._end_value(e, wall) for e in r["ends"]]
        if len(out) < periods:
            extrema = np.array(r["extrema"].close(), dtype=float)
            reason = r["outcome"] or ("pull-in" if max(extrema[4], extrema[6]) > 1.0 / 3.0 else "solver-failure")
            out.append(PeriodMapValue(None, extrema, reason, None, message or ("period not completed" if ok else
                                                                                "exudyn solver failed"), wall))
        return out

    def __call__(self, z: np.ndarray) -> PeriodMapValue:
        """One period from z (a restart: same result as a continuous run, to Newton tolerance)."""
        return self.continuous(z, 1)[-1]

    def spec(self):
        """The fem.parallel.MapSpec of this map (its inputs, the full_newton setting as it is now)."""
        from .parallel import MapSpec

        return MapSpec(self.device, self.op, self.freq_hz, self.n_elements, self.steps_per_period,
                       self.period_correction, self.newton_rtol, self.full_newton)

    @property
    def batch_width(self) -> int:
        """Periods that run at once in :meth:`map_many` (the runner's workers; 1 serial)."""
        return int(self.runner.workers) if self.runner is not None else 1

    def map_many(self, items) -> list[PeriodMapValue]:
        """[self(z) for (z,) in items] (rom.continuation.batch), on ``runner`` if set (its inline
        periods on this map itself): the same values (a period depends on z only)."""
        if self.runner is None:
            return [self(z) for (z,) in items]
        spec, e0 = self.spec(), self.evaluations
        out = self.runner.run([(spec, z) for (z,) in items], local=self.__call__)
        self.evaluations = e0 + len(items)   # the inline periods (self.__call__) counted once
        return out
