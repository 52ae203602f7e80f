"""Analyses of the exudyn gyroscope model (SI in, SI out).

* :func:`modes` - natural frequencies linearised about the static equilibrium under
  V_DC at Omega = 0: static solve, then the linearised M, K projected into the null
  space of the constraint Jacobian (exudyn ComputeLinearizedSystem) and the
  symmetric generalized eigenproblem K x = w^2 M x (scipy eigh).
* :func:`static_equilibrium`, :func:`static_pullin` - statics under V_DC with
  voltage stepping from the last stable state; pull-in by bisection on V_DC, an
  equilibrium counting as found only if Newton converges and the projected tangent
  stiffness is positive definite (stable).
* :func:`simulate` - transient (generalized-alpha) from rest or from a ROM state,
  per-drive-period extrema, steady-state detection (per-period change, or an Aitken
  estimate of the distance left), dynamic pull-in as an outcome; correction of the
  integrator's period error (:func:`integrator_frequency_ratio`, on by default).
* :func:`ringdown` - free decay at any Omega; the two (gyroscopically split)
  frequencies and damping ratios by a two-channel matrix-pencil fit of damped
  sinusoids (Hua & Sarkar, IEEE Trans. ASSP 38 (1990) 814-824) to p(t), q(t).

Time step: the trapezoidal/generalized-alpha phase error shifts a mode by about
-(w h)^2/12 (Hughes, The Finite Element Method, sec. 9.3); STEPS_PER_PERIOD = 600
keeps it at -9.25e-6 for the first modes (exactly: :func:`integrator_frequency_ratio`;
:func:`simulate` corrects the drive frequency for it by default). Newton: modified Newton
with the Jacobian refresh rule :class:`JacobianRefresh`. Statics and modes run at
Omega = 0: the spin enters the statics only through centrifugal softening,
M Omega^2 / k ~ 2e-7 for the default device (docs/fem-model.md).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sl
import exudyn as exu

from gyroval.rom import modes as rom_modes
from gyroval.rom.model import GyroscopeROM
from gyroval.rom.params import DeviceParams
from gyroval.rom.simulate import free_decay_per_period

from . import units as U
from .model import FemModel, FemOptions, build_model

#: Drive-period subdivision; period error 9.25e-6 at 600 steps per period (integrator_frequency_ratio).
STEPS_PER_PERIOD = 600
#: Generalized-alpha spectral radius at infinity: < 1 is required with index-3
#: constraints; 0.9 damps the axial modes (w h ~ 1.6) and adds < 1e-6 to the first
#: modes' damping ratio at 600 steps per period (measured: docs/fem-model.md).
SPECTRAL_RADIUS = 0.9
#: Newton absolute residual tolerance, model force units (uN). The residual floor of
#: the cable (round-off of E A times the axial strain) is 2e-8 .. 3e-7 uN for 2 .. 64
#: elements; 1e-7 * (1 + n/16) sits just above it.
def newton_abs_tol(n_elements: int) -> float:
    return 1e-7 * (1.0 + n_elements / 16.0)


#: CoM deflection / gap beyond which a transient is declared dynamically pulled in.
DYNAMIC_PULLIN_FRACTION = 0.9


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
    # callers: install_jacobian_refresh); measured in docs/fem-model.md
    ti.newton.modifiedNewtonContractivity = 0.01
    ti.newton.absoluteTolerance = newton_abs_tol(n_elements)
    # linear solver, steps/s measured with electrostatics (EigenDense / EigenSparse /
    # EXUdense): 8 elements 7448 / 6657 / 7505, 16: 4569 / 4404 / 4094, 32: 1827 / 2638 / 1612;
    # Eigen's dense LU also factorises ~1.5x faster than EXUdense (full Newton at 8 elements)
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
#: than it saves iterations at high spin (measured at Omega = 6283 rad/s).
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
        raise ValueError(f"steps_per_period = {steps_per_period!r}: must be > 2")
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


# --- state helpers ---------------------------------------------------------------------
class _Quiet:
    """Silence exudyn's console output (failed Newton solves are expected near pull-in)."""

    def __enter__(self):
        self.saved = exu.config.printToConsole
        exu.config.printToConsole = False

    def __exit__(self, *exc):
        exu.config.printToConsole = self.saved
        return False


def _solve_static(model: FemModel) -> bool:
    """Static solve from the initial state; on success the result becomes the initial state."""
    try:
        with _Quiet():
            ok = model.mbs.SolveStatic(static_settings(model.n_elements), updateInitialValues=True)
    except exu.ExudynError:
        return False
    return bool(ok)


def _linearized(model: FemModel) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(M, K, N): mass and stiffness in the constraint null space, N maps them back (rows)."""
    mm, kk, _, _, nn = model.mbs.ComputeLinearizedSystem(
        static_settings(model.n_elements), projectIntoConstraintNullspace=True,
        returnConstraintJacobian=True, returnConstraintNullspace=True)
    return mm, 0.5 * (kk + kk.T), nn


def _is_stable(model: FemModel) -> bool:
    _, kk, _ = _linearized(model)
    return bool(np.linalg.eigvalsh(kk)[0] > 0.0)


def _initial_to_current(model: FemModel) -> None:
    sd = model.mbs.systemData
    sd.SetSystemState(sd.GetSystemState(exu.ConfigurationType.Initial), exu.ConfigurationType.Current)


# --- statics ---------------------------------------------------------------------------
@dataclass(frozen=True)
class StaticResult:
    """Static state under V_DC (Omega = 0). Deflections: CoM toward each electrode, m."""

    has_equilibrium: bool
    v_dc_v: float
    sense_deflection_m: float
    drive_deflection_m: float
    p: float
    q: float
    n_elements: int
    reason: str = ""


def _static_model(params: DeviceParams, n_elements: int) -> FemModel:
    return build_model(params, FemOptions(n_elements=n_elements, omega_rad_s=0.0, v_dc_v=0.0, v_ac_v=0.0,
                                          damping=False))


def _march(model: FemModel, v_from: float, v_to: float, max_halvings: int = 12) -> tuple[bool, float]:
    """Step V_DC from v_from (a stable initial state) to v_to; returns (reached, last stable V)."""
    v_ok, dv = v_from, v_to - v_from
    halvings = 0
    while v_ok < v_to:
        v_try = min(v_to, v_ok + dv)
        saved = model.mbs.systemData.GetSystemState(exu.ConfigurationType.Initial)
        model.set_voltages(v_try)
        if _solve_static(model) and _inside_gap(model) and _is_stable(model):
            v_ok = v_try
            dv *= 1.5
        else:
            model.mbs.systemData.SetSystemState(saved, exu.ConfigurationType.Initial)
            model.set_voltages(v_ok)
            dv *= 0.5
            halvings += 1
            if halvings > max_halvings:
                return False, v_ok
    return True, v_ok


def _inside_gap(model: FemModel) -> bool:
    """The solution is physical: the CoM has not passed an electrode (d < g on both axes).
    A large load step can otherwise converge to a spurious equilibrium beyond the plate."""
    _initial_to_current(model)
    com = model.com_displacement_m()
    return bool(max(com[1], com[2]) < model.params.gap_m)


def _result(model: FemModel, v: float, ok: bool, reason: str = "") -> StaticResult:
    if not ok:
        return StaticResult(False, v, math.nan, math.nan, math.nan, math.nan, model.n_elements, reason)
    _initial_to_current(model)
    com = model.com_displacement_m()
    p, q = model.pq()
    return StaticResult(True, v, float(com[1]), float(com[2]), p, q, model.n_elements)


def static_equilibrium(params: DeviceParams, n_elements: int = 8, v_dc_v: float | None = None) -> StaticResult:
    """Stable static equilibrium under V_DC on both electrodes (default: params.v_dc_v)."""
    v = params.v_dc_v if v_dc_v is None else float(v_dc_v)
    model = _static_model(params, n_elements)
    reached, v_last = _march(model, 0.0, abs(v))
    if not reached:
        return _result(model, v, False, f"no static equilibrium at V_DC = {v:g} V: the stable branch ends "
                                        f"between {v_last:.6g} V and {v:g} V (static pull-in)")
    return _result(model, v, True)


@dataclass(frozen=True)
class PullinResult:
    """Static pull-in (Omega = 0): V_DC on both electrodes at which the stable branch ends."""

    pullin_voltage_v: float          # midpoint of the final bracket
    bracket_v: tuple[float, float]   # (last stable, first without stable equilibrium)
    sense_deflection_m: float        # CoM deflection at the last stable state
    drive_deflection_m: float
    n_elements: int
    static_solves: int


def static_pullin(params: DeviceParams, n_elements: int = 8, rtol: float = 1e-5,
                  v_start_v: float = 5.0) -> PullinResult:
    """Bisection on V_DC for the end of the stable static branch (relative width ``rtol``)."""
    model = _static_model(params, n_elements)
    solves = 0
    v_lo, v_hi = 0.0, None
    v = v_start_v
    while v_hi is None:  # bracket by doubling
        reached, v_last = _march(model, v_lo, v)
        solves += 1
        if reached:
            v_lo, v = v, 2.0 * v
        else:
            v_lo, v_hi = v_last, v
        if v > 1e6:
            raise RuntimeError("static pull-in: no loss of equilibrium below 1e6 V")
    state_lo = model.mbs.systemData.GetSystemState(exu.ConfigurationType.Initial)
    while (v_hi - v_lo) > rtol * v_hi:
        v_mid = 0.5 * (v_lo + v_hi)
        model.mbs.systemData.SetSystemState(state_lo, exu.ConfigurationType.Initial)
        model.set_voltages(v_lo)
        reached, v_last = _march(model, v_lo, v_mid, max_halvings=4)
        solves += 1
        if reached:
            v_lo, state_lo = v_mid, model.mbs.systemData.GetSystemState(exu.ConfigurationType.Initial)
        else:
            v_hi = v_mid
            if v_last > v_lo:
                v_lo, state_lo = v_last, model.mbs.systemData.GetSystemState(exu.ConfigurationType.Initial)
    model.mbs.systemData.SetSystemState(state_lo, exu.ConfigurationType.Initial)
    res = _result(model, v_lo, True)
    return PullinResult(0.5 * (v_lo + v_hi), (v_lo, v_hi), res.sense_deflection_m, res.drive_deflection_m,
                        n_elements, solves)


# --- modes -------------------------------------------------------------------------------
@dataclass(frozen=True)
class ModalResult:
    """Natural frequencies about the static equilibrium under V_DC (Omega = 0)."""

    frequencies_hz: np.ndarray     # ascending, shape (n_modes,)
    axis: tuple[str, ...]          # 'sense' (y) or 'drive' (z) or 'axial': dominant tip motion
    sense_hz: float                # first mode dominated by y
    drive_hz: float                # first mode dominated by z
    static: StaticResult
    n_elements: int


def modes(params: DeviceParams, n_elements: int = 8, v_dc_v: float | None = None,
          n_modes: int = 6) -> ModalResult:
    """Eigenfrequencies linearised about the static equilibrium under V_DC at Omega = 0."""
    v = params.v_dc_v if v_dc_v is None else float(v_dc_v)
    model = _static_model(params, n_elements)
    st = static_equilibrium(params, n_elements, v) if v != 0.0 else _result(model, 0.0, True)
    if not st.has_equilibrium:
        raise ValueError(st.reason)
    if v != 0.0:
        reached, _ = _march(model, 0.0, abs(v))
        assert reached
    mm, kk, nn = _linearized(model)
    w2, vec = sl.eigh(kk, mm)
    full = nn.T @ vec                       # mode shapes in ODE2 coordinates
    i0 = model.mbs.GetNodeODE2Index(model.beam_nodes[-1])
    axes = []
    for k in range(len(w2)):
        tip = np.abs(full[i0:i0 + 3, k])
        axes.append(("axial", "sense", "drive")[int(np.argmax(tip))])
    f = np.sqrt(np.maximum(w2, 0.0)) / (2 * math.pi) * U.RATE_1_S
    sense = next(f[k] for k in range(len(f)) if axes[k] == "sense")
    drive = next(f[k] for k in range(len(f)) if axes[k] == "drive")
    return ModalResult(f[:n_modes], tuple(axes[:n_modes]), float(sense), float(drive), st, n_elements)


# --- initial states -----------------------------------------------------------------------
@dataclass(frozen=True)
class RomState:
    """A ROM state: p = v(L)/g, q = w(L)/g and their time derivatives (1/s), rotating frame."""

    p: float
    q: float
    dp_dt: float = 0.0
    dq_dt: float = 0.0


@dataclass(frozen=True)
class FemState:
    """The model's full state at the start of a drive period (model units, ODE2 coordinates
    q and velocities q_t, shape (n,)), expressed with the base frame at angle 0 and the drive
    at phase 0: a later :func:`simulate` continues from it at t = 0 (a frequency sweep's
    hand-off from step to step). Valid for a model with the same ``n_elements`` and
    rotary-inertia setting."""

    n_elements: int
    q: tuple
    q_t: tuple

    def to_dict(self) -> dict:
        return {"n_elements": self.n_elements, "q": list(self.q), "q_t": list(self.q_t)}

    @classmethod
    def from_dict(cls, d: dict) -> "FemState":
        return cls(int(d["n_elements"]), tuple(float(x) for x in d["q"]), tuple(float(x) for x in d["q_t"]))


def rotated_about_spin_axis(model: FemModel, q: np.ndarray, q_t: np.ndarray,
                            theta: float) -> tuple[np.ndarray, np.ndarray]:
    """The state (q, q_t) rotated rigidly by -theta about the spin axis x: a state reached at
    base angle theta re-expressed at base angle 0. The model is invariant under rotations
    about x (clamp on the axis, electrodes in the base frame), so the rotated state evolves
    as the original one does, with the base frame and the drive restarted at t = 0.

    Beam nodes (NodePointSlope1, reference on the axis): the y, z parts of position and
    slope displacements and of their rates rotate. Tip node (NodeRigidBodyRxyz,
    R = Rx(psi0) Ry(psi1) Rz(psi2)): Rx(-theta) R only shifts psi0 by -theta, the angle
    rates are unchanged; its position displacement rotates."""
    c, s = math.cos(theta), math.sin(theta)
    q, q_t = np.array(q, dtype=float), np.array(q_t, dtype=float)
    mbs = model.mbs

    def rot(v: np.ndarray, i: int) -> None:
        y, z = v[i], v[i + 1]
        v[i], v[i + 1] = c * y + s * z, -s * y + c * z

    for node in model.beam_nodes:
        j = mbs.GetNodeODE2Index(node)
        for v in (q, q_t):
            rot(v, j + 1)
            rot(v, j + 4)
    j = mbs.GetNodeODE2Index(model.tip_node)
    rot(q, j + 1)
    rot(q_t, j + 1)
    q[j + 3] -= theta
    return q, q_t


def set_initial_from_fem(model: FemModel, state: FemState) -> None:
    """Set the model's initial coordinates and velocities to ``state`` (see FemState)."""
    mbs = model.mbs
    n = len(mbs.systemData.GetODE2Coordinates(exu.ConfigurationType.Initial))
    if state.n_elements != model.n_elements or len(state.q) != n or len(state.q_t) != n:
        raise ValueError(f"FemState of {state.n_elements} elements ({len(state.q)} coordinates) does not fit "
                         f"a model of {model.n_elements} elements ({n} coordinates)")
    mbs.systemData.SetODE2Coordinates(list(state.q), exu.ConfigurationType.Initial)
    mbs.systemData.SetODE2Coordinates_t(list(state.q_t), exu.ConfigurationType.Initial)


def set_initial_from_rom(model: FemModel, state: RomState) -> None:
    """Set the model's initial coordinates and velocities (t = 0, base frame = inertial frame)
    to v = g p phi(x/L), w = g q psi(x/L) with the exact first modes of each plane; the
    inertial velocities add the base spin Omega x r."""
    p = model.params
    g, L = p.gap_m, p.beam_length_m
    phi = rom_modes.sense_plane(p).modes(1)[0]
    psi = rom_modes.drive_plane(p).modes(1)[0]
    om = model.omega_rad_s
    mbs = model.mbs
    n = model.n_elements
    xi = np.linspace(0.0, 1.0, n + 1)
    v, dv = g * state.p * phi(xi), g * state.p * phi(xi, 1) / L
    w, dw = g * state.q * psi(xi), g * state.q * psi(xi, 1) / L
    vt, dvt = g * state.dp_dt * phi(xi), g * state.dp_dt * phi(xi, 1) / L
    wt, dwt = g * state.dq_dt * psi(xi), g * state.dq_dt * psi(xi, 1) / L
    q0 = np.array(mbs.systemData.GetODE2Coordinates(exu.ConfigurationType.Initial)) * 0.0
    u0 = q0.copy()
    lm, vm = U.to_model(1.0, "length"), U.to_model(1.0, "velocity")
    for i, node in enumerate(model.beam_nodes):
        j = mbs.GetNodeODE2Index(node)
        q0[j:j + 6] = [0.0, v[i] * lm, w[i] * lm, 0.0, dv[i], dw[i]]
        # inertial velocity: rotating-frame rate + Omega e_x x (.)
        u0[j:j + 6] = [0.0, (vt[i] - om * w[i]) * vm, (wt[i] + om * v[i]) * vm,
                       0.0, U.to_si(dvt[i] - om * dw[i], "time"), U.to_si(dwt[i] + om * dv[i], "time")]
    j = mbs.GetNodeODE2Index(model.tip_node)
    jb = mbs.GetNodeODE2Index(model.beam_nodes[-1])
    q0[j:j + 3] = q0[jb:jb + 3]
    u0[j:j + 3] = u0[jb:jb + 3]

    def angles(sy: float, sz: float) -> tuple[float, float]:
        """(psi1, psi2) with Ry(psi1) Rz(psi2) e_x parallel to (1, sy, sz)."""
        nrm = math.sqrt(1.0 + sy * sy + sz * sz)
        psi2 = math.asin(sy / nrm)
        psi1 = -math.asin(sz / (nrm * math.cos(psi2)))
        return psi1, psi2

    a1, a2 = angles(dv[-1], dw[-1])
    eps = 1e-7
    j11, j21 = [(x - y) / (2 * eps) for x, y in zip(angles(dv[-1] + eps, dw[-1]), angles(dv[-1] - eps, dw[-1]))]
    j12, j22 = [(x - y) / (2 * eps) for x, y in zip(angles(dv[-1], dw[-1] + eps), angles(dv[-1], dw[-1] - eps))]
    q0[j + 3:j + 6] = [0.0, a1, a2]
    u0[j + 3:j + 6] = [U.to_si(om, "time"), U.to_si(j11 * dvt[-1] + j12 * dwt[-1], "time"),
                       U.to_si(j21 * dvt[-1] + j22 * dwt[-1], "time")]
    mbs.systemData.SetODE2Coordinates(q0, exu.ConfigurationType.Initial)
    mbs.systemData.SetODE2Coordinates_t(u0, exu.ConfigurationType.Initial)


# --- transient ----------------------------------------------------------------------------
class _Monitor:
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


@dataclass
class TransientResult:
    """Outcome and per-period extrema of a forced transient (p, q: beam end / g; com: CoM / g)."""

    outcome: str                       # 'steady', 'pull-in', 'max-periods', 'solver-failure'
    periods: int                       # completed drive periods
    p_max: float
    p_min: float
    q_max: float
    q_min: float
    com_y_max: float                   # CoM deflection toward the sense electrode / g (last period)
    com_y_min: float
    com_z_max: float
    com_z_min: float
    history: np.ndarray                # (periods, 8): p_max, p_min, q_max, q_min, comy max/min, comz max/min
    wall_s: float
    steps: int
    n_elements: int
    steps_per_period: int
    message: str = ""
    excitation_hz: float = math.nan    # drive frequency applied to the beam (see period_correction)
    jacobian_refreshes: int = 0        # requested by JacobianRefresh
    final_state: "FemState | None" = None  # state after the last period (base angle 0, drive phase 0)

    @property
    def steps_per_s(self) -> float:
        return self.steps / self.wall_s if self.wall_s > 0 else math.nan


def simulate(params: DeviceParams, freq_hz: float, v_ac_v: float | None = None, n_elements: int = 8,
             initial: RomState | FemState | None = None, max_periods: int = 2000, min_periods: int = 20,
             steps_per_period: int = STEPS_PER_PERIOD, steady_rtol: float = 1e-5,
             steady_periods: int = 5, omega_rad_s: float | None = None,
             steady_estimate: str = "change", period_correction: bool = True) -> TransientResult:
    """Forced transient at drive frequency ``freq_hz`` from rest (straight, co-rotating beam,
    voltages switched on at t = 0), from a ROM state mapped onto the beam (RomState), or from
    the final state of an earlier run (FemState, e.g. the previous step of a sweep); stops at
    steady state, at dynamic pull-in, or after ``max_periods``. A run that ends on a period
    boundary (steady or max-periods) returns its state as ``final_state``.

    Per-period extrema: the largest/smallest time-step sample, refined by the vertex of the
    parabola through it and its two neighbours (sampling alone reads a peak up to
    (pi/N)^2/2 low at N steps per period: 1.4e-5 at 600; the vertex leaves O((2 pi/N)^4)).

    Steady state (checked after every drive period, once ``min_periods`` are done), with
    D_k the largest change of the eight per-period extrema (p, q, CoM y, z; max and min)
    from period k-1 to k and A the larger of the p and q peak-to-peak amplitudes:

    * ``steady_estimate="change"`` (default): D_k <= steady_rtol * A for each of the last
      ``steady_periods`` periods. The extrema approach their limit geometrically,
      D_k ~ r^k with r ~ exp(-pi / Q) per period for the first modes (0.984 at Q = 200), so
      the distance left is D r/(1-r) ~ 64 D: this criterion leaves ~64 x steady_rtol.
    * ``steady_estimate="aitken"``: the distance left, estimated as D_k r/(1-r) with r the
      largest of the last two ratios D_k/D_{k-1} (the estimate of rom.simulate) and of the
      first modes' free decay per drive period (:func:`slowest_decay_per_period`; see
      :func:`remaining_estimate`), is <= steady_rtol * A in each of the last
      ``steady_periods`` periods; r >= 1 (not yet contracting) never counts as steady.

    ``period_correction`` (default True): generalized-alpha lets the discrete system
    oscillate at omega_bar = omega * :func:`integrator_frequency_ratio` (1 - 9.25e-6 at 600
    steps per period, -0.32 Hz at 34.8 kHz). With True, the beam is driven at
    freq_hz * ratio(steps_per_period), the frequency at which the discrete model sees the
    detuning that the continuous model has at freq_hz (to O(detuning x 9e-6)); the result
    is then the continuous FEM's response at freq_hz. Measured on the default device
    (docs/fem-model.md): FEM - ROM extrema 3.1e-4 -> 0.9e-4 of the amplitude at 1 V,
    34.70 kHz, and 2.9e-4 -> 0.75e-4 at 0.1 V at resonance. False reproduces the
    uncorrected runs. ``TransientResult.excitation_hz`` is the frequency actually applied.
    """
    if freq_hz <= 0:
        raise ValueError(f"freq_hz = {freq_hz!r}: must be > 0")
    if steady_estimate not in ("change", "aitken"):
        raise ValueError(f"steady_estimate = {steady_estimate!r}: must be 'change' or 'aitken'")
    f_exc = freq_hz * integrator_frequency_ratio(steps_per_period) if period_correction else float(freq_hz)
    model = build_model(params, FemOptions(n_elements=n_elements, v_ac_v=v_ac_v, drive_freq_hz=f_exc,
                                           omega_rad_s=omega_rad_s))
    if isinstance(initial, FemState):
        set_initial_from_fem(model, initial)
    elif initial is not None:
        set_initial_from_rom(model, initial)
    period = U.to_model(1.0 / f_exc, "time")
    h = period / steps_per_period
    mon = _Monitor(model)
    refresh = JacobianRefresh()
    hist: list[list[float]] = []
    state = {"step": 0, "calls": 0, "t": 0.0}
    if steady_estimate == "change":
        steady = _is_steady
    else:
        r_min = slowest_decay_per_period(params, freq_hz)

        def steady(hist, rtol, n):
            return _is_steady_aitken(hist, rtol, n, r_min)

    ext = PeriodExtrema(4)

    def post_step(mbs, t):
        # exudyn calls this once for the initial state (t = 0), then after every step. Steps
        # are h long unless Newton fails and the adaptive step cuts one (then extra calls come
        # between grid times): the grid step done is k = round(t / h), and period j ends at the
        # call on the grid point k = j * steps_per_period. exudyn's accumulated time drifts
        # from k h by round-off (1e-6 h after 2e5 steps, measured), a cut step by >= h/2
        k = round(t / h)
        on_grid = abs(t - k * h) <= 0.1 * h
        state["t"] = t
        first = k == 0
        if not first:
            refresh(mbs)
            state["calls"] += 1
            if on_grid:
                state["step"] = k
        vals = mon.observe(t)
        ext.add(vals)
        if max(vals[2], vals[3]) >= DYNAMIC_PULLIN_FRACTION:
            mon.stop_reason = "pull-in"
            return False
        if not first and on_grid and k == (len(hist) + 1) * steps_per_period:
            hist.append(ext.close())
            if len(hist) >= max(min_periods, steady_periods + 1) and steady(hist, steady_rtol, steady_periods):
                mon.stop_reason = "steady"
                return False
        return True

    model.mbs.SetPostStepUserFunction(post_step)
    ss = dynamic_settings(n_elements, h, max_periods * steps_per_period)
    t0 = time.perf_counter()
    message = ""
    try:
        with _Quiet():
            model.mbs.SolveDynamic(ss)
    except exu.ExudynError as exc:
        if not mon.stop_reason:
            message = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            last = max(ext.cur[4], ext.cur[6]) if ext.cur[4] > -math.inf else 0.0
            mon.stop_reason = "pull-in" if last > 1.0 / 3.0 else "solver-failure"
    wall = time.perf_counter() - t0
    outcome = mon.stop_reason or "max-periods"
    arr = np.array(hist) if hist else np.full((0, 8), np.nan)
    last = arr[-1] if len(arr) else np.full(8, np.nan)
    final = None
    if outcome in ("steady", "max-periods") and state["step"] == len(hist) * steps_per_period:
        sd = model.mbs.systemData
        qf, vf = rotated_about_spin_axis(model, np.array(sd.GetODE2Coordinates()), np.array(sd.GetODE2Coordinates_t()),
                                         U.to_model(model.omega_rad_s, "rate") * state["t"])
        final = FemState(n_elements, tuple(float(x) for x in qf), tuple(float(x) for x in vf))
    return TransientResult(outcome, len(hist), *[float(x) for x in last], arr, wall, state["calls"],
                           n_elements, steps_per_period, message, f_exc, refresh.refreshes, final)


def _is_steady(hist: list[list[float]], rtol: float, n: int) -> bool:
    a = np.array(hist[-(n + 1):])
    amp = max(a[-1, 0] - a[-1, 1], a[-1, 2] - a[-1, 3], 1e-300)
    return bool(np.max(np.abs(np.diff(a, axis=0))) <= rtol * amp)


def remaining_estimate(history: np.ndarray, r_min: float = 0.0) -> np.ndarray:
    """Aitken estimate, after each period k >= 3, of the distance of the per-period extrema
    from their limit, relative to the amplitude: D_k r/(1-r) with r = max(D_{k-1}/D_{k-2},
    D_k/D_{k-1}, r_min) (inf while r >= 1); ``history`` as TransientResult.history.
    Shape (periods,), NaN for the first three periods.

    ``r_min``: the slowest contraction per period the system can have (simulate: the first
    modes' free decay over one drive period). Without it, fast-decaying components at the
    start of a run (higher modes, the mapping error of a warm start) make the ratios small
    and the estimate far too optimistic: measured on a warm start at 0.1 V at resonance, the
    estimate fell below 1e-5 after 9 periods while the extrema were still 2.9e-4 from their
    limit.
    """
    a = np.asarray(history, dtype=float)
    out = np.full(len(a), np.nan)
    if len(a) < 2:
        return out
    amp = np.maximum(np.maximum(a[:, 0] - a[:, 1], a[:, 2] - a[:, 3]), 1e-300)
    d = np.r_[np.nan, np.max(np.abs(np.diff(a, axis=0)), axis=1) / amp[1:]]
    for k in range(3, len(a)):
        d0, d1, d2 = d[k - 2], d[k - 1], d[k]
        if d2 == 0.0:
            out[k] = 0.0
            continue
        r = max(d1 / d0 if d0 > 0 else 1.0, d2 / d1 if d1 > 0 else 1.0, r_min)
        out[k] = math.inf if r >= 1.0 else d2 * r / (1.0 - r)
    return out


def slowest_decay_per_period(params: DeviceParams, freq_hz: float) -> float:
    """exp(-pi (f_1 / f_e) / Q): free decay of the first modes (the least damped:
    stiffness-proportional damping grows with frequency) over one drive period. The decay
    rate of the damping beta K_beam is sigma = beta w_1^2 / 2 = pi f_1 / Q, the ROM's
    omega_mech / 2Q (beta from fem.model.damping_beta_s), so this is the ROM's
    rom.simulate.free_decay_per_period; the undamped electrostatic softening does not change it."""
    return free_decay_per_period(GyroscopeROM(params), freq_hz)


def _is_steady_aitken(hist: list[list[float]], rtol: float, n: int, r_min: float = 0.0) -> bool:
    # the estimate must hold for n periods in a row: a beating transient (free vibration at
    # the natural frequency seen once per drive period) can make one D_k small by chance
    est = remaining_estimate(np.array(hist[-(n + 3):]), r_min)[3:]
    return bool(len(est) >= n and np.all(est <= rtol))


# --- ring-down -----------------------------------------------------------------------------
@dataclass(frozen=True)
class RingdownResult:
    """Free decay about the static state under V_DC at spin Omega; two fitted modes."""

    frequencies_hz: np.ndarray     # (2,) damped frequencies, ascending
    damping_ratios: np.ndarray     # (2,)
    omega_rad_s: float
    v_dc_v: float
    fit_rms: float                 # rms residual of the fit / rms signal
    n_elements: int
    steps_per_period: int
    wall_s: float

    @property
    def quality_factors(self) -> np.ndarray:
        return 1.0 / (2.0 * self.damping_ratios)

    @property
    def natural_frequencies_hz(self) -> np.ndarray:
        """Undamped frequencies of the continuous model, (2,): the fitted damped ones divided by
        sqrt(1 - zeta^2) and by the integrator's frequency ratio (:func:`integrator_frequency_ratio`,
        -9.25e-6 at 600 steps per period); comparable with the ROM's undamped frequencies."""
        return self.frequencies_hz / np.sqrt(1.0 - self.damping_ratios**2) / integrator_frequency_ratio(
            self.steps_per_period)


def ringdown(params: DeviceParams, n_elements: int = 8, omega_rad_s: float | None = None,
             v_dc_v: float | None = None, periods: int = 120, steps_per_period: int = STEPS_PER_PERIOD,
             kick: RomState = RomState(0.0, 0.0, 1.0, 1.0), samples_per_period: int = 12,
             damping: bool = True) -> RingdownResult:
    """Free decay from the straight beam with initial velocities ``kick`` (dp/dt, dq/dt in 1/s,
    scaled to ~1e-3 g amplitude) under V_DC; fits 2 damped sinusoids + offsets to p(t), q(t)."""
    om = params.omega_rad_s if omega_rad_s is None else float(omega_rad_s)
    v = params.v_dc_v if v_dc_v is None else float(v_dc_v)
    f_ref = rom_modes.first_frequencies_hz(params, 1)["sense"][0]
    scale = 1e-3 * 2 * math.pi * f_ref
    model = build_model(params, FemOptions(n_elements=n_elements, omega_rad_s=om, v_dc_v=v, v_ac_v=0.0,
                                           damping=damping, electrostatics=v != 0.0))
    set_initial_from_rom(model, RomState(kick.p, kick.q, kick.dp_dt * scale, kick.dq_dt * scale))
    period = U.to_model(1.0 / f_ref, "time")
    h = period / steps_per_period
    every = max(1, steps_per_period // samples_per_period)
    mon = _Monitor(model)
    rec: list[tuple[float, float, float]] = []
    state = {"step": 0}

    refresh = JacobianRefresh()

    def post_step(mbs, t):
        refresh(mbs)
        state["step"] += 1
        if state["step"] % every == 0:
            p, q, _, _ = mon.observe(t)
            rec.append((t, p, q))
        return True

    model.mbs.SetPostStepUserFunction(post_step)
    t0 = time.perf_counter()
    model.mbs.SolveDynamic(dynamic_settings(n_elements, h, periods * steps_per_period))
    wall = time.perf_counter() - t0
    data = np.array(rec)
    dt = U.to_si(h * every, "time")
    poles, rms = fit_damped_modes(data[:, 1:].T, dt, n_modes=2, offset=True)
    freqs = poles.imag / (2 * math.pi)
    zeta = -poles.real / np.abs(poles)
    order = np.argsort(freqs)
    return RingdownResult(freqs[order], zeta[order], om, v, rms, n_elements, steps_per_period, wall)


def fit_damped_modes(y: np.ndarray, dt: float, n_modes: int, offset: bool = True) -> tuple[np.ndarray, float]:
    """Matrix-pencil fit of sum_k Re(c_k exp(s_k t)) (+ constant) to channels y (n_ch, N).

    Returns the poles s_k with Im s_k > 0, shape (n_modes,), and the relative rms residual
    of the linear least-squares amplitude fit with these poles.
    """
    y = np.atleast_2d(np.asarray(y, dtype=float))
    n_ch, n = y.shape
    order = 2 * n_modes + (1 if offset else 0)
    lp = n // 3
    blocks = [sl.hankel(ch[: n - lp], ch[n - lp - 1:]) for ch in y]
    hk = np.vstack(blocks)                     # (n_ch (n-lp), lp+1)
    _, _, vh = np.linalg.svd(hk, full_matrices=False)
    v = vh[:order].conj().T                    # (lp+1, order)
    z = np.linalg.eigvals(np.linalg.pinv(v[:-1]) @ v[1:])
    s = np.log(z.astype(complex)) / dt
    osc = s[s.imag > 1e-9 * np.abs(s)]
    osc = osc[np.argsort(-np.abs(np.exp(osc * dt)))][:n_modes]  # least damped first
    if len(osc) < n_modes:
        raise RuntimeError(f"fit_damped_modes: found {len(osc)} oscillatory poles, expected {n_modes}")
    t = np.arange(n) * dt
    cols = [np.exp(np.outer(t, [sk, np.conj(sk)])) for sk in osc]
    basis = np.hstack(cols + ([np.ones((n, 1))] if offset else []))
    coef, *_ = np.linalg.lstsq(basis, y.T.astype(complex), rcond=None)
    resid = y.T - (basis @ coef).real
    rms = float(np.sqrt(np.mean(resid**2)) / max(np.sqrt(np.mean((y - y.mean(axis=1, keepdims=True))**2)), 1e-300))
    return osc, rms
