"""Solver settings of the exudyn gyroscope model: time grid, generalized-alpha spectral radius,
Newton tolerances, the Jacobian-refresh rule of the modified Newton method, and the
integrator's period error (:func:`integrator_frequency_ratio`).

Time step: the trapezoidal/generalized-alpha phase error shifts a mode by about
-(w h)^2/12 (Hughes, The Finite Element Method, sec. 9.3); STEPS_PER_PERIOD = 600
keeps it at -9.25e-6 for the first modes (exactly: :func:`integrator_frequency_ratio`;
``fem.transient.simulate`` corrects the drive frequency for it by default). Newton: modified
Newton with the Jacobian refresh rule :class:`JacobianRefresh` (docs/fem-model.md).
"""

from __future__ import annotations

import math

import numpy as np
import exudyn as exu

from gyroval.rom.errors import UsageError

from .model import FemModel

#: Drive-period subdivision; period error 9.25e-6 at 600 steps per period (integrator_frequency_ratio).
STEPS_PER_PERIOD = 600
#: Generalized-alpha spectral radius at infinity: < 1 is required with index-3
#: constraints; 0.9 damps the axial modes (w h ~ 1.6) and adds < 1e-6 to the first
#: modes' damping ratio at 600 steps per period.
SPECTRAL_RADIUS = 0.9
#: Newton absolute residual tolerance, model force units (uN). The residual floor of
#: the cable (round-off of E A times the axial strain) is 2e-8 .. 3e-7 uN for 2 .. 64
#: elements; 1e-7 * (1 + n/16) sits just above it.
def newton_abs_tol(n_elements: int) -> float:
    return 1e-7 * (1.0 + n_elements / 16.0)


#: CoM deflection / gap beyond which a transient is declared dynamically pulled in.
DYNAMIC_PULLIN_FRACTION = 0.9
#: CoM deflection / gap below which a solver failure is never read as pull-in: 1/3 is the
#: parallel-plate static pull-in deflection, no state below it is on the way to the electrode
#: by electrostatics alone (docs/fem-model.md, "Outcomes").
PULLIN_REGION_FRACTION = 1.0 / 3.0
#: Time steps per period of the stiffer first mechanical mode at least. At a low drive
#: frequency 600 steps per drive period leave the first modes under-resolved (100 Hz: 1.7
#: steps per 35 kHz period, w h = 3.7) and Newton jumps from 0.0097 g to 0.91 g in one
#: step from a converged start (8 elements): a false "pull-in after 0 periods".
STEPS_PER_MODE_PERIOD = 20
#: Cap on the time steps of one transient (about 5 to 10 minutes at 8 elements); a run that
#: reaches it ends 'max-periods' with a message naming the cap.
MAX_TRANSIENT_STEPS = 2_000_000


def resolving_steps_per_period(first_mode_hz: float, freq_hz: float, steps_per_period: int) -> int:
    """``steps_per_period``, raised so that a step is at most 1/STEPS_PER_MODE_PERIOD of the
    first mode's period (``first_mode_hz``, the stiffer plane's): the count a transient at
    drive frequency ``freq_hz`` uses."""
    return max(int(steps_per_period), math.ceil(STEPS_PER_MODE_PERIOD * first_mode_hz / freq_hz))


# --- settings ------------------------------------------------------------------------
def static_settings(n_elements: int) -> exu.SimulationSettings:
    ss = exu.SimulationSettings()
    ss.staticSolver.verboseMode = 0
    ss.staticSolver.newton.relativeTolerance = 1e-9
    ss.staticSolver.newton.absoluteTolerance = newton_abs_tol(n_elements)
    ss.staticSolver.newton.maxIterations = 30
    ss.staticSolver.adaptiveStep = False
    ss.solution.file.write = False
    ss.solution.sensors.active = False
    ss.show.computationTime = False
    return ss


def dynamic_settings(n_elements: int, step_model: float, n_steps: int, start_model: float = 0.0,
                     spectral_radius: float = SPECTRAL_RADIUS) -> exu.SimulationSettings:
    ss = exu.SimulationSettings()
    ti = ss.timeIntegration
    ti.startTime = start_model
    ti.endTime = start_model + n_steps * step_model
    ti.numberOfSteps = n_steps
    ti.verboseMode = 0
    ti.adaptiveStep = True
    ti.generalizedAlpha.spectralRadius = spectral_radius
    ti.generalizedAlpha.computeInitialAccelerations = True
    ti.newton.relativeTolerance = 1e-8
    # modified Newton: exudyn refreshes the Jacobian within a step when an iteration (from
    # the third on) contracts the residual by less than 100x (default 2x); the refresh
    # between steps that keeps spinning, loaded runs at 2 iterations per step is the
    # post-step rule JacobianRefresh, which simulate() and ringdown() install (other
    # callers: install_jacobian_refresh); docs/fem-model.md, "Newton convergence and speed"
    ti.newton.modifiedNewtonContractivity = 0.01
    ti.newton.absoluteTolerance = newton_abs_tol(n_elements)
    # linear solver: Eigen's dense LU up to 16 elements, sparse above (steps/s of each:
    # docs/fem-model.md, "Newton convergence and speed")
    ss.linearSolver.solverType = (exu.LinearSolverType.EigenDense if n_elements <= 16
                                  else exu.LinearSolverType.EigenSparse)
    ss.solution.file.write = False
    ss.solution.sensors.active = False
    ss.show.computationTime = False
    return ss


#: Jacobian refresh of the modified Newton method (see :class:`JacobianRefresh`): a refresh
#: is requested once the steps since the last one have needed this many Newton iterations
#: beyond two in total. A Jacobian (assembly + factorisation) costs about as much as 5-10
#: iterations at 8 elements; refreshing on the first excess iteration costs more Jacobians
#: than it saves iterations at high spin (Omega = 6283 rad/s, docs/fem-model.md).
JACOBIAN_REFRESH_EXCESS = 10


class JacobianRefresh:
    """Post-step rule that refreshes the stale Jacobian of exudyn's modified Newton method.

    Why: exudyn restarts every step's Newton iteration with zero Lagrange multipliers, so the
    first residual carries the full constraint reactions. Under V_DC the clamp and the
    tip-body attachment carry the static electrostatic load; spinning, these reactions and
    the orientation constraint's Jacobian rotate with the base, and a Jacobian computed at a
    base angle delta ago contracts the residual only by ~delta per iteration. exudyn's own
    trigger (contractivity worse than ``modifiedNewtonContractivity`` from the third
    iteration on) then never fires and every step needs 3 iterations instead of 2.

    Rule ("rent or buy"): count the iterations beyond ``target`` per step since the last
    Jacobian; when they reach ``excess``, ask for a fresh Jacobian for the next step
    (``mbs.solverSignalJacobianUpdate``). The wasted work is thus bounded by about the cost
    of one Jacobian per refresh, whatever the spin rate.
    """

    def __init__(self, excess: int = JACOBIAN_REFRESH_EXCESS, target: int = 2):
        self.excess, self.target = int(excess), int(target)
        self.count = 0
        self.refreshes = 0
        self._it = None

    def __call__(self, mbs) -> None:
        it = self._it
        if it is None:
            it = self._it = mbs.sys["dynamicSolver"].it
        extra = it.newtonSteps - self.target
        if extra > 0:
            self.count += extra
            if self.count >= self.excess:
                mbs.solverSignalJacobianUpdate = True
                self.count = 0
                self.refreshes += 1


def install_jacobian_refresh(model: FemModel, excess: int = JACOBIAN_REFRESH_EXCESS) -> JacobianRefresh:
    """Set a post-step function that applies :class:`JacobianRefresh` (for runs that have no
    post-step function of their own, e.g. benchmarks); returns the rule."""
    rule = JacobianRefresh(excess)

    def post_step(mbs, t):
        rule(mbs)
        return True

    model.mbs.SetPostStepUserFunction(post_step)
    return rule


# --- integrator period error ---------------------------------------------------------------
def integrator_frequency_ratio(steps_per_period: float, spectral_radius: float = SPECTRAL_RADIUS) -> float:
    """omega_bar / omega of exudyn's generalized-alpha scheme for an undamped oscillator
    x'' + omega^2 x = 0 at omega h = 2 pi / steps_per_period: the discrete system oscillates
    (and resonates) at omega_bar, i.e. ~(1 - (omega h)^2 / 12) omega.

    From the eigenvalues exp(+-i omega_bar h) of the one-step amplification matrix of the
    scheme as exudyn implements it (Arnold & Bruls, Multibody Syst. Dyn. 18 (2007) 185-202;
    CSolverImplicitSecondOrder.cpp): alpha_m = (2 rho - 1)/(rho + 1), alpha_f = rho/(rho + 1),
    gamma = 1/2 + alpha_f - alpha_m, beta = (gamma + 1/2)^2 / 4, algorithmic accelerations
    (1 - alpha_m) a1 + alpha_m a0 = (1 - alpha_f) x''1 + alpha_f x''0.
    """
    if steps_per_period <= 2:
        raise UsageError(f"steps_per_period = {steps_per_period!r}: must be > 2")
    rho = float(spectral_radius)
    am, af = (2 * rho - 1) / (rho + 1), rho / (rho + 1)
    gam = 0.5 + af - am
    bet = 0.25 * (gam + 0.5) ** 2
    wh = 2 * math.pi / steps_per_period
    w2 = wh * wh          # time unit h: omega h -> omega
    # unknowns z1 = (x1, v1, xdd1, a1); A1 z1 = A0 z0
    a1 = np.array([[1, 0, 0, -bet], [0, 1, 0, -gam], [0, 0, -(1 - af), 1 - am], [w2, 0, 1, 0]], float)
    a0 = np.array([[1, 1, 0, 0.5 - bet], [0, 1, 0, 1 - gam], [0, 0, af, -am], [0, 0, 0, 0]], float)
    lam = np.linalg.eigvals(np.linalg.solve(a1, a0))
    osc = lam[np.abs(lam.imag) > 1e-12]
    k = np.argmax(np.abs(osc))
    return float(abs(np.angle(osc[k])) / wh)



class Quiet:
    """Silence exudyn's console output (failed Newton solves are expected near pull-in)."""

    def __enter__(self):
        self.saved = exu.config.printToConsole
        exu.config.printToConsole = False

    def __exit__(self, *exc):
        exu.config.printToConsole = self.saved
        return False
